"""What a service is told when it starts: its options, the camera rig, its place in the graph."""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from .cameras import CameraRig
from .errors import ConfigError


def resolve_options(service: str, defaults: dict, *layers: dict, where: str = "config/pipeline.yaml") -> dict:
    """Merge option layers over a service's ``OPTIONS`` defaults, refusing unknown keys.

    Raises:
        ConfigError naming the unknown key, the service and the keys it knows.
    """
    out = dict(defaults)
    for layer in layers:
        for key, value in (layer or {}).items():
            if key not in defaults:
                raise ConfigError(
                    f"service {service!r}: unknown option {key!r} (from {where} or --set); "
                    f"known options: {', '.join(sorted(defaults)) or 'none'}")
            out[key] = value
    return out


@dataclasses.dataclass
class ServiceContext:
    """Attributes:
        service: service name (``blob-tracker``); instance: process name (``blob-tracker.cam0``).
        camera: the camera of a per-camera replica, else None.
        options: the service's resolved options (every key of its OPTIONS).
        rig: the camera rig every stage uses (None if the service needs none and none was given).
        cameras_path: where ``rig`` came from.
        sink_families: families of the last running stages (for a source's flow control).
        running: the services running in this pipeline.
        graph: the :class:`~kagami.runtime.config.Graph` (None in tests).
    """

    service: str
    instance: str
    options: dict
    rig: CameraRig | None = None
    cameras_path: Path | None = None
    camera: str | None = None
    sink_families: list = dataclasses.field(default_factory=list)
    running: list = dataclasses.field(default_factory=list)
    graph: Any = None

    @property
    def log(self) -> logging.Logger:
        return logging.getLogger(f"kagami.{self.instance}")

    @classmethod
    def for_test(cls, options: dict | None = None, rig: CameraRig | None = None,
                 service: str = "test", defaults: dict | None = None, **kw) -> "ServiceContext":
        """A context for unit tests; with ``defaults`` (a module's OPTIONS) options are checked."""
        opts = resolve_options(service, defaults, options or {}) if defaults is not None else dict(options or {})
        return cls(service=service, instance=kw.pop("instance", service), options=opts, rig=rig, **kw)

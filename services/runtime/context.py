"""What a service is told when it starts: its options, the camera rig, its place in the graph."""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path
from typing import Any

from .cameras import CameraRig
from . import options as options_mod


def resolve_options(service: str, defaults, *layers: dict, where: str = "config/pipeline.yaml"):
    """A service's options: its ``OPTIONS`` (an options dataclass, or a legacy dict of defaults)
    with the layers merged over it, checked and converted (see :mod:`kagami.runtime.options`).

    Raises:
        ConfigError naming the unknown or ill-typed key, the service and the keys it knows.
    """
    return options_mod.resolve(service, defaults, *layers, where=where)


@dataclasses.dataclass
class ServiceContext:
    """Attributes:
        service: service name (``blob-tracker``); instance: process name (``blob-tracker.cam0``).
        camera: the camera of a per-camera replica, else None.
        options: the service's resolved options: an instance of its OPTIONS dataclass (fields),
            or a dict for a service still declaring OPTIONS as a dict of defaults.
        rig: the camera rig every stage uses (None if the service needs none and none was given).
        cameras_path: where ``rig`` came from.
        sink_families: families of the last running stages (for a source's flow control).
        running: the services running in this pipeline.
        graph: the :class:`~kagami.runtime.config.Graph` (None in tests).
    """

    service: str
    instance: str
    options: Any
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
        opts = (resolve_options(service, defaults, options or {}, where="the test")
                if defaults is not None else dict(options or {}))
        return cls(service=service, instance=kw.pop("instance", service), options=opts, rig=rig, **kw)

"""The process graph (``config/pipeline.yaml``) and the endpoints derived from it.

Nothing else writes an address: a service's sockets, the launcher, ``tap``, ``status`` and the
compose file all ask a :class:`Graph`.  Ports come from the file (topic family -> port), hosts from
the file or the environment (``KAGAMI_HOST_<SERVICE>``, ``KAGAMI_BIND_HOST``,
``KAGAMI_ENDPOINT_<FAMILY>``), so the same graph runs on one machine, under compose, or spread.
"""
from __future__ import annotations

import dataclasses
import importlib.util
import os
from pathlib import Path


from . import bus, security as security_mod
from .errors import ConfigError
from .paths import project_root
from .schemas import validate_document
from .yamlfile import load_yaml

REPLICA_PORT_STRIDE = 100
STATUS_FAMILY = "status"


def shift_ports(doc: dict, offset: int) -> None:
    """Move every port of a loaded pipeline document (each service's ``status_port`` and its
    outputs' ``port``) by ``offset``, in place: a private copy of the graph that runs beside
    another (tests, benchmarks)."""
    for spec in doc["services"].values():
        spec["status_port"] = int(spec["status_port"]) + offset
        for out in (spec.get("outputs") or {}).values():
            out["port"] = int(out["port"]) + offset


def _env_key(name: str) -> str:
    return name.upper().replace("-", "_").replace("/", "_")


@dataclasses.dataclass(frozen=True)
class OutputSpec:
    family: str
    port: int
    per_camera: bool = False
    hwm: int = 100
    per_tick: bool = True  # one message per capture tick (False: occasional, like events)


@dataclasses.dataclass(frozen=True)
class InputSpec:
    family: str
    policy: str = "latest"  # latest | queue


@dataclasses.dataclass(frozen=True)
class ServiceSpec:
    name: str
    module: str
    host: str
    status_port: int
    outputs: dict
    inputs: dict
    options: dict
    replicas: str = "single"  # single | per_camera
    role: str = "stage"  # stage | observer (reads every family, queued; ends no pipeline: the recorder)
    #                      | viewer (reads the families it names; ends no pipeline: the live view)
    nice: int = 0  # CPU niceness of its processes (0..19; the renderer yields the CPU to the stages)
    opencv_threads: int = 1  # OpenCV worker threads of each of its processes (0: OpenCV's default, one per core)

    @property
    def observer(self) -> bool:
        return self.role == "observer"

    @property
    def ends_pipeline(self) -> bool:
        """False for observers and viewers: what they read is still the pipeline's end."""
        return self.role == "stage"

    @property
    def built(self) -> bool:
        """True when the service's module exists in this installation."""
        try:
            return importlib.util.find_spec(self.module) is not None
        except ModuleNotFoundError:
            return False


@dataclasses.dataclass(frozen=True)
class Instance:
    """One process of a service: replica ``index`` (and its camera, for per-camera services)."""

    service: ServiceSpec
    index: int = 0
    camera: str | None = None

    @property
    def name(self) -> str:
        return self.service.name if self.camera is None else f"{self.service.name}.{self.camera}"


class Graph:
    """The services, their topic families and endpoints, as ``config/pipeline.yaml`` describes."""

    def __init__(self, doc: dict, source: str = "<memory>", root: Path | None = None,
                 folder: Path | None = None):
        validate_document("pipeline", doc, where=source, error=ConfigError)
        self.source = source
        self.root = root or project_root()
        self.folder = folder or self.root / "config"  # relative paths in the file resolve here
        self.doc = doc
        self.heartbeat_s = float(doc.get("heartbeat_s", 1.0))
        # a running service silent this long is hung (stopped, deadlocked): the supervisor restarts it
        self.liveness_s = float(doc.get("liveness_s", 10.0))
        self.default_cameras = doc.get("cameras")
        opencv_threads = int(doc.get("opencv_threads", 1))
        self.services: dict[str, ServiceSpec] = {}
        for name, s in doc["services"].items():
            self.services[name] = ServiceSpec(
                name=name, module=s["module"], host=s.get("host", "127.0.0.1"),
                status_port=int(s["status_port"]),
                outputs={f: OutputSpec(f, int(o["port"]), bool(o.get("per_camera", False)),
                                       int(o.get("hwm", 100)), bool(o.get("per_tick", True)))
                         for f, o in (s.get("outputs") or {}).items()},
                inputs={f: InputSpec(f, (i or {}).get("policy", "latest"))
                        for f, i in (s.get("inputs") or {}).items()},
                options=dict(s.get("options") or {}),
                replicas=s.get("replicas", "single"), role=s.get("role", "stage"),
                nice=int(s.get("nice", 0)), opencv_threads=int(s.get("opencv_threads", opencv_threads)))
        self._publisher_of: dict[str, ServiceSpec] = {}
        for spec in self.services.values():
            for family in spec.outputs:
                if family in self._publisher_of:
                    raise ConfigError(f"{source}: topic family {family!r} has two publishers "
                                      f"({self._publisher_of[family].name} and {spec.name}); each topic has one")
                self._publisher_of[family] = spec
        for name, spec in self.services.items():
            if spec.observer:  # an observer reads every family, losslessly
                self.services[name] = dataclasses.replace(spec, inputs={
                    f: InputSpec(f, "queue") for f in self._publisher_of})
        for spec in self.services.values():
            for family in spec.inputs:
                if family not in self._publisher_of:
                    raise ConfigError(f"{source}: service {spec.name!r} reads {family!r}, which no service publishes")
        self._check_ports(n_cameras=1)

    @classmethod
    def load(cls, path: str | Path | None = None) -> "Graph":
        root = project_root()
        path = Path(path) if path else root / "config" / "pipeline.yaml"
        doc = load_yaml(path, "the pipeline file", required=("services",))
        graph = cls(doc, source=str(path), root=root, folder=path.parent)
        bus.follow_graph(graph.security_for)  # a tool's sockets use its client key (CurveZMQ on)
        return graph

    # --- lookups ----------------------------------------------------------------------------
    def service(self, name: str) -> ServiceSpec:
        try:
            return self.services[name]
        except KeyError:
            raise ConfigError(f"no service {name!r} in {self.source}; services: {', '.join(self.services)}") from None

    def publisher_of(self, family: str) -> ServiceSpec:
        if family == STATUS_FAMILY:
            raise ConfigError("status has one publisher per service; use status_endpoints()")
        try:
            return self._publisher_of[family]
        except KeyError:
            raise ConfigError(f"no service publishes topic family {family!r} in {self.source}; "
                              f"families: {', '.join(sorted(self._publisher_of))}") from None

    @property
    def families(self) -> list[str]:
        return list(self._publisher_of)

    def instances(self, spec: ServiceSpec, cameras: list[str]) -> list[Instance]:
        if spec.replicas == "per_camera":
            return [Instance(spec, k, cam) for k, cam in enumerate(cameras)]
        return [Instance(spec)]

    def _check_ports(self, n_cameras: int) -> None:
        seen: dict[int, str] = {}
        for spec in self.services.values():
            reps = n_cameras if spec.replicas == "per_camera" else 1
            ports = [(spec.status_port, f"{spec.name} status")] + [
                (o.port, f"{spec.name} {o.family}") for o in spec.outputs.values()]
            for k in range(reps):
                for port, what in ports:
                    p = port + REPLICA_PORT_STRIDE * k
                    if p in seen:
                        raise ConfigError(f"{self.source}: port {p} is used by both {seen[p]} and {what}")
                    seen[p] = what

    def check_for_cameras(self, cameras: list[str]) -> None:
        """Check that per-camera replicas for these cameras get distinct ports."""
        self._check_ports(max(1, len(cameras)))

    # --- endpoints --------------------------------------------------------------------------
    def host_of(self, spec: ServiceSpec) -> str:
        return os.environ.get(f"KAGAMI_HOST_{_env_key(spec.name)}", spec.host)

    def bind_host(self) -> str:
        return os.environ.get("KAGAMI_BIND_HOST", self.doc.get("bind_host", "127.0.0.1"))

    def bind_endpoint(self, instance: Instance, family: str) -> str:
        """Where ``instance`` binds its publisher of ``family`` (or ``status``)."""
        spec = instance.service
        port = spec.status_port if family == STATUS_FAMILY else spec.outputs[family].port
        return f"tcp://{self.bind_host()}:{port + REPLICA_PORT_STRIDE * instance.index}"

    def connect_endpoints(self, family: str, cameras: list[str]) -> list[str]:
        """Every endpoint publishing ``family`` (one per replica of its publisher)."""
        env = os.environ.get(f"KAGAMI_ENDPOINT_{_env_key(family)}")
        if env:
            return [e.strip() for e in env.split(",") if e.strip()]
        spec = self.publisher_of(family)
        host = self.host_of(spec)
        port = spec.outputs[family].port
        return [f"tcp://{host}:{port + REPLICA_PORT_STRIDE * inst.index}"
                for inst in self.instances(spec, cameras)]

    def input_prefixes(self, instance: Instance, family: str) -> list[str]:
        """Topic prefixes ``instance`` subscribes to for an input: a per-camera replica reads only
        its own camera of a per-camera family; everyone else reads the whole family."""
        if instance.camera is not None and self.publisher_of(family).outputs[family].per_camera:
            return [f"{family}/{instance.camera}"]
        return [family]

    def status_endpoints(self, cameras: list[str], services: list[str] | None = None) -> dict[str, str]:
        """Instance name -> its status endpoint, for every (or the named) service."""
        out = {}
        for spec in self.services.values():
            if services is not None and spec.name not in services:
                continue
            host = self.host_of(spec)
            for inst in self.instances(spec, cameras):
                out[inst.name] = f"tcp://{host}:{spec.status_port + REPLICA_PORT_STRIDE * inst.index}"
        return out

    def sink_families(self, running: list[str]) -> list[str]:
        """Per-tick families published by running services (not sources) that no running service
        reads: how far these have got is how far the pipeline has got.  Observers (the recorder)
        read everything but end nothing, viewers (the live view) show what the pipeline made: both
        are left out."""
        running = [name for name in running if self.service(name).ends_pipeline]
        read = {f for name in running for f in self.service(name).inputs}
        out = []
        for name in running:
            spec = self.service(name)
            if not spec.inputs:
                continue  # a source: its own outputs are not the end of the pipeline
            out += [f for f, o in spec.outputs.items() if f not in read and o.per_tick]
        return out

    def resolve_path(self, path: str | Path) -> Path:
        """A path written in the graph file: relative ones resolve against the file's own folder,
        so a copied graph keeps working."""
        p = Path(path)
        return p if p.is_absolute() else (self.folder / p)


    # --- who may connect (CurveZMQ) and how large a message may be -----------------------------
    def keys_dir(self) -> Path:
        """Where ``kagami keys`` writes and every process reads the CurveZMQ keys:
        ``KAGAMI_KEYS_DIR``, else ``security.keys`` (relative to this file), else ``keys/``."""
        env = os.environ.get("KAGAMI_KEYS_DIR")
        if env:
            return Path(env)
        keys = (self.doc.get("security") or {}).get("keys")
        return self.resolve_path(keys) if keys else self.root / "keys"

    def key_names(self) -> list[str]:
        """Every identity that gets a key pair: the services, then ``security.clients``."""
        clients = list((self.doc.get("security") or {}).get("clients") or ["tap"])
        clash = sorted(set(clients) & set(self.services))
        if clash:
            raise ConfigError(f"{self.source}: security.clients {clash} are also service names; name clients apart")
        return [*self.services, *clients]

    def service_at_port(self, replicas: int = 16) -> dict[int, str]:
        """Port -> the service that binds it (status and outputs, replicas 0..replicas-1)."""
        out = {}
        for spec in self.services.values():
            n = replicas if spec.replicas == "per_camera" else 1
            for port in (spec.status_port, *(o.port for o in spec.outputs.values())):
                for k in range(n):
                    out[port + REPLICA_PORT_STRIDE * k] = spec.name
        return out

    def security_for(self, identity: str | None = None) -> "security_mod.Security":
        """How this process's sockets talk: as the service ``identity``, or (None) as a tool, whose
        client is ``KAGAMI_CLIENT`` or the first of ``security.clients``.

        Raises:
            ConfigError when CurveZMQ is on and a key is missing (run ``kagami keys``).
        """
        doc = self.doc.get("security") or {}
        max_bytes = int(self.doc.get("max_message_bytes", security_mod.DEFAULT_MAX_MESSAGE_BYTES))
        if not security_mod.curve_enabled(doc.get("curve", False)):
            return security_mod.Security(max_message_bytes=max_bytes)
        keys = self.keys_dir()
        names = self.key_names()
        name = identity or os.environ.get("KAGAMI_CLIENT") or names[len(self.services)]
        return security_mod.Security(
            identity=security_mod.load_pair(keys, name),
            server_keys={s: security_mod.load_public(keys, s) for s in self.services},
            service_at_port=self.service_at_port(), public_dir=keys / security_mod.PUBLIC_DIR,
            max_message_bytes=max_bytes)

"""Who may connect: CurveZMQ keys for the whole graph, and the largest message a socket accepts.

With ``security: {curve: true}`` in ``config/pipeline.yaml`` (or ``KAGAMI_CURVE=1``) every
publisher is a CURVE server holding its service's secret key, and every subscriber a CURVE client
that knows the publisher's public key.  A ZAP handler in each publishing process admits only the
public keys in ``<keys>/public_keys/`` (the services' and the clients'): a subscriber without a
valid key completes no handshake and receives nothing, and a publisher without its service's
secret key cannot impersonate it (subscribers check the server key).  Traffic is encrypted.

Keys are stored as :mod:`zmq.auth` stores them (its ironhouse example's layout)::

    <keys>/public_keys/<name>.key            public half: the set of who may connect
    <keys>/private_keys/<name>.key_secret    both halves: give each host only its own

``kagami keys`` writes one pair per service and per client named in ``security.clients``; tools
(``tap``, ``status``, ``accuracy``, the recorder run by hand) use the client ``KAGAMI_CLIENT``
names, by default the first of those.  ``max_message_bytes`` (``ZMQ_MAXMSGSIZE``, per frame)
bounds what a subscriber accepts; see :mod:`kagami.runtime.bus` for what happens past it.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import tempfile
from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from .errors import ConfigError

log = logging.getLogger(__name__)

PUBLIC_DIR = "public_keys"
PRIVATE_DIR = "private_keys"
DEFAULT_MAX_MESSAGE_BYTES = 64 * 1024 * 1024  # a 4K BGR image is 25 MB
_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclasses.dataclass(frozen=True)
class KeyPair:
    """One identity's CurveZMQ keys (Z85, 40 bytes each)."""

    name: str
    public: bytes
    secret: bytes


@dataclasses.dataclass(frozen=True)
class Security:
    """What one process's sockets do.

    Attributes:
        identity: this process's key pair (None: CurveZMQ off).
        server_keys: publishing service name -> its public key (what a subscriber expects).
        service_at_port: port -> service bound there (how an endpoint names its server).
        public_dir: the public keys admitted by this process's publishers.
        max_message_bytes: largest frame a subscriber accepts (ZMQ_MAXMSGSIZE); 0: no limit.
    """

    identity: KeyPair | None = None
    server_keys: dict = dataclasses.field(default_factory=dict)
    service_at_port: dict = dataclasses.field(default_factory=dict)
    public_dir: Path | None = None
    max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES

    @property
    def curve(self) -> bool:
        return self.identity is not None

    def server_key(self, endpoint: str) -> bytes:
        """The public key of whoever binds ``endpoint`` (found by its port)."""
        try:
            port = int(endpoint.rsplit(":", 1)[1])
        except (IndexError, ValueError):
            raise ConfigError(f"{endpoint}: CurveZMQ needs tcp://host:port endpoints") from None
        service = self.service_at_port.get(port)
        if service is None or service not in self.server_keys:
            raise ConfigError(f"{endpoint}: no service of the graph binds port {port}, so its CurveZMQ "
                              "server key is unknown; point the endpoint at a service of config/pipeline.yaml")
        return self.server_keys[service]


PLAIN = Security()
_authenticator: ThreadAuthenticator | None = None


def curve_enabled(doc_value: bool) -> bool:
    """``KAGAMI_CURVE`` (1/0, true/false, on/off; empty: unset) over the file's ``security.curve``."""
    env = os.environ.get("KAGAMI_CURVE", "").strip().lower()
    if not env:
        return bool(doc_value)
    if env in _TRUE or env in _FALSE:
        return env in _TRUE
    raise ConfigError(f"KAGAMI_CURVE={env!r}: give 1 or 0 (true/false, on/off)")


def load_pair(keys_dir: Path, name: str) -> KeyPair:
    path = keys_dir / PRIVATE_DIR / f"{name}.key_secret"
    if not path.is_file():
        raise ConfigError(f"{path}: no CurveZMQ key for {name!r}; run `kagami keys` (CurveZMQ is on in "
                          "config/pipeline.yaml or KAGAMI_CURVE), or name another client with KAGAMI_CLIENT")
    public, secret = zmq.auth.load_certificate(str(path))
    if not secret:
        raise ConfigError(f"{path}: holds no secret key; run `kagami keys --force {name}` to make a new pair")
    return KeyPair(name, public, secret)


def load_public(keys_dir: Path, name: str) -> bytes:
    path = keys_dir / PUBLIC_DIR / f"{name}.key"
    if not path.is_file():
        raise ConfigError(f"{path}: no CurveZMQ public key for service {name!r}; run `kagami keys`")
    return zmq.auth.load_certificate(str(path))[0]


def make_keys(keys_dir: Path, names: list[str], force: bool = False) -> list[str]:
    """Write a key pair for every name that has none (every name with ``force``); returns the
    names written.  Secret files are readable by their owner only."""
    pub, priv = keys_dir / PUBLIC_DIR, keys_dir / PRIVATE_DIR
    pub.mkdir(parents=True, exist_ok=True)
    priv.mkdir(parents=True, exist_ok=True)
    os.chmod(priv, 0o700)
    written = []
    for name in names:
        if (priv / f"{name}.key_secret").is_file() and (pub / f"{name}.key").is_file() and not force:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            public_file, secret_file = zmq.auth.create_certificates(tmp, name)
            shutil.move(public_file, pub / f"{name}.key")
            shutil.move(secret_file, priv / f"{name}.key_secret")
        os.chmod(priv / f"{name}.key_secret", 0o600)
        written.append(name)
    return written


def start_authenticator(public_dir: Path) -> None:
    """Admit only the public keys in ``public_dir`` to this process's CURVE servers (once)."""
    global _authenticator
    if _authenticator is not None:
        return
    if not public_dir.is_dir() or not any(public_dir.glob("*.key")):
        raise ConfigError(f"{public_dir}: no public keys; run `kagami keys`")
    auth = ThreadAuthenticator(zmq.Context.instance(), log=logging.getLogger("kagami.runtime.zap"))
    auth.start()
    auth.configure_curve(domain="*", location=str(public_dir))
    _authenticator = auth

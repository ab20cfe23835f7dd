"""The shared runtime every service imports: messages, bus, node loop, config, cameras, schemas.

Only this package imports zmq and msgpack.
"""
from .context import ServiceContext
from .errors import CalibrationError, ConfigError, KagamiError, MessageError, SchemaError, SourceError
from .messages import Message

__all__ = ["Message", "ServiceContext", "KagamiError", "ConfigError", "MessageError",
           "CalibrationError", "SourceError", "SchemaError"]

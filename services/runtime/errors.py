"""The one exception family of kagami.

Every error a user can meet is a :class:`KagamiError`; its message says what was wrong and what to
do.  Services catch these at their edge, count them in their status and carry on; the CLI prints
them without a traceback.
"""


class KagamiError(Exception):
    """Base of every kagami error."""


class ConfigError(KagamiError):
    """A configuration file, key or value is wrong (names the file/key and the fix)."""


class MessageError(KagamiError):
    """A message on the bus is malformed: bad framing, bad msgpack, missing fields, bad buffers."""


class CalibrationError(KagamiError):
    """Camera calibration is missing, invalid, or cannot be computed from the given views."""


class SourceError(KagamiError):
    """A capture source (camera, video folder, recording) cannot deliver frames."""


class SchemaError(KagamiError):
    """A message or document does not match its JSON Schema."""

"""The recorder's errors (subclasses of the one family, :class:`kagami.runtime.errors.KagamiError`)."""
from kagami.runtime.errors import KagamiError, SourceError


class RecordingError(KagamiError):
    """A recording cannot be written (full disk, size limit, unwritable path)."""


class RecordingReadError(SourceError):
    """A file is not an MCAP recording, is damaged past repair, or lacks the topics asked for."""

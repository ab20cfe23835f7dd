"""The blob tracker's errors: all of them are :class:`kagami.runtime.errors.KagamiError`."""
from __future__ import annotations

from kagami.runtime.errors import ConfigError, MessageError


class FrameError(MessageError):
    """A frame cannot be processed (wrong size, dtype, channels, empty, unknown camera).

    The message names what was wrong and what the sender should do; the service counts it as
    ``malformed`` and carries on with the next frame.
    """


class SkinModelError(ConfigError):
    """A skin colour model file is missing, malformed, or cannot be learned from the given images."""

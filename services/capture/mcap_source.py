"""``--source mcap:FILE``: the frames of a recording (``kagami record``) in place of the cameras.

Ticks are the recorded ``frames/<camera>`` messages grouped by seq
(:meth:`~kagami.recorder.reader.Recording.ticks`), with the recorded ``truth`` of that seq when
there is one; a tick's ``index`` is the recorded seq, so the replayed pipeline numbers its
messages as the recorded run did.  The rig is the one stored in the recording (``kagami.cameras``
metadata) unless ``cameras`` is given.  ``fps`` is the recorded rate (median interval of the
ticks).  Finite: it ends after the last tick unless ``loop``, which restarts it (seqs then
continue past the last one, so they keep increasing).
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import yaml

from kagami.runtime.cameras import CameraRig
from kagami.runtime.errors import SourceError

from .sources import FrameSource, Tick

log = logging.getLogger(__name__)


def _recording(path: str | Path):
    from kagami.recorder.reader import Recording  # the recorder owns the file format

    return Recording(path)


def recorded_rig(recording) -> CameraRig | None:
    """The rig stored in the recording, or None."""
    text = recording.metadata().get("kagami.cameras", {}).get("cameras.yaml")
    if not text:
        return None
    return CameraRig.from_dict(yaml.safe_load(text), source=f"{recording.path} (kagami.cameras)")


def recorded_cameras_file(path: str | Path, folder: Path) -> Path:
    """Write the recording's cameras.yaml into ``folder`` (for every stage of a replayed run).

    Raises:
        SourceError when the recording holds no cameras (give --cameras then).
    """
    rec = _recording(path)
    text = rec.metadata().get("kagami.cameras", {}).get("cameras.yaml")
    if not text:
        raise SourceError(f"{rec.path} holds no camera calibration; give --cameras <cameras.yaml>")
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{Path(path).stem}.cameras.yaml"
    out.write_text(text)
    return out


class McapSource(FrameSource):
    """Recorded frames as ticks (see the module doc).

    Raises:
        SourceError (via RecordingReadError) when the file is not a recording or has no frames.
    """

    live = False
    keeps_stamps = True  # a replay keeps the recorded stamps (docs/design.md §4)

    def __init__(self, path: str | Path, rig: CameraRig | None = None, loop: bool = False):
        self.recording = _recording(path)
        self.topics = self.recording.require(["frames"])
        self.truth = "truth" in self.recording.counts
        self.rig = rig or recorded_rig(self.recording)
        if self.rig is None:
            raise SourceError(f"{path}: the recording holds no camera calibration; give --cameras <cameras.yaml>")
        cams = {t.split("/", 1)[1] for t in self.topics}
        missing = [c for c in self.rig.names if c not in cams]
        if missing:
            raise SourceError(f"{path}: no recorded frames for camera(s) {', '.join(missing)} of the rig "
                              f"(recorded: {', '.join(sorted(cams))})")
        n_ticks = max(self.recording.counts[t] for t in self.topics)
        self.fps = n_ticks / self.recording.duration_s if self.recording.duration_s > 0 else 30.0
        self.loop = loop
        self._offset = 0
        self._last_seq = -1
        self._it = self._ticks()

    def _ticks(self):
        topics = self.topics + (["truth"] if self.truth else [])
        for records in self.recording.ticks(topics):
            images, truth, frame_index, stamp = {}, None, records[0].sequence, 0
            for msg in (rec.message() for rec in records):
                if msg.family == "truth":
                    truth = msg.body
                else:
                    images[msg.body["camera"]] = np.asarray(msg.body["image"])
                    frame_index, stamp = int(msg.body.get("frame_index", msg.seq)), msg.stamp_ns
            if images:
                yield Tick(records[0].sequence, frame_index, stamp, images, truth)

    def read(self) -> Tick | None:
        while True:
            tick = next(self._it, None)
            if tick is not None:
                tick.index += self._offset
                self._last_seq = tick.index
                return tick
            if not self.loop or self._last_seq < 0:
                return None
            self._offset = self._last_seq + 1
            self._it = self._ticks()

    def stats(self) -> dict:
        return {"read_failures": 0, "reconnects": 0}

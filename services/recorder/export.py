"""``kagami export``: a recording into other tools' formats.

- ``csv`` / ``jsonl``: one row a message of ``effectors`` and ``skeleton`` (or ``--topics``):
  ``topic``, ``seq``, ``stamp_ns`` and the body's fields.  JSONL keeps the body's nesting; CSV
  flattens it to dotted columns (``joints.left_elbow.0`` is x of the left elbow, metres) and
  leaves a cell empty where a message lacks the field (a hand not seen).
- ``bvh``: the avatar's motion from ``skeleton`` (:mod:`kagami.recorder.bvh`: Y up, cm).
- ``foxglove``: an MCAP of ``json`` messages with ``jsonschema`` schemas
  (:mod:`kagami.recorder.foxglove`): camera images, the avatar, the effectors, the room.
- ``sheet``: a JPEG of a few moments, the recorded skeleton drawn into the recorded frames
  (:mod:`kagami.recorder.sheet`).

Every format shows a progress bar (stderr) and ends with a summary: topics, messages, duration,
size.  A recording without the topics a format needs is a RecordingReadError naming them.
"""
from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import numpy as np
from mcap.writer import Writer

from kagami.runtime import body as body_mod

from . import foxglove
from .bvh import write_bvh
from .errors import RecordingReadError
from .progress import Progress
from .reader import Recording

log = logging.getLogger(__name__)

TABLE_TOPICS = ["effectors", "skeleton"]


def plain(value):
    """Arrays -> lists, numpy scalars -> Python: a JSON-able body."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def flatten(value, prefix: str = "", out: dict | None = None) -> dict:
    """Nested dicts/lists -> ``{"a.b.0": leaf}``."""
    out = {} if out is None else out
    if isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}{k}.", out)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            flatten(v, f"{prefix}{i}.", out)
    else:
        out[prefix[:-1]] = value
    return out


def _progress(total: int, label: str, show):
    return Progress(total, label) if show else None


def _rows(rec: Recording, topics: list[str], show):
    bar = _progress(sum(rec.counts[t] for t in topics), "export", show)
    for i, r in enumerate(rec.records(topics), 1):
        msg = r.message()
        yield {"topic": msg.topic, "seq": msg.seq, "stamp_ns": msg.stamp_ns, **plain(msg.body)}
        if bar:
            bar.update(i)
    if bar:
        bar.close()


def export_table(rec: Recording, fmt: str, out: Path, topics: list[str], show) -> int:
    n = 0
    if fmt == "jsonl":
        with open(out, "w") as f:
            for row in _rows(rec, topics, show):
                f.write(json.dumps(row, separators=(",", ":")) + "\n")
                n += 1
        return n
    rows = [flatten(row) for row in _rows(rec, topics, show)]
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, restval="")
        w.writeheader()
        w.writerows(rows)
    return len(rows)


def export_bvh(rec: Recording, out: Path, show) -> int:
    topics = rec.require(["skeleton"])
    bar = _progress(rec.counts[topics[0]], "export", show)
    poses, stamps, heights = [], [], []
    skeleton = body_mod.load()
    for i, r in enumerate(rec.records(topics), 1):
        msg = r.message()
        poses.append(skeleton.pose_array(msg.body["joints"]))
        stamps.append(msg.stamp_ns)
        if msg.body.get("height_m"):
            heights.append(float(msg.body["height_m"]))
        if bar:
            bar.update(i)
    if bar:
        bar.close()
    if not poses:
        raise RecordingReadError(f"{rec.path}: the skeleton topic holds no message")
    if heights:
        # BVH holds one skeleton: the last height (settled once the estimate froze)
        skeleton = skeleton.scaled(heights[-1])
        settling = sum(1 for h in heights if abs(h - heights[-1]) > 1e-9)
        if settling:
            log.warning("%s: the avatar's height changed during the recording (%.3f-%.3f m); the BVH "
                        "draws every frame at the last one, %.3f m, so %d earlier frames are off by up to "
                        "%.1f cm (give pose-synthesiser.height_m to fix the height)", rec.path, min(heights),
                        max(heights), heights[-1], settling, 100 * (max(heights) - min(heights)))
    dt = float(np.median(np.diff(stamps))) / 1e9 if len(stamps) > 1 else 1 / 30
    write_bvh(out, poses, dt if dt > 0 else 1 / 30, skeleton)
    return len(poses)


def export_foxglove(rec: Recording, out: Path, show) -> int:
    topics = [t for t in rec.topics if t.split("/")[0] in ("frames", "skeleton", "effectors")]
    if not topics:
        raise RecordingReadError(f"{rec.path} has none of frames, skeleton, effectors to show; it has "
                                 f"{', '.join(rec.topics) or 'nothing'}")
    bar = _progress(sum(rec.counts[t] for t in topics), "export", show)
    n = 0
    with open(out, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="kagami export")
        sids = {name: w.register_schema(name, "jsonschema", foxglove.schema_bytes(name)) for name in foxglove.SCHEMAS}
        channels: dict[str, int] = {}

        def put(topic: str, schema: str, doc: dict, log_ns: int, pub_ns: int) -> None:
            nonlocal n
            if topic not in channels:
                channels[topic] = w.register_channel(topic, "json", sids[schema])
            w.add_message(channels[topic], log_time=log_ns, data=json.dumps(doc).encode(), publish_time=pub_ns)
            n += 1

        put("/room", "foxglove.SceneUpdate", foxglove.room_scene(rec.start_ns), rec.start_ns, rec.start_ns)
        for i, r in enumerate(rec.records(topics), 1):
            msg = r.message()
            if msg.family == "frames":
                put(f"/{msg.body.get('camera', msg.topic.split('/')[-1])}/image", "foxglove.CompressedImage",
                    foxglove.compressed_image(msg.body, msg.stamp_ns), r.log_time_ns, msg.stamp_ns)
            elif msg.family == "skeleton":
                put("/avatar", "foxglove.SceneUpdate", foxglove.skeleton_scene(msg.body, msg.stamp_ns),
                    r.log_time_ns, msg.stamp_ns)
            else:
                put("/effectors", "foxglove.SceneUpdate", foxglove.effectors_scene(msg.body, msg.stamp_ns),
                    r.log_time_ns, msg.stamp_ns)
            if bar:
                bar.update(i)
        w.finish()
    if bar:
        bar.close()
    return n


def export(path: str | Path, fmt: str, output: str | Path, topics: list[str] | None = None,
           progress=True) -> list[str]:
    """Export ``path`` as ``fmt`` into ``output``; returns the summary lines (also logged)."""
    rec = Recording(path)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    if fmt in ("csv", "jsonl"):
        n = export_table(rec, fmt, out, rec.require(topics or TABLE_TOPICS), progress)
    elif fmt == "bvh":
        n = export_bvh(rec, out, progress)
    elif fmt == "foxglove":
        n = export_foxglove(rec, out, progress)
    elif fmt == "sheet":
        from .sheet import write_sheet

        n = write_sheet(rec, out)
    else:
        raise RecordingReadError(f"unknown export format {fmt!r}: csv, jsonl, bvh, foxglove or sheet")
    unit = {"sheet": "moments", "bvh": "frames", "csv": "rows", "jsonl": "rows"}.get(fmt, "messages")
    return [*rec.summary_lines(), f"wrote {out} ({fmt}): {n} {unit}, {out.stat().st_size / 1e6:.2f} MB"]

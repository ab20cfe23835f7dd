"""The blob-tracker service shell: ``frames/<camera>`` in, ``blobs/<camera>`` and ``markers/<camera>`` out.

One process serves every camera of the rig (``cameras: all``, a tracker state per camera, keyed by
the topic's camera) or only some (``cameras: [cam0]``; the launcher's per-camera replicas set
``ctx.camera``).  A camera that first appears mid-run gets a fresh state (counted in
``cameras_started``); frames that cannot be processed (wrong size for the calibration, wrong dtype
or channels, empty, a camera not in the rig) are reported as ``malformed`` and skipped.  Cameras of
one process share the first learned skin model, check their hand labels against each other
(``hand_labels_corrected``) and look for a hand one of them misses along another's ray through it
(``hands_found_by_guidance``); a camera that cannot see the face has its hand tracks moved to the
blobs the face-seeing cameras' hand rays meet (``hands_moved_by_other_views``).  A camera without a
face for ``no_face_warn_s`` is reported (``error.no_face``, naming the camera and what was tried).
The work is in :mod:`.shell`.
"""
from __future__ import annotations

import logging

from kagami.runtime.errors import KagamiError

from .errors import FrameError
from .options import Options
from .shell import BlobTrackerShell, served_cameras

log = logging.getLogger(__name__)

OPTIONS = Options


def run(node, ctx) -> None:
    """Track blobs of every frame received until told to stop."""
    opts: Options = ctx.options
    shell = BlobTrackerShell(opts, ctx.rig)
    serve = served_cameras(opts, ctx)
    log.info("blob-tracker: cameras %s, skin model %s, markers %s", sorted(serve) if serve else "all",
             opts.skin_model, opts.markers)
    for msg in node.messages():
        if msg.family != "frames":
            node.count("unexpected_topic")
            continue
        try:
            pubs = shell.handle(msg, serve, node)
        except FrameError as exc:
            node.report_error("malformed", str(exc))
            continue
        except KagamiError as exc:
            node.report_error("error", f"{msg.topic} seq {msg.seq}: {exc}")
            continue
        for topic, schema, body in pubs:
            node.publish(topic, schema, body, parent=msg)

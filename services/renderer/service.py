"""The renderer service shell: newest ``skeleton`` + ``scene`` in, the room on ``view`` out
(docs/contracts.md).

Each capture tick gives one picture (see :mod:`kagami.renderer.stage` for what triggers it),
published as ``view`` (a JPEG, with the tick's seq and stamp: the pipeline's end for ``rate:
max``) and written to ``video`` when set.  The live view in the browser is another process
(:mod:`kagami.renderer.live_service`) that shows ``view``.  Bad input is counted and reported,
never fatal.
"""
from __future__ import annotations

import logging

from kagami.runtime.body import load as load_skeleton_model

from .options import Options
from .stage import RenderStage

log = logging.getLogger(__name__)

OPTIONS = Options


def run(node, ctx) -> None:
    stage = RenderStage(ctx.options, ctx.rig, load_skeleton_model(), node.report_error, node.count)
    last_view = None
    try:
        for msg in node.messages():
            if stage.take(msg):
                out = stage.render(msg)
                if out is not None:
                    last_view = node.publish("view", "view", out[1], parent=msg)
                    node.gauge("render_ms", out[1]["render_ms"])
                    stage.write_video(out[0])
            elif stage.first_again and last_view is not None:
                node.republish(last_view)   # the source's handshake has not seen it: once more
                node.count("first_view_resent")
    finally:
        stage.close()

"""What the cameras of one tracker process check against each other after each camera's frame.

One home for the sequence the service shell, the evaluation chains and the triangulator's bench run
alike (:meth:`CrossView.step`): the skin model shared while a camera has no final one, the camera's
own step, then the hand-label
check and where two cameras that agree put the hands (:mod:`.agreement`), the whole-image face
search (:mod:`.face_search`), the hand tracks of a camera that cannot see the face moved to where
the cameras that can put them (:mod:`.relink`) and the guided search for a hand one camera misses
(:mod:`.guided`).
"""
from __future__ import annotations

from .agreement import HandAgreement
from .core import share_skin
from .face_search import FaceSearch
from .guided import GuidedSearch
from .relink import HandRelink


class CrossView:
    """Args:
        rig: the calibrated cameras; options: the tracker's options (``agree_hands``,
        ``face_search_every``, ``relink_hands``, ``guide_hands``)."""

    def __init__(self, rig, options):
        self.agreement = HandAgreement() if options.agree_hands else None
        self.search = FaceSearch(rig, every=options.face_search_every)
        self.relink = HandRelink() if options.relink_hands else None
        self.guided = GuidedSearch() if options.guide_hands else None

    def step(self, name: str, tick: int, image, states: dict) -> tuple[dict, list[str]]:
        """Camera ``name``'s frame ``image`` of ``tick`` as the service tracks it: the skin model
        shared while this camera has no final one, its :meth:`CameraTracker.step`, then
        :meth:`after_step`.  Returns the step's output (its blobs corrected in place) and the
        counter names of what the checks did."""
        state = states[name]
        if state.o.share_skin and state.seeding != "final":
            share_skin(states)
        out = state.step(image)
        return out, self.after_step(name, tick, out["blobs"], states)

    def after_step(self, name: str, tick: int, blobs: dict, states: dict) -> list[str]:
        """Run the checks for camera ``name``'s ``blobs`` of ``tick`` (corrected or filled in
        place); the counter names of what happened (for the service's status)."""
        events = []
        unknown = not any(st.tracker.tracks_face for st in states.values())
        for st in states.values():     # the side-of-body test assumes a user facing the cameras
            st.tracker.facing_unknown = unknown
        if self.agreement is not None:
            if self.agreement.check(name, tick, blobs, states):
                events.append("hand_labels_corrected")
            self.agreement.place_hands(tick, states)
        if self.search.after_step(name, tick, states) is not None:
            events.append("faces_found_by_search")
        if self.relink is not None and self.relink.after_step(name, tick, blobs, states):
            events.append("hands_moved_by_other_views")
        if self.guided is not None and self.guided.after_step(name, tick, blobs, states):
            events.append("hands_found_by_guidance")
        return events

"""Compressed video is the normal case (issue 9): the tea scene exported with the default codec
(mp4v) and replayed keeps the live figures -- no swap kept after the crossing, every reported hand
labelled right, within a centimetre."""
import pytest

from kagami.runtime.testing import run_kagami

pytestmark = pytest.mark.slow


def test_the_tea_scene_from_its_default_lossy_export_keeps_its_labels(tmp_path):
    from kagami.blob_tracker.evaluate3d import FrameSourceAdapter, run_chain
    out = tmp_path / "tea"
    code, text = run_kagami("studio", "export", "--scenario", "tea", "-o", str(out), timeout=300)
    assert code == 0, text[-2000:]
    assert list(out.glob("*.mp4")), "the default export is mp4v"
    src = FrameSourceAdapter(out)
    st = run_chain(src, src.rig)
    for hand in ("left_hand", "right_hand"):
        assert st.share(hand) >= 0.85, (hand, st.share(hand))            # 0.905 and 0.989 measured
        assert st.label_acc(hand) >= 0.99, (hand, st.label_acc(hand))   # a swap kept: ~0.7
        assert st.rms_cm(hand, all_reported=True) <= 1.0, (hand, st.rms_cm(hand, all_reported=True))

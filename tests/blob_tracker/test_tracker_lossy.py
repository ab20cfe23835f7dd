"""Compressed video is the normal case (issue 9): a scripted scene exported with the default codec
(mp4v) and replayed keeps the live figures -- no swap kept after the crossing, every reported hand
labelled right, within a centimetre -- and the bench shows it beside the same scene live."""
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


def _rows(text: str, run: str) -> dict[str, list[float]]:
    """label -> [vis2, reported %, label %, RMS cm, all cm] of one run in `kagami bench tracker`'s table."""
    rows = {}
    for line in text.splitlines():
        if line.startswith(run) and line[28:].split()[0] in ("face", "left_hand", "right_hand"):
            fields = line[28:].split()
            rows[fields[0]] = [float(x) for x in fields[1:6]]
    return rows


def test_the_bench_sets_a_replayed_export_beside_its_own_scene_live(tmp_path):
    """`kagami bench tracker --video DIR` of a door export compares it with the door scene rendered
    live (its truth names the scene), not with tea: the replay gives the live figures."""
    out = tmp_path / "door"
    code, text = run_kagami("studio", "export", "--scenario", "door", "--frames", "90", "-o", str(out), timeout=300)
    assert code == 0, text[-2000:]
    code, text = run_kagami("bench", "tracker", "--video", str(out), timeout=300)
    assert code == 0, text[-3000:]
    replay, live = _rows(text, "video door"), _rows(text, "door (scripted)")
    assert set(replay) == set(live) == {"face", "left_hand", "right_hand"}, text[-3000:]
    assert not _rows(text, "tea (scripted)"), "compared with another scene"
    for hand in ("left_hand", "right_hand"):
        assert replay[hand][2] >= 99.0 and replay[hand][4] <= 1.0, (hand, replay[hand])
        assert replay[hand][1] >= live[hand][1] - 2.0, (hand, replay[hand], live[hand])

"""The view joiner: complete groups, deadlines, late views, stamp joining, learning streams."""
import pytest

from kagami.runtime.join import View, ViewJoiner

MS = 1_000_000


def v(cam, seq, stamp_ms=None, kind="blobs"):
    return View(cam, kind, seq, int((seq * 33 if stamp_ms is None else stamp_ms) * MS), payload=(cam, seq))


def test_seq_group_leaves_when_complete():
    j = ViewJoiner(cameras=["cam0", "cam1"])
    assert j.add(v("cam0", 0), 0) == []
    out = j.add(v("cam1", 0), 1 * MS)
    assert len(out) == 1 and out[0].reason == "complete"
    assert out[0].cameras == ["cam0", "cam1"] and out[0].late_views == []
    assert out[0].latest.camera == "cam1"


def test_deadline_emits_what_arrived_and_names_the_late_view():
    j = ViewJoiner(cameras=["cam0", "cam1", "cam2"], deadline_ms=30)
    j.add(v("cam0", 5), 0)
    j.add(v("cam1", 5), 2 * MS)
    assert j.poll(29 * MS) == []
    assert j.next_deadline_ns() == 30 * MS
    out = j.poll(30 * MS)
    assert [g.key for g in out] == [5] and out[0].reason == "deadline"
    assert out[0].late_views == ["cam2"]
    # the late view arrives after its group left: dropped and counted, no new group
    assert j.add(v("cam2", 5), 31 * MS) == []
    assert j.counters["late_dropped"] == 1 and j.pending == []


def test_newer_complete_group_pushes_older_ones_out_in_order():
    j = ViewJoiner(cameras=["cam0", "cam1"], deadline_ms=100)
    j.add(v("cam0", 1), 0)
    j.add(v("cam0", 2), 1 * MS)
    out = j.add(v("cam1", 2), 2 * MS)
    assert [(g.key, g.reason) for g in out] == [(1, "superseded"), (2, "complete")]
    assert out[0].late_views == ["cam1"]


def test_a_silent_camera_stops_delaying_groups():
    j = ViewJoiner(cameras=["cam0", "cam1"], kinds=("blobs",), deadline_ms=30)
    # markers of cam0 are learned: once seen, they are waited for
    j.add(v("cam0", 0), 0)
    j.add(v("cam0", 0, kind="markers"), 0)
    assert len(j.add(v("cam1", 0), 0)) == 1
    j.add(v("cam0", 1), 40 * MS)
    assert j.add(v("cam1", 1), 40 * MS) == []      # waits for cam0's markers
    late = j.poll(70 * MS)[0]
    assert late.late_streams == [("cam0", "markers")] and late.late_views == []
    # after expect_window groups without them, markers are no longer waited for
    t = 100
    for seq in range(2, 2 + j.expect_window + 1):
        j.add(v("cam0", seq), t * MS)
        j.add(v("cam1", seq), t * MS)
        j.poll((t + 30) * MS)
        t += 40
    j.add(v("cam0", 50), t * MS)
    assert [g.reason for g in j.add(v("cam1", 50), t * MS)] == ["complete"]


def test_stamp_join_pairs_nearest_stamps_within_tolerance():
    j = ViewJoiner(join="stamp", stamp_tolerance_ms=10, cameras=["cam0", "cam1"])
    j.add(v("cam0", 10, stamp_ms=1000), 0)
    j.add(v("cam0", 11, stamp_ms=1033), 0)
    out = j.add(v("cam1", 77, stamp_ms=1038), 1 * MS)   # cam1 counts its own seqs: 5 ms after 1033
    assert [(g.key // MS, g.reason) for g in out] == [(1000, "superseded"), (1033, "complete")]
    assert out[1].get("blobs")["cam1"].seq == 77
    # 20 ms from any pending group: starts its own
    j.add(v("cam0", 12, stamp_ms=1066), 2 * MS)
    j.add(v("cam1", 78, stamp_ms=1090), 2 * MS)
    assert len(j.pending) == 2


def test_duplicates_are_counted_and_latest_kept():
    j = ViewJoiner(cameras=["cam0", "cam1"])
    j.add(v("cam0", 3), 0)
    j.add(View("cam0", "blobs", 3, 0, payload="second"), 0)
    out = j.add(v("cam1", 3), 0)
    assert j.counters["duplicates"] == 1
    assert out[0].get("blobs")["cam0"].payload == "second"


def test_bad_join_mode_is_refused():
    with pytest.raises(ValueError, match="seq' or 'stamp"):
        ViewJoiner(join="nearest")


def test_flush_emits_everything_pending():
    j = ViewJoiner(cameras=["cam0", "cam1"])
    j.add(v("cam0", 1), 0)
    j.add(v("cam0", 2), 0)
    assert [g.key for g in j.flush()] == [1, 2] and j.pending == []


def test_a_dead_rig_camera_stops_delaying_groups():
    j = ViewJoiner(cameras=["cam0", "cam1", "cam2"], deadline_ms=30, expect_window=3)
    t, reasons = 0, []
    for seq in range(6):
        j.add(v("cam0", seq), t * MS)
        out = j.add(v("cam1", seq), t * MS) + j.poll((t + 30) * MS)
        reasons.append(out[0].reason)
        t += 40
    assert reasons[:3] == ["deadline"] * 3 and reasons[3:] == ["complete"] * 3
    j.add(v("cam2", 6), t * MS)            # it comes back: waited for again
    j.add(v("cam0", 6), t * MS)
    assert j.add(v("cam1", 6), t * MS)[0].reason == "complete"
    j.add(v("cam0", 7), (t + 40) * MS)
    assert j.add(v("cam1", 7), (t + 40) * MS) == []


def test_a_restarted_source_counting_from_zero_is_joined_afresh_a_resend_is_not():
    j = ViewJoiner(cameras=["a", "b"], deadline_ms=40)
    for seq in range(3):   # the first capture process, killed after three ticks
        j.add(v("a", seq), 0)
        j.add(v("b", seq), 0)
    assert j.counters["groups"] == 3
    # a view of an old tick (same stamps as before) is late; the new process's seq 0 is stamped later
    assert j.add(v("a", 1), 0) == [] and j.counters["late_dropped"] == 1
    j.add(v("a", 0, stamp_ms=5000), 0)
    (g,) = j.add(v("b", 0, stamp_ms=5000), 0)
    assert g.key == 0 and j.counters["source_restarts"] == 1
    # the new process re-sends its first tick (the handshake): a repeat of it, not a restart
    again = v("a", 0, stamp_ms=5000)
    assert j.repeats_the_first_group(again) and j.add(again, 0) == []
    assert j.counters["source_restarts"] == 1
    j.add(v("a", 1, stamp_ms=5033), 0)
    j.add(v("b", 1, stamp_ms=5033), 0)
    assert not j.repeats_the_first_group(v("a", 0, stamp_ms=5000))  # a newer tick left since

"""The pose-synthesiser shell under FakeNode: effectors/targets in, schema-valid skeletons out."""
import numpy as np
import pytest

from kagami.pose_synthesiser import service
from kagami.runtime.context import ServiceContext
from kagami.runtime.errors import ConfigError
from kagami.runtime.messages import decode, encode
from kagami.runtime.schemas import validate_message
from kagami.runtime.testing import FakeNode, make_message

T0 = 1_700_000_000_000_000_000
FACE = [0.0, -0.095, 1.21]


def points(left=(0.25, -0.35, 0.85), right=(-0.25, -0.35, 0.85)):
    def pt(p):
        return None if p is None else {"position": list(p), "residual_px": 0.4, "views": ["cam0", "cam1"],
                                       "confidence": 0.95}
    return {"face": pt(FACE), "left_hand": pt(left), "right_hand": pt(right)}


def effectors(seq, **kw):
    body = {"points": points(**kw), "panel": None, "views_joined": ["cam0", "cam1"], "late_views": []}
    return make_message("effectors", "effectors", body, seq=seq, stamp_ns=T0 + seq * 33_333_333)


def targets(seq, postures=None, **kw):
    body = {"points": points(**kw), "postures": postures or {"left_hand": "grasp", "right_hand": "open"},
            "source": "affordance-engine"}
    return make_message("targets", "targets", body, seq=seq, stamp_ns=T0 + seq * 33_333_333)


def run(inputs, **options):
    node = FakeNode(inputs=inputs, service="pose-synthesiser")
    ctx = ServiceContext.for_test(options={"height_m": 1.7, **options}, defaults=service.OPTIONS,
                                  service="pose-synthesiser")
    service.run(node, ctx)
    return node


def test_effectors_become_valid_skeletons():
    node = run([effectors(i, left=(0.25, -0.35 - 0.01 * i, 0.85)) for i in range(5)])
    out = node.on("skeleton")
    assert [m.seq for m in out] == list(range(5))
    for m in out:
        assert validate_message(m.wire) == []
        assert m.stamp_ns == T0 + m.seq * 33_333_333
        assert m.body["residual_m"] <= 1e-3
        assert m.body["flags"]["left_hand"]["reached"]
    np.testing.assert_allclose(out[-1].body["joints"]["left_hand"], [0.25, -0.39, 0.85], atol=1e-9)


def test_the_first_tick_re_sent_is_answered_not_relaxed_again():
    # the source re-sends its first tick until the last stages report it: however many copies come,
    # the run's skeletons are the same (a replay of a recording gives back the recorded skeleton)
    moving = [effectors(i, left=(0.25 + 0.03 * i, -0.35 - 0.02 * i, 0.85 + 0.04 * i)) for i in range(6)]
    once = run(moving).on("skeleton")
    node = run(moving[:1] * 3 + moving[1:])
    again = node.on("skeleton")
    assert [m.seq for m in again] == [0, 0, 0, 1, 2, 3, 4, 5]
    assert node.status.counters["inputs_resent"] == 2
    for a, b in zip(once, again[2:]):
        assert a.body["joints"] == b.body["joints"], f"seq {a.seq}"


def wire(msg):
    return decode([bytes(memoryview(f)) for f in encode(msg)]).wire


def test_the_input_schemas_accept_what_the_tests_send():
    assert validate_message(wire(targets(0))) == []
    assert validate_message(wire(effectors(0))) == []
    bad = targets(0, postures={"left_hand": "juggle", "right_hand": "open"})
    assert validate_message(wire(bad)) != []


def test_targets_override_effectors_and_carry_postures():
    inputs = [effectors(0), targets(1), effectors(1), targets(2), effectors(2)]
    node = run(inputs)
    out = node.on("skeleton")
    assert [m.seq for m in out] == [0, 1, 2]
    assert out[-1].body["postures"] == {"left_hand": "grasp", "right_hand": "open"}
    assert node.status.counters["effectors_superseded"] == 2


def test_effectors_resume_when_targets_stop():
    inputs = [targets(0), effectors(1), effectors(40)]          # 40 ticks = 1.3 s after the targets
    out = run(inputs, targets_timeout_s=0.5).on("skeleton")
    assert [m.seq for m in out] == [0, 40]


def test_a_malformed_targets_message_does_not_silence_the_effectors():
    bad = make_message("targets", "targets", {"points": "nowhere"}, seq=1, stamp_ns=T0 + 33_333_333)
    node = run([effectors(0), bad, effectors(1), effectors(2)])
    assert [m.seq for m in node.on("skeleton")] == [0, 1, 2]
    assert node.status.malformed == 1 and node.status.counters.get("effectors_superseded", 0) == 0


def test_malformed_messages_are_counted_and_skipped():
    bad = make_message("effectors", "effectors", {"points": [1, 2, 3]}, seq=1, stamp_ns=T0 + 1)
    worse = make_message("effectors", "effectors", "not a map", seq=2, stamp_ns=T0 + 2)
    node = run([effectors(0), bad, worse, effectors(3)])
    assert [m.seq for m in node.on("skeleton")] == [0, 3]


def test_unknown_posture_keeps_the_frame():
    node = run([targets(0, postures={"left_hand": "juggle", "right_hand": "pinch"})])
    out = node.on("skeleton")
    assert len(out) == 1 and out[0].body["postures"] == {"left_hand": "relaxed", "right_hand": "pinch"}


def test_hard_inputs_never_cost_a_frame():
    inputs = [effectors(0, left=(5.0, -9.0, 3.0), right=None),
              effectors(1, left=(0.0, 0.0, 0.9), right=(0.0, 0.0, 0.9)),
              effectors(2, left=(float("nan"), 0, 0), right=(1e30, 0, 0))]
    out = run(inputs).on("skeleton")
    assert len(out) == 3
    for m in out:
        assert validate_message(m.wire) == []
        assert m.body["residual_m"] <= 1e-3
    assert out[0].body["flags"]["left_hand"]["reached"] is False


def test_bad_option_is_refused():
    with pytest.raises(ConfigError):
        run([], face_heading="sideways")


def test_the_swivel_model_switched_on_in_the_graph_moves_the_elbows():
    """``--set pose-synthesiser.swivel=true`` (a string, as from the command line) reaches the core:
    same pins, same exact links, the elbows where the model puts them rather than where gravity does."""
    inputs = [effectors(i, left=(0.30, -0.30, 1.10), right=(-0.25, -0.35, 0.85)) for i in range(3)]
    paper = run(list(inputs)).on("skeleton")[-1].body
    ours = run(list(inputs), swivel="true", continuity="true").on("skeleton")[-1].body
    for body in (paper, ours):
        assert body["residual_m"] <= 1e-3
        assert np.allclose(body["joints"]["left_hand"], [0.30, -0.30, 1.10], atol=1e-6)
    moved = np.linalg.norm(np.subtract(ours["joints"]["left_elbow"], paper["joints"]["left_elbow"]))
    assert moved > 0.01

"""One Euro smoothing: it reduces jitter, its measured lag matches the stated one, gaps restart it."""
import numpy as np
import pytest

from kagami.triangulator.smoothing import OneEuroFilter, lag_s


def test_lag_on_a_ramp_matches_the_formula():
    f = OneEuroFilter(1, min_cutoff=1.0, beta=10.0)
    speed, dt = 0.5, 1 / 30
    for k in range(120):
        t = k * dt
        out = f(t, np.array([[speed * t, 0, 1.0]]))
    measured = (speed * t - out[0, 0]) / speed
    print(f"One Euro lag at 0.5 m/s: measured {1000 * measured:.1f} ms, stated {1000 * lag_s(0.5):.1f} ms")
    assert measured == pytest.approx(lag_s(0.5), rel=0.1)
    assert lag_s(0.0) == pytest.approx(1 / (2 * np.pi))


def test_reduces_jitter_of_a_still_point():
    rng = np.random.default_rng(0)
    f = OneEuroFilter(3)
    raw = 0.5 + rng.normal(0, 0.003, (300, 3, 3))
    out = np.array([f(k / 30, raw[k]) for k in range(300)])
    assert out[50:].std() < 0.5 * raw[50:].std()


def test_missing_points_and_gaps_restart():
    f = OneEuroFilter(2)
    f(0.0, np.array([[0, 0, 0], [1, 1, 1.0]]))
    out = f(1 / 30, np.array([[np.nan] * 3, [1.1, 1, 1]]))
    assert np.isnan(out[0]).all() and 1.0 < out[1, 0] < 1.1
    out = f(2 / 30, np.array([[5, 5, 5.0], [1.1, 1, 1]]))
    assert np.allclose(out[0], 5)             # restarted: passes through
    out = f(2.0, np.array([[9, 9, 9.0], [7, 7, 7.0]]))
    assert np.allclose(out, [[9] * 3, [7] * 3])  # gap > max_gap_s: everything restarts


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="min_cutoff > 0"):
        OneEuroFilter(1, min_cutoff=0)


def test_motion_gate_rejects_jumps_and_relocks():
    from kagami.triangulator.smoothing import MotionGate
    g = MotionGate(1, relock_frames=3)
    dt = 1 / 30
    for k in range(5):   # moving at 0.6 m/s
        assert g(k * dt, np.array([[0.6 * k * dt, 0, 1.0]]))[0]
    assert not g(5 * dt, np.array([[0.6 * 5 * dt + 0.12, 0, 1.0]]))[0]   # 12 cm off: rejected
    assert g(6 * dt, np.array([[0.6 * 6 * dt, 0, 1.0]]))[0]              # back on track
    for k in (7, 8):
        assert not g(k * dt, np.array([[0.5, 0.5, 1.0]]))[0]
    assert g(9 * dt, np.array([[0.5, 0.5, 1.0]]))[0]                      # third strike: relocked
    assert g(2.0, np.array([[-1.0, 0, 0]]))[0]                            # after a gap: fresh
    assert not g(2.0 + dt, np.array([[np.nan] * 3]))[0]
    assert g.rejected == 3


def test_motion_gate_says_what_continues_without_changing_its_state():
    """``continues``: the question the triangulator asks of an alternative point before taking it."""
    from kagami.triangulator.smoothing import MotionGate
    g = MotionGate(2)
    dt = 1 / 30
    assert not g.continues(0.0, np.zeros((2, 3))).any(), "nothing to judge by yet"
    for k in range(3):
        g(k * dt, np.array([[0.6 * k * dt, 0, 1.0], [np.nan] * 3]))
    near, far = [0.6 * 3 * dt, 0, 1.0], [0.6 * 3 * dt + 0.3, 0, 1.0]
    np.testing.assert_array_equal(g.continues(3 * dt, np.array([near, near])), [True, False])
    np.testing.assert_array_equal(g.continues(3 * dt, np.array([far, [np.nan] * 3])), [False, False])
    assert g.rejected == 0 and g.strikes.tolist() == [0, 0]
    assert g(3 * dt, np.array([near, [np.nan] * 3]))[0], "the state is the one before the questions"


def test_a_point_relocked_after_a_wrong_one_is_not_extrapolated_from_it():
    """CMU clip, 3 cameras: after the hand was missing for 3 frames, two views agreed on a wrong
    point (on the face, 0.7 m away), which the gate let through (after a gap a hand may have gone
    far); the right points after it were rejected, relocked on the third, and the next two rejected
    again, predicted from a velocity through the wrong point."""
    from kagami.triangulator.smoothing import MotionGate
    g = MotionGate(1, relock_frames=3)
    dt = 1 / 30
    hand = lambda k: np.array([[-0.2 + 0.2 * k * dt, 0.35, 0.95]])    # noqa: E731  (0.2 m/s)
    assert all(g(k * dt, hand(k))[0] for k in range(5))
    for k in (5, 6, 7):
        g(k * dt, np.full((1, 3), np.nan))
    assert g(8 * dt, np.array([[0.1, 0.26, 1.6]]))[0]                  # the wrong point, taken
    took = [bool(g(k * dt, hand(k))[0]) for k in range(9, 15)]
    assert took == [False, False, True, True, True, True], took


def test_a_velocity_through_a_wrong_point_is_not_believed():
    """Held-out placement, 2 cameras (frames 442-448): after a gap a wrong left hand (on the head,
    1.2 m off) was taken; the right point two frames later was rejected, the next one was within
    the wide allowance a point without a velocity gets, and the velocity between the two (13 m/s) then had the next
    two right points rejected.  A velocity over ``max_speed_m_s`` is not believed."""
    from kagami.triangulator.smoothing import MotionGate
    dt = 1 / 30
    hand = lambda k: np.array([[-1.12, -0.15 - 1.2 * (k - 2) * dt, 1.04]])   # noqa: E731  (1.2 m/s)
    took = {}
    for v_max in (6.0, 1e9):
        g = MotionGate(1, relock_frames=3, max_speed_m_s=v_max)
        assert g(0.0, np.array([[-1.07, 1.09, 0.84]]))[0]                    # fresh: the wrong point
        took[v_max] = [bool(g(k * dt, hand(k))[0]) for k in range(2, 7)]
    assert took[6.0] == [False, True, True, True, True], took          # 1.2 m in 2 frames: rejected
    assert took[1e9] == [False, True, False, False, True], "without the cap (as before): two more lost"

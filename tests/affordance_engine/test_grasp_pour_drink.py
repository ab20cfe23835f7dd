"""Graspable, pourable, fillable, drinkable on the tea scene, driven by scripted hands."""
from __future__ import annotations

import numpy as np

from aff_helpers import Driver, engine

TEAPOT_HANDLE = np.array([-0.62, -0.19, 1.00])
CUP_GRASP = np.array([-0.22, -0.44, 0.80])
POUR = np.array([-0.30, -0.42, 0.96])


def test_a_dwelling_hand_grasps_carries_and_puts_down_only_on_a_support():
    d = Driver(engine("tea"), noise_m=0.004)
    d.move("right_hand", TEAPOT_HANDLE, 1.0)
    d.hold(0.5)
    assert d.types() == [("grasp", "teapot")]
    pot = d.eng.state.objects["teapot"]
    assert pot.held_by == "right_hand" and d.steps[-1].targets["postures"]["right_hand"] == "grasp"
    # carried: the grasp point follows the hand
    d.move("right_hand", [-0.40, -0.30, 1.20], 1.0)
    step = d.hold(1.0)                       # still, in mid-air: no support below, not released
    assert pot.held_by == "right_hand" and len(d.types()) == 1
    assert np.linalg.norm(pot.position + [0.04, -0.01, 0.07] - d.hands["right_hand"]) < 0.01
    assert step.scene["objects"]["teapot"]["state"] == "held"
    # lowered onto the desk (2 cm above it) and held still: put down there
    d.move("right_hand", [-0.40, -0.35, 0.72 + 0.02 + 0.07], 1.0)
    d.hold(0.6)
    assert d.types()[-1] == ("release", "teapot")
    assert pot.held_by is None and abs(pot.position[2] - 0.72) < 1e-9
    assert d.events[-1]["detail"]["support"] == "desk"
    d.hold(1.0)                              # the hand stays on it: no grasp again until it leaves
    assert len(d.types()) == 2


def test_a_passing_hand_does_not_grasp():
    d = Driver(engine("tea"))
    d.move("right_hand", TEAPOT_HANDLE + [0.3, 0, 0], 0.5)
    d.move("right_hand", TEAPOT_HANDLE - [0.3, 0, 0], 1.0)   # sweeps through the handle at 0.6 m/s
    d.move("right_hand", CUP_GRASP + [0.0, 0.0, 0.06], 0.5)   # and rests 6 cm above the cup's grasp point
    d.hold(2.0)
    assert d.types() == []


def test_a_lost_hand_holds_the_object_then_puts_it_back():
    d = Driver(engine("tea"))
    d.move("left_hand", CUP_GRASP, 1.0)
    d.hold(0.5)
    d.move("left_hand", [-0.30, -0.40, 0.95], 1.0)
    cup = d.eng.state.objects["cup"]
    where = cup.position.copy()
    d.hold(2.0, lost=("left_hand",))                      # under lost_s (4 s): it stays put, held
    assert cup.held_by == "left_hand" and np.allclose(cup.position, where)
    assert d.steps[-1].scene["objects"]["cup"]["state"] == "lost"
    d.hold(2.5, lost=("left_hand",))                      # past lost_s: back where it was taken from
    assert d.types()[-1] == ("release", "cup") and d.events[-1]["detail"]["reason"] == "hand_lost"
    np.testing.assert_allclose(cup.position, [-0.22, -0.45, 0.72])


def test_pouring_tilts_over_the_cup_fills_it_and_drinking_empties_it():
    d = Driver(engine("tea"), noise_m=0.003)
    d.move("right_hand", TEAPOT_HANDLE, 1.0)
    d.hold(0.5)
    d.move("right_hand", POUR, 1.5)
    d.hold(2.5)
    cup = d.eng.state.objects["cup"]
    assert ("pour_start", "teapot") in d.types()
    assert d.eng.state.objects["teapot"].values["tilt_deg"] == 70.0       # max tilt over the cup
    d.move("right_hand", TEAPOT_HANDLE, 1.5)
    d.hold(0.6)
    fill = cup.values["fill"]
    assert 0.4 < fill < 1.0
    assert [t for t, _ in d.types()] == ["grasp", "pour_start", "pour_stop", "release"]
    assert d.events[2]["detail"]["into"] == "cup"
    # the cup's tea is drawn at its level
    tea = next(p for p in d.steps[-1].scene["objects"]["cup"]["parts"] if p["name"] == "tea")
    assert abs(tea["size"][2] - fill * 0.08) < 1e-6
    # take the cup to the face: one drink, the level falls
    d.move("right_hand", REST_R := np.array([-0.20, -0.40, 0.765]), 1.0)
    d.move("left_hand", CUP_GRASP, 1.0)
    d.hold(0.5)
    d.move("left_hand", d.face + [0.0, -0.075, 0.015], 1.5)
    d.hold(1.5)
    assert d.types()[-2:] == [("grasp", "cup"), ("drink", "cup")]
    assert cup.values["fill"] < fill - 0.3 and cup.state == "drinking"
    d.move("left_hand", CUP_GRASP, 1.5)
    d.hold(0.6)
    assert d.types()[-1] == ("release", "cup")
    assert np.linalg.norm(cup.position - [-0.22, -0.45, 0.72]) < 0.01
    assert REST_R is not None


def test_the_tilt_is_the_engines_not_outside_the_pouring_spot():
    d = Driver(engine("tea"))
    d.move("right_hand", TEAPOT_HANDLE, 1.0)
    d.hold(0.5)
    d.move("right_hand", POUR + [0.0, 0.0, 0.40], 1.0)      # above the cup but too high to pour
    d.hold(1.5)
    assert d.eng.state.objects["teapot"].values["tilt_deg"] == 0.0
    assert "pour_start" not in [t for t, _ in d.types()]


def test_a_hand_lost_on_its_way_to_the_handle_took_it_but_a_still_hand_dropping_out_takes_nothing():
    d = Driver(engine("tea"))
    d.move("right_hand", CUP_GRASP + [0.02, 0.04, -0.035], 0.5)   # rests 5.7 cm from the cup's grasp point
    d.hold(1.0, lost=("right_hand",))                                # the tracker drops it there
    assert d.types() == []
    d.move("right_hand", [-0.40, -0.30, 1.0], 1.0)
    d.move("right_hand", TEAPOT_HANDLE + [0.06, 0.0, 0.0], 1.0)      # out of sight 6 cm short of the handle
    d.hold(0.5, lost=("right_hand",))
    assert d.types() == [("grasp", "teapot")] and d.events[0]["detail"]["inferred"] is True
    assert d.eng.state.objects["teapot"].state == "lost"
    d.move("right_hand", POUR, 1.0)                                   # seen again: it is in the hand
    assert d.eng.state.objects["teapot"].state == "held"
    assert np.linalg.norm(d.eng.state.affordance("teapot", "graspable").grasp_point() - POUR) < 0.01

"""Geometric measures over agents: crossed feet, foot sliding."""
from __future__ import annotations

import numpy as np
import pytest

from pushstep.physics.measures import (feet_crossed, foot_sliding_increment, foot_slip_increment, slip_by_stance_phase,
                                       step_onsets)


def _stance(heading: np.ndarray, left_offset: float, along: float = 0.0) -> np.ndarray:
    """(N, 2, 2) sole centres of bodies at ``heading``: the left sole ``left_offset`` to the left of the right
    one (negative: crossed) and ``along`` ahead of it."""
    fwd = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    left = np.stack([-np.sin(heading), np.cos(heading)], axis=-1)
    right_sole = np.array([0.3, -1.2]) + 0.1 * fwd
    return np.stack([right_sole + left_offset * left + along * fwd, right_sole], axis=1)


def test_crossed_feet_are_seen_at_every_heading():
    heading = np.linspace(-np.pi, np.pi, 37)
    assert not feet_crossed(_stance(heading, 0.18), heading).any()  # quiet stance
    assert not feet_crossed(_stance(heading, 0.02, along=0.3), heading).any()  # a long step, feet in their lanes
    assert feet_crossed(_stance(heading, -0.1, along=0.1), heading).all()  # a crossover step
    # Measured against the body's heading, not the world's: a body turned by 180 deg reads mirrored feet.
    assert feet_crossed(_stance(heading, 0.18), heading + np.pi).all()


def test_sliding_counts_horizontal_travel_of_feet_on_the_ground_only():
    before = np.zeros((3, 2, 3))
    after = before.copy()
    after[:, 0] = [0.03, 0.04, 0.02]  # left foot: 5 cm across the floor, 2 cm up
    after[:, 1] = [0.0, 0.0, 0.10]  # right foot: straight up (a lift-off is not a slide)
    both = np.ones((3, 2), dtype=bool)
    lifted = np.array([[True, True], [True, False], [False, True]])
    landed = np.array([[True, True], [False, True], [True, True]])
    np.testing.assert_allclose(foot_sliding_increment(before, after, both, both), 0.05)
    # A foot counts only while it touches the ground before and after the step (the swing and the landing do not).
    np.testing.assert_allclose(foot_sliding_increment(before, after, landed, lifted), [0.05, 0.0, 0.0])


def _roll_about_toe_edge(points: np.ndarray, angle_rad: float) -> np.ndarray:
    """Points (..., 3) of a foot pitched heel-up by ``angle_rad`` about its toe edge (x = 0.206, z = 0)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, z = points[..., 0] - 0.206, points[..., 2]
    return np.stack([0.206 + c * x - s * z, points[..., 1], s * x + c * z], axis=-1)


def test_slip_ignores_a_foot_rolling_onto_its_toes_that_moves_its_ankle_but_counts_a_flat_slide():
    corners = np.array([[-0.06, -0.048, 0.0], [-0.06, 0.048, 0.0], [0.206, -0.048, 0.0], [0.206, 0.048, 0.0]])
    ankle = np.array([0.0, 0.0, 0.068])
    rolled_corners, rolled_ankle = _roll_about_toe_edge(corners, 0.35), _roll_about_toe_edge(ankle, 0.35)
    on_ground = np.ones((1, 2), dtype=bool)
    # left foot rolls heel-up onto its toe edge, right foot stands still
    before = np.broadcast_to(corners, (1, 2, 4, 3)).copy()
    after = before.copy()
    after[0, 0] = rolled_corners
    ankles_before = np.broadcast_to(ankle, (1, 2, 3)).copy()
    ankles_after = ankles_before.copy()
    ankles_after[0, 0] = rolled_ankle
    assert foot_sliding_increment(ankles_before, ankles_after, on_ground, on_ground)[0] > 0.01  # the ankle moved 1.1 cm
    np.testing.assert_allclose(foot_slip_increment(before, after, on_ground, on_ground), 0.0, atol=1e-12)
    # both feet slide flat by 3 cm and 4 cm: every corner moves by the slide
    slid = before + np.array([[[[0.03, 0.0, 0.0]], [[0.0, 0.04, 0.0]]]])
    np.testing.assert_allclose(foot_slip_increment(before, slid, on_ground, on_ground), 0.07)
    lifted = np.array([[True, False]])
    np.testing.assert_allclose(foot_slip_increment(before, slid, on_ground, lifted), 0.03)


def test_slip_is_split_by_where_in_a_stance_it_happened():
    # one agent; left foot: grounded from the start, lifts off after step 5 (contact[6] False), lands at 9,
    # grounded to the end; right foot grounded throughout. Every grounded step slips 1 cm on each foot.
    steps = 20
    contact = np.ones((steps + 1, 1, 2), dtype=bool)
    contact[6:9, 0, 0] = False
    slip = (contact[:-1] & contact[1:]) * 0.01
    phases = slip_by_stance_phase(slip, contact, window=2)
    # left: steps 3, 4 end its first stance (lifting); 9, 10 begin its second (landing); right never lifts
    np.testing.assert_allclose(phases["landing"], [0.02])
    np.testing.assert_allclose(phases["lifting"], [0.02])
    total = slip.sum(axis=(0, 2))
    np.testing.assert_allclose(phases["landing"] + phases["lifting"] + phases["standing"], total)
    # a one-step stance is all landing, never counted twice
    short = np.zeros((6, 1, 2), dtype=bool)
    short[2:4, 0, 0] = True  # down at 2, up after 3: one grounded step (2 -> 3)
    slip_short = (short[:-1] & short[1:]) * 0.05
    split = slip_by_stance_phase(slip_short, short)
    np.testing.assert_allclose([split["landing"][0], split["lifting"][0], split["standing"][0]], [0.05, 0.0, 0.0])
    with pytest.raises(ValueError, match="one more step"):
        slip_by_stance_phase(slip, contact[:-1])


def test_distance_outside_hull_is_zero_inside_and_euclidean_outside_a_two_foot_support():
    from pushstep.physics.measures import distance_outside_hull
    rng = np.random.default_rng(3)
    # two 0.24 x 0.1 m soles 0.2 m apart, their corners in random order
    left = np.array([[-0.12, 0.05], [0.12, 0.05], [0.12, 0.15], [-0.12, 0.15]])
    right = left - [0.0, 0.2]
    corners = np.concatenate([left, right])[rng.permutation(8)]
    probes = np.array([[0.0, 0.0], [0.11, -0.14], [0.3, 0.0], [0.0, 0.4], [0.22, 0.25], [-0.12, 0.0]])
    expected = [0.0, 0.0, 0.18, 0.25, np.hypot(0.1, 0.1), 0.0]
    got = distance_outside_hull(probes, np.broadcast_to(corners, (6, 8, 2)), np.ones((6, 8), bool))
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_distance_outside_hull_uses_only_the_masked_points():
    from pushstep.physics.measures import distance_outside_hull
    left = np.array([[-0.12, 0.05], [0.12, 0.05], [0.12, 0.15], [-0.12, 0.15]])
    corners = np.concatenate([left, left - [0.0, 0.2]])[None].repeat(3, axis=0)
    mask = np.zeros((3, 8), bool)
    mask[0, :4] = True        # left foot alone: the midpoint between the feet is 0.05 m off it
    mask[1, 0] = True         # a single point: plain distance
    mask[2, [0, 1]] = True    # a segment: distance to the segment
    got = distance_outside_hull(np.array([[0.0, 0.0], [0.0, 0.05], [0.0, 0.0]]), corners, mask)
    np.testing.assert_allclose(got, [0.05, 0.12, 0.05], atol=1e-9)
    assert distance_outside_hull(np.zeros((1, 2)), corners[:1], np.zeros((1, 8), bool))[0] == np.inf


def test_a_step_is_a_lift_off_that_stays_up_and_a_flicker_is_not():
    frames = 12
    contact = np.ones((frames, 4, 2), bool)
    contact[3, 0, 1] = False                 # agent 0: a one-frame flicker of the right foot at 3 ...
    contact[6:10, 0, 0] = False              # ... then the left foot up for 4 frames from 6: its step
    contact[2:5, 1, 1] = False               # agent 1: right foot up 3 frames from 2: a step, but before `after`
    contact[8:10, 2, 0] = False              # agent 2: up 2 frames, too short
    contact[10:, 3, 1] = False               # agent 3: up at 10, but the trial ends before its air time shows
    np.testing.assert_array_equal(step_onsets(contact, after=2, min_air=3), [6, -1, -1, -1])
    np.testing.assert_array_equal(step_onsets(contact, after=1, min_air=3), [6, 2, -1, -1])
    np.testing.assert_array_equal(step_onsets(contact, after=2, min_air=1), [3, -1, 8, 10])


def test_step_onsets_rejects_a_zero_air_time():
    with pytest.raises(ValueError, match="min_air"):
        step_onsets(np.ones((4, 1, 2), bool), after=0, min_air=0)

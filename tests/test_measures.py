"""Geometric measures over agents: crossed feet, foot sliding."""
from __future__ import annotations

import numpy as np

from pushstep.physics.measures import feet_crossed, foot_sliding_increment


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

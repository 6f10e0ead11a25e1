"""Stepping turns in place: the pendulum behind them, their steps, and whole clips through the check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pushstep.learn.reference_states import clip_states
from pushstep.motion.check import check_clip
from pushstep.motion.clip import clip_kinematics
from pushstep.motion.lipm import GRAVITY
from pushstep.motion.synth import SynthConfig, quality_faults
from pushstep.motion.turn import (TurnConfig, implied_cop, pendulum_com, synthesize_turn, turn_name,
                                  turn_steps)

FEET = np.array([[0.058, 0.09], [0.058, -0.09]])
OMEGA0 = math.sqrt(GRAVITY / 0.961)


@pytest.fixture(scope="module")
def left90():
    return synthesize_turn(90.0)


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.T
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_pendulum_com_follows_the_cop_and_rests_at_both_ends():
    dt = 1 / 150
    t = np.arange(450) * dt
    cop = np.zeros((len(t), 2))
    cop[(t > 1.0) & (t < 2.0), 1] = 0.08   # the CoP moves onto a foot for a second, then back
    com = pendulum_com(cop, dt, OMEGA0, 2e-4)
    np.testing.assert_allclose(com[:2], 0.0, atol=1e-6)
    np.testing.assert_allclose(com[-2:], 0.0, atol=1e-6)
    error = np.linalg.norm(implied_cop(com, dt, OMEGA0) - cop[1:-1], axis=1)
    # a CoP that jumps cannot be followed exactly by a smooth CoM; away from the jumps it is
    assert error.max() < 0.08 and np.median(error) < 0.005
    # the CoM anticipates: it starts toward the foot before the CoP gets there, and never passes it
    assert com[int(0.95 / dt), 1] > 0.005 and com[:, 1].max() < 0.08
    with pytest.raises(ValueError):
        pendulum_com(cop[:5], dt, OMEGA0, 2e-4)


def test_turn_steps_alternate_inside_foot_first_and_end_side_by_side():
    rng = np.random.default_rng(0)
    steps, yaws, _ = turn_steps(90.0, FEET, TurnConfig(), rng)
    assert [s.foot for s in steps] == [0, 1, 0, 1]          # a left turn leads with the left foot
    assert [y[1] for y in yaws] == pytest.approx([math.pi / 4] * 2 + [math.pi / 2] * 2)
    left, right = steps[-2].end, steps[-1].end
    # both soles end rotated by 90 deg about the feet's midpoint: left foot behind, right ahead
    np.testing.assert_allclose(left, [0.058 - 0.09, 0.0], atol=1e-9)
    np.testing.assert_allclose(right, [0.058 + 0.09, 0.0], atol=1e-9)
    assert all(s.t_land > s.t_lift for s in steps)
    assert all(b.t_lift >= a.t_land for a, b in zip(steps, steps[1:]))   # one foot in the air at a time
    right_first, _, _ = turn_steps(-30.0, FEET, TurnConfig(), rng)
    assert [s.foot for s in right_first] == [1, 0]
    for bad in (0.0, math.nan):
        with pytest.raises(ValueError, match="turn_deg"):
            turn_steps(bad, FEET, TurnConfig(), rng)


def test_a_turn_clip_ends_facing_the_new_heading_and_passes_the_check(left90):
    yaw = np.degrees(_yaw(left90.root_quat))
    assert abs(yaw[0]) < 1.0 and yaw[-1] == pytest.approx(90.0, abs=1.0)
    assert np.all(np.diff(yaw) > -0.5)                       # it turns one way
    assert left90.name == turn_name(90.0) == "turn_l090" and turn_name(-135.0) == "turn_r135"
    report = check_clip(left90)
    assert report["turn_deg"] == pytest.approx(90.0, abs=1.0)
    assert len(report["steps"]) == 4 and report["crossover_steps"] == 0
    assert report["max_foot_penetration_m"] < 1e-3 and report["max_stance_foot_sliding_m"] < 1e-3
    assert report["joint_limit_violations"] == 0 and not report["any_nan"]
    assert quality_faults(left90, SynthConfig()) == []
    assert left90.meta.force_N is None and left90.meta.extra["target_heading_deg"] == 90.0


def test_the_clip_cop_stays_under_the_stance_foot(left90):
    """The clip's own CoM, as a pendulum (CoP = x - x''/omega0^2), balances on the stance sole whenever one
    foot is in the air."""
    kin = clip_kinematics(left90)
    cop = implied_cop(kin.com[:, :2], 1.0 / left90.fps, OMEGA0)
    sole_ids = [i for i, n in enumerate(kin.site_names) if "_sole_" in n]
    sole = kin.site_pos[1:-1][:, sole_ids].reshape(len(cop), 2, 4, 3)
    single = 0
    for k in range(len(cop)):
        down = [f for f in (0, 1) if sole[k, f, :, 2].max() < 0.005]
        assert down, f"frame {k + 1}: both feet in the air"
        if len(down) == 1:
            single += 1
            # within the sole's bounding box, with 2 cm for the 30 fps second difference
            corners = sole[k, down[0], :, :2]
            assert np.all(cop[k] >= corners.min(axis=0) - 0.02) and np.all(cop[k] <= corners.max(axis=0) + 0.02)
    assert single >= 4 * 8   # four steps of ~0.4 s at 30 fps


def test_turn_clips_start_episodes_that_reward_completing_the_turn(left90):
    states = clip_states([left90])
    # the reward's reference heading is where the clip turns to, not where it started
    np.testing.assert_allclose(states.heading0, _yaw(left90.root_quat[:1])[0] + math.pi / 2, atol=1e-9)

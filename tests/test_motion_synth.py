"""Generated push recovery: pendulum physics, step planning, and two full clips through the check."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pushstep.body.skeleton import skeleton
from pushstep.motion.check import check_clip
from pushstep.motion.lipm import CAPTURED_SPEED as CAPTURED, BalanceConfig, push_profile, simulate_push
from pushstep.motion.synth import SynthConfig, UncapturedPush, clip_name, crossing_detour, synthesize_clip

FEET = np.array([[0.058, 0.09], [0.058, -0.09]])
CFG = BalanceConfig()


def _run(angle, force, duration=0.2):
    return simulate_push(angle, force, duration, 0.5, CFG, FEET, preferred_foot=1)


def test_push_profile_integrates_to_duration():
    t = np.linspace(0, 2, 200001)
    assert np.trapezoid(push_profile(t, 0.5, 0.2), t) == pytest.approx(0.2, abs=1e-5)


def test_pendulum_obeys_newton_with_the_push():
    tr = _run(0.0, 150.0)
    # Sample i logs the state before its update; the update's CoP is the next sample's.
    w2 = CFG.omega0 ** 2
    acc = w2 * (tr.com[:-1] - tr.cop[1:]) + tr.force[:-1] / CFG.mass_kg
    np.testing.assert_allclose(tr.com_acc[:-1], acc, atol=1e-9)
    dv = np.diff(tr.com_vel, axis=0)
    np.testing.assert_allclose(dv, tr.com_acc[:-1] / CFG.sample_hz, atol=1e-9)
    # Momentum: the push impulse minus what the CoP offset took away.
    dt = 1.0 / CFG.sample_hz
    gravity_impulse = CFG.mass_kg * w2 * np.sum(tr.com[:-1] - tr.cop[1:], axis=0) * dt
    push_impulse = np.sum(tr.force[:-1], axis=0) * dt
    np.testing.assert_allclose(CFG.mass_kg * (tr.com_vel[-1] - tr.com_vel[0]), push_impulse + gravity_impulse,
                               atol=1e-6)
    assert push_impulse[0] == pytest.approx(150.0 * 0.2, rel=1e-3)


def test_small_push_is_absorbed_without_a_step_and_settles():
    tr = _run(0.0, 70.0)
    assert tr.steps == []
    assert np.linalg.norm(tr.com_vel[-1]) < 1e-3
    # The ankle strategy moves the CoP forward while the push acts.
    assert tr.cop[:, 0].max() > 0.1


@pytest.mark.parametrize("angle", [0, 90, 135, 180, 270])
def test_large_push_steps_beyond_the_xcom_after_300ms(angle):
    tr = _run(angle, 200.0)
    recovery = [s for s in tr.steps if s.kind == "recovery"]
    assert 1 <= len(recovery) <= 2 and tr.steps[-1].kind == "closing"
    d = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
    first = recovery[0]
    assert first.t_lift - 0.5 >= CFG.step_onset_min_s - 1e-9
    assert (first.end - first.xcom_at_land) @ d > 0.02
    assert np.linalg.norm(tr.com_vel[-1]) < 0.01


@pytest.mark.parametrize("angle", [0, 90, 180, 225])
def test_step_length_grows_with_the_push(angle):
    lengths = []
    for force in (150.0, 175.0, 200.0):
        steps = [s for s in _run(angle, force).steps if s.kind == "recovery"]
        lengths.append(np.linalg.norm(steps[0].end - steps[0].start) if steps else 0.0)
    assert lengths[0] > 0 and all(b > a for a, b in zip(lengths, lengths[1:]))


def test_sustained_push_leans_into_it_steps_and_closes_after_it_ends():
    duration, force = 1.0, 110.0
    tr = _run(0.0, force, duration)
    assert tr.captured and np.linalg.norm(tr.com_vel[-1]) < 0.01
    recovery = [s for s in tr.steps if s.kind == "recovery"]
    closing = [s for s in tr.steps if s.kind == "closing"]
    assert recovery and len(closing) == 1
    assert closing[0].t_lift >= 0.5 + duration - 1e-9
    # Holding against a steady force F needs the CoP ahead of the CoM by F / (m omega0^2) on average.
    pushed = (tr.t > 0.5 + 0.4) & (tr.t < 0.5 + duration)
    lead = (tr.cop[pushed] - tr.com[pushed])[:, 0]
    assert lead.mean() > 0.5 * force / (CFG.mass_kg * CFG.omega0 ** 2)


def test_feet_walk_with_a_sustained_push():
    # Backwards, 110 N for 1 s: after the first step the body keeps travelling and the other foot, out of its
    # hip's reach, follows before the push ends (one long step alone would leave it dragging behind).
    tr = _run(180.0, 110.0, 1.0)
    recovery = [s for s in tr.steps if s.kind == "recovery"]
    assert tr.captured and len(recovery) >= 2
    assert recovery[0].foot != recovery[1].foot and recovery[1].t_lift < 0.5 + 1.0
    assert all((s.end - s.start)[0] < -0.3 for s in recovery[:2])


def test_a_push_beyond_the_steps_allowed_is_not_captured():
    tr = _run(0.0, 200.0, 1.3)
    assert not tr.captured
    assert sum(s.kind == "recovery" for s in tr.steps) == CFG.max_recovery_steps


def test_uncaptured_push_makes_no_clip_and_names_say_the_duration():
    with pytest.raises(UncapturedPush):
        synthesize_clip(0.0, 200.0, False, SynthConfig(), seed=0, duration_s=1.3)
    assert clip_name(90, 70, False) == "push_a090_f070_open"
    assert clip_name(90, 70, True, 1.0) == "push_a090_f070_1000ms_wall"


@pytest.fixture(scope="module")
def wall_clip():
    return synthesize_clip(0.0, 200.0, True, SynthConfig(), seed=0)


@pytest.fixture(scope="module")
def back_clip():
    return synthesize_clip(180.0, 150.0, False, SynthConfig(), seed=0)


@pytest.mark.parametrize("name", ["wall_clip", "back_clip"])
def test_clip_passes_the_physical_checks(request, name):
    clip = request.getfixturevalue(name)
    report = check_clip(clip)
    assert report["max_foot_penetration_m"] <= 0.01
    assert report["max_stance_foot_sliding_m"] <= 0.01
    assert report["joint_limit_violations"] == 0
    assert report["recovery_steps"] >= 1 and report["xcom_margin_m"] > 0
    assert report["step_onset_after_push_s"] >= 0.3 - 1e-9
    # Starts and ends in quiet stance.
    vel = np.diff(clip.root_pos, axis=0) * clip.fps
    assert np.abs(vel[:5]).max() < 1e-6 and np.abs(vel[-5:]).max() < 0.02


def test_arms_rise_toward_the_wall_only_when_pushed_toward_it(wall_clip, back_clip):
    sk = skeleton()
    flex = sk.joint_index("left_shoulder_flex")
    assert np.degrees(wall_clip.joint_angles[:, flex]).max() > 60
    assert np.degrees(back_clip.joint_angles[:, flex]).max() < 45
    assert np.degrees(wall_clip.joint_angles[-1, flex]) < 15  # lowered again by the end
    assert wall_clip.meta.extra["arms_raised"] and not back_clip.meta.extra["arms_raised"]


def test_generation_is_deterministic(back_clip):
    again = synthesize_clip(180.0, 150.0, False, SynthConfig(), seed=0)
    np.testing.assert_array_equal(again.qpos, back_clip.qpos)
    assert back_clip.fps == 30.0 and back_clip.meta.duration_s == 0.2


def _soles_overlap(a, b):
    from pushstep.motion.lipm import FOOT_HALF_LENGTH, FOOT_HALF_WIDTH

    return abs(a[0] - b[0]) < 2 * FOOT_HALF_LENGTH and abs(a[1] - b[1]) < 2 * FOOT_HALF_WIDTH


@pytest.mark.parametrize("angle", [90.0, 270.0])
def test_a_strong_held_sideways_push_is_caught_with_a_crossover_step(angle):
    # 150 N for 1 s from the side: side-steps alone (the trailing foot stopping beside the leading one) cannot keep
    # up; with crossover steps the trailing foot lands past the stance foot, in front of it, and the body comes to rest.
    tr = _run(angle, 150.0, 1.0)
    assert tr.captured and np.linalg.norm(tr.com_vel[-1]) < CAPTURED
    feet = tr.feet_rest.copy()
    crossed = 0
    for s in tr.steps:
        stance = feet[1 - s.foot]
        side = 1.0 if s.foot == 0 else -1.0
        if side * (s.end[1] - stance[1]) < 0:
            crossed += 1
            assert s.end[0] - stance[0] >= CFG.crossover_ahead_m - 1e-9
        assert not _soles_overlap(s.end, stance)
        feet[s.foot] = s.end
    assert crossed >= 1
    without = simulate_push(angle, 150.0, 1.0, 0.5, replace(CFG, crossover=False), FEET, preferred_foot=1)
    assert not without.captured


def test_sagittal_pushes_never_cross_the_feet():
    for angle, force in ((0.0, 150.0), (180.0, 110.0), (0.0, 110.0)):
        tr = _run(angle, force, 1.0)
        feet = tr.feet_rest.copy()
        for s in tr.steps:
            side = 1.0 if s.foot == 0 else -1.0
            assert side * (s.end[1] - feet[1 - s.foot][1]) >= CFG.min_width_m - 1e-9
            feet[s.foot] = s.end


def test_a_crossing_swing_goes_around_the_stance_foot():
    stance = np.array([0.0, 0.5])
    start, end = np.array([0.05, 0.1]), np.array([0.1, 0.8])  # right foot crossing over the left one
    detour = crossing_detour(start, end, stance, foot=1, clearance=0.2)
    h = np.linspace(0.0, 1.0, 2001)
    path = start + (end - start) * h[:, None] + np.outer(detour * np.sin(np.pi * h), [1.0, 0.0])
    at_lane = np.argmin(np.abs(path[:, 1] - stance[1]))
    assert path[at_lane, 0] - stance[0] == pytest.approx(0.2, abs=2e-3)
    # Landing behind: the detour goes behind. A step that does not cross needs none.
    assert crossing_detour(start, np.array([-0.1, 0.8]), stance, 1, 0.2) < 0
    assert crossing_detour(start, np.array([0.1, 0.3]), stance, 1, 0.2) == 0.0

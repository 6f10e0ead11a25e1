import numpy as np

from pushstep.body.skeleton import skeleton
from pushstep.learn.trials import run_trials


def hold(obs: np.ndarray) -> np.ndarray:
    return np.zeros((len(obs), skeleton().dof))  # PD hold of the neutral stance


def test_a_push_behind_the_spine_turns_the_body_only_when_it_has_a_sideways_part():
    # the push acts 11 cm behind the trunk's axis: from behind (0 deg) its line passes the axis, no yaw moment;
    # from the side (90 / 270 deg) it has an 11 cm lever about the vertical and twists the standing body
    angles = np.array([0.0, 90.0, 270.0])
    res = run_trials(hold, angles, np.full(3, 40.0), np.full(3, 1.0), onset_s=0.5, seconds=2.5, seed=0)
    assert res.success.all()
    assert np.all(res.heading_peak_deg >= res.heading_dev_deg - 1e-9)
    assert res.heading_peak_deg[1] > 0.5 and res.heading_peak_deg[2] > 0.5
    assert res.heading_peak_deg[0] < 0.25 * min(res.heading_peak_deg[1], res.heading_peak_deg[2])


def test_a_held_stance_pushed_hard_lets_the_capture_point_leave_it_and_a_light_push_does_not():
    # PD hold never steps: 250 N from behind carries the XCoM past the toes while both feet stay down (or the body
    # topples), 20 N keeps it over the feet
    res = run_trials(hold, np.zeros(2), np.array([20.0, 250.0]), np.full(2, 1.0), onset_s=0.3, seconds=1.5, seed=0)
    assert res.capture_out_cm[0] == 0.0 and np.isnan(res.first_lift_off_s[0])
    assert res.capture_out_cm[1] > 5.0
    # a step is a lift-off that stays up: never before the first lift-off, and the stance it ends held at least as
    # long (the toppling 250 N body's feet leave the ground as it tips: that counts as its step)
    assert np.isnan(res.first_step_s[0]) and res.capture_out_step_cm[0] == 0.0
    assert res.first_step_s[1] >= res.first_lift_off_s[1] and res.capture_out_step_cm[1] >= res.capture_out_cm[1]

import numpy as np

from pushstep.learn.sector_curriculum import capped_forces, step_ceilings


def test_capped_forces_are_uniform_up_to_the_ceiling_and_leave_unpushed_episodes_alone():
    rng = np.random.default_rng(0)
    force = rng.uniform(70.0, 250.0, 20000)
    force[:1000] = 0.0
    ceiling = np.where(np.arange(20000) % 2 == 0, 100.0, 400.0)
    out = capped_forces(force, 70.0, 250.0, ceiling)
    assert (out[:1000] == 0.0).all()
    low_cap, no_cap = out[1000:][ceiling[1000:] == 100.0], out[1000:][ceiling[1000:] == 400.0]
    assert low_cap.min() >= 70.0 and low_cap.max() <= 100.0
    assert abs(low_cap.mean() - 85.0) < 0.5  # uniform on [70, 100]
    np.testing.assert_array_equal(no_cap, force[1000:][ceiling[1000:] == 400.0])  # above F_max: the draw as it was


def test_capped_forces_never_go_below_the_curriculum_low():
    out = capped_forces(np.array([60.0, 80.0]), 60.0, 80.0, np.array([10.0, 10.0]))
    np.testing.assert_array_equal(out, [60.0, 60.0])


def test_ceilings_step_up_and_down_by_their_own_episodes_and_keep_counting_otherwise():
    ceilings = np.array([100.0, 100.0, 100.0, 40.0])
    fell = np.array([1, 15, 1, 20])
    survived = np.array([19, 5, 2, 0])
    new, f, s = step_ceilings(ceilings, fell, survived, episodes=20, threshold=0.75, lower=0.4, step_N=10.0,
                              start_N=40.0, final_N=250.0)
    np.testing.assert_array_equal(new, [110.0, 90.0, 100.0, 40.0])  # up, down, too few to decide, floor
    np.testing.assert_array_equal(f, [0, 0, 1, 0])
    np.testing.assert_array_equal(s, [0, 0, 2, 0])
    top, _, _ = step_ceilings(np.array([250.0]), np.array([0]), np.array([20]), 20, 0.75, 0.4, 10.0, 40.0, 250.0)
    assert top[0] == 250.0

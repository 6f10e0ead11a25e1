import numpy as np
import pytest

from pushstep.world.batch import BatchedWorlds


def test_batched_worlds_are_isolated_and_concatenate_in_order():
    batch = BatchedWorlds(5, shards=2, wall_distance_m=1.0)
    assert [s.scene.n_agents for s in batch.sims] == [2, 3]
    first = batch.sims[0]
    first.pushes.force_N[0] = 150.0
    first.pushes.onset_s[0] = 0.0
    first.pushes.duration_s[0] = 0.5
    batch.reset()
    sk = batch.skeleton
    for _ in range(20):
        batch.control_step(np.tile(sk.neutral_qpos[7:], (5, 1)))
    m = batch.measure()
    assert m.com.shape == (5, 3) and m.fallen.shape == (5,)
    speed = np.linalg.norm(m.com_velocity[:, :2], axis=1)
    assert speed[0] > 0.3  # the pushed world moves
    assert np.all(speed[1:] < 0.05)  # the others stand still: no cross-talk
    # Worlds are the same physics at different places: quiet ones agree to numerical precision.
    assert np.ptp(m.com[1:, 2]) < 1e-6
    assert m.com[3, :2] - m.bos_centre[3] == pytest.approx(m.com[4, :2] - m.bos_centre[4], abs=1e-6)
    batch.close()


def test_batched_worlds_reject_bad_sizes():
    with pytest.raises(ValueError, match="n_worlds"):
        BatchedWorlds(0)

import numpy as np
import pytest

from pushstep.io.trajectories import TrajectoryRecorder
from pushstep.world.layouts import line
from pushstep.world.scene import build_scene
from pushstep.world.sim import Simulation


def test_crowd_trajectories_load_in_pedpy(tmp_path):
    pedpy = pytest.importorskip("pedpy")
    scene = build_scene(line(3, spacing=0.8))
    sim = Simulation(scene)
    sim.reset()
    recorder = TrajectoryRecorder(fps=scene.config.control_hz)
    for _ in range(10):
        sim.control_step()
        recorder.add(sim.measure().com)
    path = recorder.write_pedpy(tmp_path / "traj.txt")
    data = pedpy.load_trajectory_from_txt(trajectory_file=path)
    assert data.frame_rate == pytest.approx(30.0)
    frame = data.data[data.data["frame"] == 9].sort_values("id")
    assert frame[["x", "y"]].to_numpy() == pytest.approx(recorder.array()[9, :, :2], abs=1e-4)


def test_recorder_rejects_bad_input():
    with pytest.raises(ValueError, match="fps"):
        TrajectoryRecorder(fps=0)
    recorder = TrajectoryRecorder(fps=30)
    recorder.add(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="agents"):
        recorder.add(np.zeros((3, 3)))

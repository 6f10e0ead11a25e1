"""The turn-back probe: standing agents told they stand off their start heading."""
from __future__ import annotations

import numpy as np
import pytest

from pushstep.learn.envs import EnvConfig
from pushstep.learn.turn_back import mid_turn_trials, turn_back_trials

def test_a_holding_body_stays_where_it_stands_and_sees_the_offset():
    seen = []

    def hold(obs):
        seen.append(obs.copy())
        return np.zeros((len(obs), _dof()))

    result = turn_back_trials(hold, (-60.0, 45.0), EnvConfig(), seconds=1.0)
    # the offset is in the observation: cos and sin of (start heading - heading) end it
    np.testing.assert_allclose(seen[0][:, -2:], [[np.cos(np.radians(60.0)), np.sin(np.radians(60.0))],
                                                 [np.cos(np.radians(45.0)), -np.sin(np.radians(45.0))]], atol=1e-5)
    # PD hold of the neutral stance neither falls nor turns: nothing of the offset is undone
    assert result["fell"] == [False, False]
    np.testing.assert_allclose(result["final_deg"], [-60.0, 45.0], atol=2.0)
    assert abs(result["mean_undone_fraction"]) < 0.05
    assert len(result["heading_deg_every_second"]) == 1


def _dof() -> int:
    from pushstep.body.skeleton import skeleton
    return skeleton().dof


@pytest.mark.parametrize("offsets, seconds", [((), 1.0), ((float("nan"),), 1.0), ((180.0,), 1.0), ((30.0,), 0.0)])
def test_bad_input_is_refused(offsets, seconds):
    with pytest.raises(ValueError, match="offsets_deg|seconds"):
        turn_back_trials(lambda obs: np.zeros((len(obs), _dof())), offsets, EnvConfig(), seconds=seconds)


def test_mid_turn_trials_start_from_the_turning_clips():
    result = mid_turn_trials(lambda obs: np.zeros((len(obs), _dof())), EnvConfig(), seconds=0.2, agents=8)
    start = np.abs(result["start_deg"])
    # a turning clip's frame lies between its first heading and its target, 30-135 deg apart
    assert len(start) == 8 and start.max() <= 135.0 + 1.0 and start.max() > 5.0
    # 0.2 s of PD hold barely moves the heading: little of the turn ahead is completed
    assert result["completed_fraction"] is None or abs(result["completed_fraction"]) < 0.2
    with pytest.raises(ValueError, match="agents"):
        mid_turn_trials(lambda obs: obs, EnvConfig(), agents=0)

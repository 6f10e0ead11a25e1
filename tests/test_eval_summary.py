"""Pooling of per-seed `eval pretrain` results: counts, Wilson interval, refusals."""
import json

import pytest

from pushstep.cli import main
from pushstep.experiments.eval_summary import summarise, wilson_interval


def _result(seed, rates, samples=1000, trials_per_force=16, heading=30.0, sliding=35.0, max_push=250.0):
    forces = (60, 105, 150, 195, 240)
    return {"seed": seed, "samples_trained": samples, "trials": trials_per_force * len(forces),
            "success_by_force": {str(f): r for f, r in zip(forces, rates)}, "max_push_N": max_push,
            "heading_dev_deg": heading, "foot_sliding_cm": sliding}


def test_wilson_interval_known_values():
    low, high = wilson_interval(50, 100)
    assert low == pytest.approx(0.4038, abs=1e-4) and high == pytest.approx(0.5962, abs=1e-4)
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(10, 10)[1] == 1.0


def test_interval_narrows_with_trials():
    widths = [h - l for l, h in (wilson_interval(0.95 * n, n) for n in (64, 256, 1024))]
    assert widths[0] > widths[1] > widths[2]


def test_pools_trials_of_at_most_200N_only():
    # seed 1: 64/64 below 200 N; seed 2: 56/64; the 240 N column must not count
    results = [_result(1, [1, 1, 1, 1, 0.0]), _result(2, [1, 1, 0.75, 0.75, 1.0])]
    summary = summarise(results)
    assert summary["trials_le_200N"] == 128
    assert summary["success_rate_le_200N"] == pytest.approx(120 / 128)
    assert summary["success_rate_le_200N_by_seed"] == {"mean": pytest.approx(120 / 128), "min": 0.875, "max": 1.0}
    assert summary["success_by_force"]["240"] == pytest.approx(0.5)
    low, high = summary["success_ci95"]
    assert low < summary["success_rate_le_200N"] < high
    assert summary["clears_target"] is False and summary["clears_target_ci95"] is False


def test_clears_target_needs_the_interval_above_it_for_ci95():
    results = [_result(seed, [1, 1, 1, 0.9375, 0.5]) for seed in range(20)]  # 0.984 pooled over 1280 trials
    summary = summarise(results)
    assert summary["clears_target"] and summary["clears_target_ci95"]
    one = summarise(results[:1], target=0.98)
    assert one["clears_target"] and not one["clears_target_ci95"]


def test_results_without_the_bisection_pool_their_grid_and_leave_max_push_out():
    quick = [_result(1, [1] * 5, max_push=None), _result(2, [1, 1, 1, 0.5, 0.5], max_push=None)]
    summary = summarise(quick)
    assert summary["max_push_N"] is None
    assert summary["success_rate_le_200N"] == pytest.approx((64 + 56) / 128)
    mixed = summarise(quick[:1] + [_result(3, [1] * 5, max_push=240.0)])
    assert mixed["max_push_N"] == {"mean": 240.0, "min": 240.0, "max": 240.0}


def test_slip_is_spread_over_the_results_that_have_it():
    old = _result(1, [1] * 5)
    new = {**_result(2, [1] * 5), "foot_slip_cm": 20.0}
    newer = {**_result(3, [1] * 5), "foot_slip_cm": 30.0}
    assert summarise([old])["foot_slip_cm"] is None
    assert summarise([old, new, newer])["foot_slip_cm"] == {"mean": 25.0, "min": 20.0, "max": 30.0}


@pytest.mark.parametrize("results, field", [
    ([], "no results"),
    ([{"seed": 1}], "trials"),
    ([_result(1, [1] * 5), _result(1, [1] * 5)], "seed repeated"),
    ([_result(1, [1] * 5), _result(2, [1] * 5, samples=2000)], "different policies"),
])
def test_refuses_what_cannot_be_pooled(results, field):
    with pytest.raises(ValueError, match=field):
        summarise(results)


def test_cli_writes_summary_and_rejects_missing_file(tmp_path, capsys):
    paths = []
    for seed in (1, 2):
        path = tmp_path / f"seed{seed}.json"
        path.write_text(json.dumps(_result(seed, [1, 1, 1, 0.875, 0.5])))
        paths.append(str(path))
    out = tmp_path / "summary.json"
    assert main(["eval", "summary", *paths, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["success_rate_le_200N"] == pytest.approx(62 / 64)
    assert main(["eval", "summary", str(tmp_path / "missing.json")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_refuses_a_grid_without_forces():
    result = _result(1, [1] * 5)
    result["success_by_force"] = {}
    with pytest.raises(ValueError, match="split evenly"):
        summarise([result])

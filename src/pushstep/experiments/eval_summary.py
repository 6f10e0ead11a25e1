"""Pooling of one policy's ``pushstep eval pretrain`` results over several seeds.

One seed's grid has 64 trials of at most 200 N, so one seed's ``success_rate_le_200N`` moves in steps of 1/64 and
two seeds of the same policy often differ by 0.03-0.06. Whether a policy clears 0.95 is a question about the pooled
trials of many seeds; this module pools them (each seed's rate weighted by its trial count) and gives the Wilson
score interval of the pooled rate, so a ship decision can say how sure it is.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

REQUIRED_KEYS = ("trials", "success_by_force", "max_push_N", "heading_dev_deg", "foot_sliding_cm",
                 "samples_trained", "seed")
LIMIT_N = 200.0


def wilson_interval(successes: float, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial rate (default 95%); (0, 1) for no trials."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def _counts_by_force(result: dict[str, Any]) -> dict[float, tuple[float, int]]:
    """{force: (successes, trials)} of one seed's grid, which gives every force the same number of trials."""
    by_force = {float(force): float(rate) for force, rate in result["success_by_force"].items()}
    per_force = result["trials"] / len(by_force) if by_force else 0.0
    if per_force <= 0 or abs(per_force - round(per_force)) > 1e-9:
        raise ValueError(f"summary: seed {result['seed']}: trials {result['trials']} do not split evenly over "
                         f"{len(by_force)} forces")
    return {force: (rate * round(per_force), round(per_force)) for force, rate in by_force.items()}


def _spread(values: Sequence[float]) -> dict[str, float]:
    array = np.asarray(values, float)
    return {"mean": float(array.mean()), "min": float(array.min()), "max": float(array.max())}


def summarise(results: Sequence[dict[str, Any]], target: float = 0.95) -> dict[str, Any]:
    """Pool per-seed eval results of one policy.

    Returns ``success_rate_le_200N`` (pooled over every trial of at most 200 N), its 95% Wilson interval
    ``success_ci95``, ``clears_target`` (the pooled rate is at least ``target``) and ``clears_target_ci95`` (so is
    the interval's lower end), per-seed spreads of the success rate, ``max_push_N`` (over the results that
    measured it, None if none did), ``heading_dev_deg``, ``foot_sliding_cm`` and ``foot_slip_cm`` (over the
    results that have it, None if none: older results do not), the mean ``foot_slip_cm_by_phase`` (likewise),
    the pooled ``success_by_force``, ``symmetric_start_success`` (spread over the results that have it, None if
    none) and the seeds.
    Raises ``ValueError`` on an empty list, a result without the eval keys, a grid whose trials do not split
    evenly over its forces, a repeated seed, or results of different policies (different ``samples_trained``).
    """
    if not 0.0 <= target <= 1.0:
        raise ValueError(f"summary: target must be a rate in [0, 1], got {target}")
    if not results:
        raise ValueError("summary: no results given")
    for index, result in enumerate(results):
        missing = [key for key in REQUIRED_KEYS if key not in result]
        if missing:
            raise ValueError(f"summary: result {index} is not an `eval pretrain` result (no {missing[0]!r})")
    seeds = [int(r["seed"]) for r in results]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"summary: seed repeated in {sorted(seeds)}")
    samples = {int(r["samples_trained"]) for r in results}
    if len(samples) != 1:
        raise ValueError(f"summary: results of different policies (samples_trained {sorted(samples)})")
    by_force = [_counts_by_force(r) for r in results]
    counts = [(sum(s for f, (s, _) in c.items() if f <= LIMIT_N), sum(n for f, (_, n) in c.items() if f <= LIMIT_N))
              for c in by_force]
    successes = sum(s for s, _ in counts)
    trials = sum(n for _, n in counts)
    if trials == 0:
        raise ValueError("summary: no trial of at most 200 N")
    low, high = wilson_interval(successes, trials)
    pushes = [r["max_push_N"] for r in results if r["max_push_N"] is not None]  # None: `--no-max-push` results
    slips = [r["foot_slip_cm"] for r in results if "foot_slip_cm" in r]
    phased = [r["foot_slip_cm_by_phase"] for r in results if "foot_slip_cm_by_phase" in r]
    symmetric = [r["symmetric_start_success"] for r in results if "symmetric_start_success" in r]
    pooled_by_force = {}
    for force in sorted({f for c in by_force for f in c}):
        pooled = [c[force] for c in by_force if force in c]
        pooled_by_force[f"{force:g}"] = sum(s for s, _ in pooled) / sum(n for _, n in pooled)
    return {
        "samples_trained": samples.pop(),
        "seeds": seeds,
        "trials_le_200N": trials,
        "success_rate_le_200N": successes / trials,
        "success_ci95": [low, high],
        "target": target,
        "clears_target": successes / trials >= target,
        "clears_target_ci95": low >= target,
        "success_rate_le_200N_by_seed": _spread([s / n for s, n in counts]),
        "max_push_N": _spread(pushes) if pushes else None,
        "heading_dev_deg": _spread([r["heading_dev_deg"] for r in results]),
        "foot_sliding_cm": _spread([r["foot_sliding_cm"] for r in results]),
        "foot_slip_cm": _spread(slips) if slips else None,
        "foot_slip_cm_by_phase": ({phase: float(np.mean([p[phase] for p in phased])) for phase in phased[0]}
                                  if phased else None),
        "success_by_force": pooled_by_force,
        "symmetric_start_success": _spread(symmetric) if symmetric else None,
    }

"""The adaptive-stiffness study adaptive_s0 converges at its shipped budget (slow: ~3 min per seed on one core).

Its indices come from the seeded time-domain simulation (fixed ``sim_seed``: common random
numbers, so the objective is deterministic and smooth in the parameters).  ``railopt run`` with the
shipped settings from three optimiser seeds must give refined criterion I, II and III values within
1 % of each other, each met with its held index on the target (the active bound, landed to 1e-3).
"""
from pathlib import Path

import numpy as np
import pytest

from railopt.optimize.runner import run_study
from railopt.study import load_study, with_overrides

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_adaptive_s0_refined_criteria_agree_across_three_seeds(tmp_path):
    st = load_study(ROOT / "configs" / "adaptive_s0.yaml")
    values = {"I": [], "II": [], "III": []}
    for seed in (1, 2, 3):
        res = run_study(with_overrides(st, seed=seed, output=str(tmp_path / f"seed{seed}")), progress=False,
                        results_root=tmp_path)
        c = res.criteria
        for name in values:
            row = c[(c["criterion"] == name) & (c["pick"] == "refined")].iloc[0]
            assert bool(row["met"]), (name, seed)
            held, target = float(row[row["target_column"]]), float(row["target"])
            assert held <= target and held >= target * (1 - 1e-3), (name, seed, held, target)
            values[name].append(float(row[row["minimised"]]))
    for name, v in values.items():
        v = np.array(v)
        assert (v.max() - v.min()) / v.min() <= 0.01, (name, v)

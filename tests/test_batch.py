"""A population evaluated in one vectorised call equals the designs evaluated one by one (docs/MODEL.md Section 5).

Also: one unstable design in a population is flagged infeasible without
touching its neighbours (thesis: an unstable closed loop is infeasible).
"""
import numpy as np
import pandas as pd
import pytest
import yaml

from railopt.evaluator import evaluate
from railopt.vocabulary import INDEX_COLUMNS
from railopt.evaluator import evaluate_study
from railopt.study import load_study
from railopt.system import Config, build

VEHICLE = {k: float(v) for k, v in yaml.safe_load(open("configs/vehicle/reference.yaml")).items()}
NUMERIC = [c for c in INDEX_COLUMNS if c != "stable"]


def random_population(study, P: int, seed: int) -> np.ndarray:
    lo, hi = study.bounds
    rng = np.random.default_rng(seed)
    return np.exp(rng.uniform(np.log(lo), np.log(hi), (P, lo.size)))


def assert_same_table(a: pd.DataFrame, b: pd.DataFrame, rtol: float = 1e-9):
    assert list(a.columns) == list(b.columns)
    assert (a["stable"].to_numpy() == b["stable"].to_numpy()).all()
    x, y = a[NUMERIC].to_numpy(float), b[NUMERIC].to_numpy(float)
    np.testing.assert_array_equal(np.isnan(x), np.isnan(y))
    ok = ~np.isnan(y)
    np.testing.assert_allclose(x[ok], y[ok], rtol=rtol, atol=1e-12)


def test_population_of_20_s2_designs_equals_20_single_calls():
    study = load_study("configs/passive_s2.yaml")
    X = random_population(study, 20, seed=11)
    batch = evaluate_study(study, X)
    single = pd.concat([evaluate_study(study, X[i:i + 1]) for i in range(20)], ignore_index=True)
    assert batch["stable"].all()
    assert_same_table(batch, single)
    # and the designs really differ (a broadcasting bug would make all rows equal)
    assert batch["J1sup_pct_g"].nunique() == 20


def test_population_with_varying_vehicle_values_equals_single_calls():
    """Batching over vehicle parameters too (masses, stiffnesses), with layout S4."""
    rng = np.random.default_rng(5)
    P = 6
    v = {k: np.full(P, x) for k, x in VEHICLE.items()}
    v["m_v"] = rng.uniform(3.0e4, 4.5e4, P)
    v["k_p"] = rng.uniform(3e6, 8e6, P)
    v["c_r"] = rng.uniform(3e4, 1.5e5, P)
    v.update(k1=np.full(P, 2.5e6), b1=rng.uniform(100, 3000, P), c1=rng.uniform(1e3, 1e5, P),
             b2=rng.uniform(50, 1000, P))
    cfg = Config(layout="S4")
    batch = evaluate(v, cfg)
    single = pd.concat([evaluate({k: x[i:i + 1] for k, x in v.items()}, cfg) for i in range(P)], ignore_index=True)
    assert_same_table(batch, single)


def test_batched_state_space_equals_single_builds():
    study = load_study("configs/passive_s2.yaml")
    X = random_population(study, 5, seed=2)
    cl = build(study.design_values(X), study.config)
    w = 2 * np.pi * np.array([0.5, 1.0, 10.0])
    Hb = cl.sys.freqresp(w)
    for i in range(5):
        one = build(study.design_values(X[i:i + 1]), study.config).sys
        np.testing.assert_array_equal(one.A[0], cl.sys.A[i])
        np.testing.assert_allclose(one.freqresp(w)[0], Hb[i], rtol=1e-12, atol=0)
        np.testing.assert_allclose(cl.sys.take(i).freqresp(w)[0], Hb[i], rtol=1e-12, atol=0)


def test_unstable_design_in_a_population_is_flagged_and_isolated():
    """c_p = c_r = 0 with S0: no damping anywhere, the closed loop is not asymptotically stable."""
    P = 4
    v = {k: np.full(P, x) for k, x in VEHICLE.items()}
    v["c_p"][1] = 0.0
    v["c_r"][1] = 0.0
    both = evaluate(v, Config())
    assert both["stable"].tolist() == [True, False, True, True]
    assert both.loc[1, NUMERIC].isna().all()
    assert not both.loc[[0, 2, 3], NUMERIC].isna().any().any()
    ref = evaluate(VEHICLE, Config())
    for i in (0, 2, 3):
        np.testing.assert_allclose(both.loc[i, NUMERIC].to_numpy(float), ref.loc[0, NUMERIC].to_numpy(float),
                                   rtol=1e-9, atol=1e-12)
    # the frequency route flags the same design
    assert evaluate(v, Config(), method="frequency")["stable"].tolist() == [True, False, True, True]


def test_population_must_share_the_geometry():
    v = {k: np.full(2, x) for k, x in VEHICLE.items()}
    v["l_v"] = np.array([9.5, 9.0])
    with pytest.raises(ValueError, match="same for a whole population"):
        evaluate(v, Config())


def test_values_broadcast_for_a_build_carry_the_size_any_mapping_gives():
    """``as_arrays`` returns values that carry their population size (read by every block of a build): the
    size ``population_size`` finds in the same values as a plain mapping, also with a 2-D value, and the
    values themselves unchanged through a copy and a pickle."""
    import copy
    import pickle

    from railopt import SizedValues, population_size
    from railopt.system import as_arrays
    for values, P in (({"a": 1.0, "b": np.arange(3.0)}, None), ({"a": np.ones(4), "t": np.zeros((4, 3))}, 4),
                      ({"a": 2.5}, None)):
        v = as_arrays(values, P)
        assert type(v) is SizedValues and population_size(v) == population_size(dict(v)) == v.size
        for w in (copy.copy(v), copy.deepcopy(v), pickle.loads(pickle.dumps(v))):
            assert w.size == v.size and w.keys() == v.keys()
            assert all(np.array_equal(w[k], v[k]) for k in v)

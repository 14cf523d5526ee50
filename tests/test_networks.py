"""Passive networks checked from outside (thesis Table 5.2, Eq. 3.11-3.13, 3.71; docs/MODEL.md Section 2).

Every admittance is computed two ways and compared with a formula written out
by hand here: (1) the polynomial route ``admittance`` and (2) the state-space
realisation of ``decompose``, ``Y(s) = k0/s + c0 + b0 s + C (sI - A)^-1 B + D``.
"""
import numpy as np
import pytest

from railopt.networks import (LAYOUTS, NetworkError, admittance, admittance_poly, decompose,
                              is_positive_real, parse_network)
from railopt.vehicle import AIRSPRINGS

S = 2j * np.pi * np.array([0.03, 0.3, 1.0, 4.7, 11.0, 35.0, 300.0])   # rad/s on the imaginary axis
NPTS = 6


def random_layout_values(layout: str, n: int, seed: int) -> dict:
    """Log-uniform values inside each layout's default bounds (fixed parameters included)."""
    rng = np.random.default_rng(seed)
    out = {}
    for p in LAYOUTS[layout].params:
        lo, hi = p.bounds
        out[p.name] = np.exp(rng.uniform(np.log(lo), np.log(hi), n))
    return out


# -- Table 5.2 written out by hand (docs/MODEL.md) -------------------------------------
def y_s2_type(k, c, b, s):
    """k s / (s^2 + (k/c) s + k/b): spring, damper and inerter in series (S1, S2)."""
    return k * s / (s ** 2 + (k / c) * s + k / b)


def y_table(layout: str, v: dict, s: np.ndarray) -> np.ndarray:
    """Admittance of layout S1-S6 from Table 5.2, shape (P, ns)."""
    s = s[None, :]
    g = {k: np.asarray(x)[:, None] for k, x in v.items()}
    if layout == "S1":
        return y_s2_type(g["k_b1"], g["c_b1"], g["b1"], s)
    if layout == "S2":
        return y_s2_type(g["k1"], g["c1"], g["b1"], s)
    if layout == "S3":
        k1, k2, c1, b1 = g["k1"], g["k2"], g["c1"], g["b1"]
        return k1 * s * (s + k2 / c1) / (s ** 3 + ((k1 + k2) / c1) * s ** 2 + (k1 / b1) * s + k1 * k2 / (b1 * c1))
    if layout == "S4":
        k1, c1, b1, b2 = g["k1"], g["c1"], g["b1"], g["b2"]
        a0 = c1 * (b1 + b2) / (b1 * b2)
        return k1 * s * (s + a0) / (s ** 3 + a0 * s ** 2 + (k1 / b2) * s + k1 * c1 / (b1 * b2))
    if layout == "S5":
        k1, k2, c1, c2, b1 = g["k1"], g["k2"], g["c1"], g["c2"], g["b1"]
        nu = 1.0 / (b1 * (c1 + c2))
        a1, a0 = c1 * c2 * nu, k2 / b1
        b2_, b1_, b0_ = a1 + b1 * k1 * nu, a0 + c1 * k1 * nu, k1 * k2 * nu
        return k1 * (s ** 2 + a1 * s + a0) / (s ** 3 + b2_ * s ** 2 + b1_ * s + b0_)
    if layout == "S6":
        return y_s2_type(g["k1"], g["c1"], g["b1"], s) + y_s2_type(g["k2"], g["c2"], g["b2"], s)
    raise KeyError(layout)


def y_realised(tree, values: dict, s: np.ndarray) -> np.ndarray:
    """k0/s + c0 + b0 s + C (sI - A)^-1 B + D from :func:`decompose`."""
    dec = decompose(tree, values)
    assert np.all(dec.ok)
    r = dec.residual
    n = r.nstates
    out = dec.k0[:, None] / s[None] + dec.c0[:, None] + dec.b0[:, None] * s[None]
    for k in range(r.size):
        for i, si in enumerate(s):
            if n:
                out[k, i] += (r.C[k] @ np.linalg.solve(si * np.eye(n) - r.A[k], r.B[k]))[0, 0]
            out[k, i] += r.D[k, 0, 0]
    return out


@pytest.mark.parametrize("layout", ["S1", "S2", "S3", "S4", "S5", "S6"])
def test_layout_admittance_matches_table_5_2(layout):
    v = random_layout_values(layout, NPTS, seed=int(layout[1]))
    tree = LAYOUTS[layout].tree
    ref = y_table(layout, v, S)
    poly = admittance(tree, v, S)
    real = y_realised(tree, v, S)
    np.testing.assert_allclose(poly, ref, rtol=1e-9, atol=0)
    np.testing.assert_allclose(real, ref, rtol=1e-7, atol=0)


@pytest.mark.parametrize("layout", ["S1", "S2", "S3", "S4", "S5", "S6"])
def test_layout_realisation_is_strictly_proper_with_no_static_stiffness(layout):
    """Every Table 5.2 admittance is zero at s = 0 and at s -> inf (series spring k1, no inerter path)."""
    v = random_layout_values(layout, NPTS, seed=10 + int(layout[1]))
    dec = decompose(LAYOUTS[layout].tree, v)
    assert np.all(dec.k0 == 0) and np.all(dec.b0 == 0) and np.all(dec.c0 == 0)
    # order of the realisation = degree of the Table 5.2 denominator
    order = {"S1": 2, "S2": 2, "S3": 3, "S4": 3, "S5": 3, "S6": 4}[layout]
    assert dec.residual.nstates == order
    # poles in the open left half-plane (passive network of positive elements)
    assert np.all(np.linalg.eigvals(dec.residual.A).real < 0)


# -- airsprings -------------------------------------------------------------------
AIR = dict(k_a=np.array([3.0e5, 1e5, 8e5]), k_s=np.array([1.31e6, 4e5, 2e6]), k_r=np.array([6.2e5, 3e6, 1e5]),
           c_r=np.array([9.6e4, 2e4, 3e5]), c_g=np.array([1e4, 3e3, 5e4]), b_g=np.array([200.0, 50.0, 900.0]))


def nishimura_eq_3_71(v, s):
    """Y_a = (gamma_c s + gamma_k) / (s (s + alpha)), alpha = (k_s + k_r)/c_r (Eq. 3.71, derived by hand)."""
    ka, ks, kr, cr = (v[k][:, None] for k in ("k_a", "k_s", "k_r", "c_r"))
    s = s[None]
    alpha = (ks + kr) / cr
    gamma_c = ka + ks
    gamma_k = (ka * (ks + kr) + ks * kr) / cr
    return (gamma_c * s + gamma_k) / (s * (s + alpha))


def static_stiffness(v):
    """K_s0 = (k_r k_a + k_s (k_r + k_a)) / (k_s + k_r)  (Eq. 3.12)."""
    return (v["k_r"] * v["k_a"] + v["k_s"] * (v["k_r"] + v["k_a"])) / (v["k_s"] + v["k_r"])


def test_nishimura_network_matches_eq_3_71():
    tree = parse_network(AIRSPRINGS["nishimura"])
    ref = nishimura_eq_3_71(AIR, S)
    np.testing.assert_allclose(admittance(tree, AIR, S), ref, rtol=1e-10)
    np.testing.assert_allclose(y_realised(tree, AIR, S), ref, rtol=1e-8)


def test_nishimura_static_high_frequency_stiffness_and_pole():
    tree = parse_network(AIRSPRINGS["nishimura"])
    dec = decompose(tree, AIR)
    np.testing.assert_allclose(dec.k0, static_stiffness(AIR), rtol=1e-12)
    np.testing.assert_allclose(dec.k0, AIR["k_a"] + AIR["k_s"] * AIR["k_r"] / (AIR["k_s"] + AIR["k_r"]), rtol=1e-12)
    # dynamic stiffness s Y(s) -> k_a + k_s at high frequency, -> K_s0 at low frequency
    s_hi, s_lo = np.array([1e6j]), np.array([1e-6j])
    np.testing.assert_allclose((s_hi * admittance(tree, AIR, s_hi))[:, 0].real, AIR["k_a"] + AIR["k_s"], rtol=1e-4)
    np.testing.assert_allclose((s_lo * admittance(tree, AIR, s_lo))[:, 0].real, static_stiffness(AIR), rtol=1e-6)
    # single real pole at -(k_s + k_r)/c_r
    assert dec.residual.nstates == 1
    np.testing.assert_allclose(dec.residual.A[:, 0, 0], -(AIR["k_s"] + AIR["k_r"]) / AIR["c_r"], rtol=1e-12)


def test_reference_airspring_combinations_of_parameters_md():
    """docs/MODEL.md Section 9: static 7.21e5 N/m, high-frequency 1.61e6 N/m, pole 20.1 rad/s (3 digits stated)."""
    v = {"k_a": np.array([3.0e5]), "k_s": np.array([1.31e6]), "k_r": np.array([6.2e5]), "c_r": np.array([9.6e4])}
    dec = decompose(parse_network(AIRSPRINGS["nishimura"]), v)
    assert dec.k0[0] == pytest.approx(7.21e5, rel=2e-3)
    assert -dec.residual.A[0, 0, 0] == pytest.approx(20.1, rel=3e-3)
    assert v["k_a"][0] + v["k_s"][0] == pytest.approx(1.61e6, rel=1e-3)


def inerter_airspring_by_hand(v, s):
    """k_a/s + 1 / (s/k_s + 1/(k_r/s + c_r + 1/(1/c_g + 1/(b_g s))))  (Fig. 3.4, force-current analogy)."""
    g = {k: x[:, None] for k, x in v.items()}
    s = s[None]
    y_pipe = 1.0 / (1.0 / g["c_g"] + 1.0 / (g["b_g"] * s))
    y_res = g["k_r"] / s + g["c_r"] + y_pipe
    return g["k_a"] / s + 1.0 / (s / g["k_s"] + 1.0 / y_res)


def test_inerter_based_airspring_matches_fig_3_4_and_eq_3_12_3_13():
    tree = parse_network(AIRSPRINGS["inerter_based"])
    np.testing.assert_allclose(admittance(tree, AIR, S), inerter_airspring_by_hand(AIR, S), rtol=1e-10)
    np.testing.assert_allclose(y_realised(tree, AIR, S), inerter_airspring_by_hand(AIR, S), rtol=1e-8)
    dec = decompose(tree, AIR)
    np.testing.assert_allclose(dec.k0, static_stiffness(AIR), rtol=1e-12)                    # Eq. 3.12
    s_hi = np.array([1e7j])
    np.testing.assert_allclose((s_hi * admittance(tree, AIR, s_hi))[:, 0].real, AIR["k_a"] + AIR["k_s"],
                               rtol=1e-4)                                                    # Eq. 3.13
    # same low- and high-frequency stiffness as the Nishimura model, different in between
    nis = parse_network(AIRSPRINGS["nishimura"])
    np.testing.assert_allclose(decompose(nis, AIR).k0, dec.k0, rtol=1e-12)
    sweep = 2j * np.pi * np.logspace(-1, 2, 200)
    rel = np.abs(admittance(tree, AIR, sweep) - admittance(nis, AIR, sweep)) / np.abs(admittance(nis, AIR, sweep))
    assert np.all(rel.max(axis=1) > 1e-3)          # the pipe branch c_g - b_g acts in between


def test_inerter_based_airspring_is_third_order_eq_3_11():
    """Y_a = k (a0 s^2 + a1 s + 1) / (s (b0 s^2 + b1 s + 1)): realisation of order 2 after the 1/s term."""
    dec = decompose(parse_network(AIRSPRINGS["inerter_based"]), AIR)
    assert dec.residual.nstates == 2
    assert np.all(dec.b0 == 0) and np.all(dec.c0 == 0)


# -- user networks ------------------------------------------------------------------
@pytest.mark.parametrize("text, fragment", [
    ("", "empty"),
    ("k1 -", "ends too early"),
    ("k1 - - c1", "unexpected"),
    ("(k1 - c1", "missing ')'"),
    ("k1 - c1)", "unexpected"),
    ("x1 - c1", "names start with k"),
    ("k1 - k1", "twice"),
    ("k1 c1", "unexpected"),
    ("k1 + c1", "cannot read"),
])
def test_parse_errors_are_network_errors(text, fragment):
    with pytest.raises(NetworkError) as exc:
        parse_network(text)
    msg = str(exc.value)
    assert fragment in msg
    assert "\n" not in msg


def test_parser_precedence_parallel_binds_tighter():
    """'k1 - c1 | b1' is k1 in series with (c1 parallel b1), not (k1 - c1) parallel b1."""
    v = {"k1": np.array([2e5]), "c1": np.array([3e4]), "b1": np.array([700.0])}
    a = admittance(parse_network("k1 - c1 | b1"), v, S)
    b = admittance(parse_network("k1 - (c1 | b1)"), v, S)
    by_hand = 1.0 / (S / 2e5 + 1.0 / (3e4 + 700.0 * S))
    np.testing.assert_allclose(a, b, rtol=1e-12)
    np.testing.assert_allclose(a[0], by_hand, rtol=1e-10)
    # unicode operators read the same
    np.testing.assert_allclose(admittance(parse_network("k1 – c1 ∥ b1"), v, S), a, rtol=1e-12)


def test_missing_value_is_a_network_error():
    with pytest.raises(NetworkError, match="c9"):
        admittance_poly(parse_network("k1 - c9"), {"k1": np.array([1.0])})


def test_user_network_realisation_matches_hand_formula():
    """A deeper network: b1 | (k1 - (c1 | (k2 - b2))) with an ideal inerter in parallel (b0 path)."""
    rng = np.random.default_rng(7)
    v = {"b1": rng.uniform(10, 900, 4), "k1": rng.uniform(1e5, 1e7, 4), "c1": rng.uniform(1e3, 1e5, 4),
         "k2": rng.uniform(1e4, 1e6, 4), "b2": rng.uniform(10, 900, 4)}
    tree = parse_network("b1 | (k1 - (c1 | (k2 - b2)))")
    g = {k: x[:, None] for k, x in v.items()}
    s = S[None]
    y_k2b2 = 1.0 / (s / g["k2"] + 1.0 / (g["b2"] * s))
    ref = g["b1"] * s + 1.0 / (s / g["k1"] + 1.0 / (g["c1"] + y_k2b2))
    np.testing.assert_allclose(admittance(tree, v, S), ref, rtol=1e-10)
    np.testing.assert_allclose(y_realised(tree, v, S), ref, rtol=1e-7)
    np.testing.assert_allclose(decompose(tree, v).b0, v["b1"], rtol=1e-12)


@pytest.mark.parametrize("layout", ["S1", "S2", "S3", "S4", "S5", "S6"])
def test_positive_elements_give_positive_real_admittance(layout):
    v = random_layout_values(layout, NPTS, seed=20 + int(layout[1]))
    num, den = admittance_poly(LAYOUTS[layout].tree, v)
    assert np.all(is_positive_real(num, den))


def test_airsprings_and_user_network_positive_real():
    for text in list(AIRSPRINGS.values()) + ["b1 | (k1 - (c1 | (k2 - b2)))"]:
        tree = parse_network(text)
        vals = {**AIR, "b1": np.full(3, 300.0), "k1": np.full(3, 1e6), "c1": np.full(3, 1e4),
                "k2": np.full(3, 2e5), "b2": np.full(3, 50.0)}
        num, den = admittance_poly(tree, vals)
        assert np.all(is_positive_real(num, den)), text


def test_non_positive_real_rationals_are_rejected():
    # (s - 1)/(s + 1): Re Y(jw) = (w^2 - 1)/(w^2 + 1) < 0 below 1 rad/s
    assert not is_positive_real(np.array([[-1.0, 1.0]]), np.array([[1.0, 1.0]]))[0]
    # 1/(s - 1): Re Y >= 0 fails and a right half-plane pole
    assert not is_positive_real(np.array([[1.0]]), np.array([[-1.0, 1.0]]))[0]
    # RHP pole with Re Y(jw) >= 0 on the axis: (s + 1)/(s^2 - 0.1 s + 1) has a pole in the RHP
    assert not is_positive_real(np.array([[1.0, 1.0]]), np.array([[1.0, -0.1, 1.0]]))[0]
    # a negative damper in an otherwise passive network
    v = {"k1": np.array([1e6]), "c1": np.array([-3e4]), "b1": np.array([500.0])}
    num, den = admittance_poly(parse_network("k1 - c1 - b1"), v)
    assert not is_positive_real(num, den)[0]
    # control: the same with a positive damper is PR
    v["c1"] = np.array([3e4])
    assert is_positive_real(*admittance_poly(parse_network("k1 - c1 - b1"), v))[0]


# -- the compiled polynomial helpers against the NumPy expressions they stand for -------------------------------------

def _poly_cases():
    rng = np.random.default_rng(41)
    wide = lambda P, n: rng.standard_normal((P, n)) * 10.0 ** rng.integers(-8, 8, (P, n))
    specials = np.array([[0.0, -0.0, np.nan, np.inf], [-np.inf, 0.0, 1e-300, -1e300]])
    cases = [(wide(5, 3), wide(5, 2)), (wide(1, 4), wide(6, 3)), (wide(6, 1), wide(1, 1)), (specials, specials[::-1]),
             (wide(4, 6)[:, 1:4], wide(4, 5)[:, ::2])]                    # views with strides of their own
    z = wide(3, 4)
    z[:, 0] = 0.0
    z[1, 3] = -0.0
    cases.append((z, z[:, :2]))
    return cases


@pytest.mark.parametrize("a, b", _poly_cases())
def test_compiled_polynomial_arithmetic_is_the_numpy_expression_bit_for_bit(a, b):
    from railopt import networks as nw
    from railopt.linear import nonzero_column_mask
    P = max(a.shape[0], b.shape[0])
    with np.errstate(all="ignore"):
        prod = np.zeros((P, a.shape[1] + b.shape[1] - 1))
        for i in range(a.shape[1]):
            prod[:, i:i + b.shape[1]] += a[:, i:i + 1] * b
        total = np.zeros((P, max(a.shape[1], b.shape[1])))
        total[:, :a.shape[1]] += a
        total[:, :b.shape[1]] += b
    c = np.ascontiguousarray
    for got, want in ((nw._pmul_c(c(a), c(b)), prod), (nw._padd_c(c(a), c(b)), total)):
        assert got.shape == want.shape
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        num = ~np.isnan(want)                       # every number to the bit, -0.0 included (a NaN's sign is not)
        np.testing.assert_array_equal(got[num].view(np.int64), want[num].view(np.int64))
    for x in (a, b):
        np.testing.assert_array_equal(nonzero_column_mask(np.ascontiguousarray(x)), x.any(axis=0))
        big, ref = nw._abs_max_c(c(x)), np.abs(x).max(initial=0.0)
        assert (np.isnan(big) and np.isnan(ref)) or big == ref


def test_trim_cancels_common_powers_of_s_and_drops_zero_leading_coefficients():
    from railopt.networks import _trim
    num = np.array([[0.0, 2.0, 3.0, 0.0], [0.0, 1.0, -0.0, 0.0]])
    den = np.array([[0.0, 0.0, 5.0], [0.0, 1.0, 0.0]])
    n, d = _trim(num, den)          # one common s, then the last num column is zero in both designs
    np.testing.assert_array_equal(n, num[:, 1:3])
    np.testing.assert_array_equal(d, den[:, 1:3])
    n, d = _trim(np.array([[0.0, np.nan]]), np.array([[0.0, 1.0]]))        # NaN is not zero: nothing dropped
    assert n.shape == (1, 1) and np.isnan(n[0, 0]) and d.tolist() == [[1.0]]
    n, d = _trim(np.zeros((2, 3)), np.zeros((2, 2)))                        # at least one coefficient is kept
    assert n.shape == (2, 1) and d.shape == (2, 1)


def test_decompose_refuses_an_admittance_that_is_not_mechanical(monkeypatch):
    """A double pole at s = 0, or a numerator two degrees above the denominator, is named, not realised."""
    import railopt.networks as nw
    tree = parse_network("k1 | c1")
    for num, den, words in (([[1.0]], [[0.0, 0.0, 1.0]], "double pole"),        # 1 / s^2
                            ([[0.0, 0.0, 0.0, 1.0]], [[1.0, 1.0]], "grows faster")):  # s^3 / (1 + s)
        monkeypatch.setattr(nw, "admittance_poly", lambda t, v, n=num, d=den: (np.array(n), np.array(d)))
        with pytest.raises(NetworkError, match=words):
            nw.decompose(tree, {}, 2)


def test_decompose_marks_a_vanishing_leading_coefficient_or_a_non_finite_realisation_not_ok(monkeypatch):
    import railopt.networks as nw
    num = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, np.inf]])
    den = np.array([[1.0, 3.0, 1.0], [1.0, 3.0, 1e-301], [1.0, 3.0, 1.0]])   # s^2 + 3 s + 1, and a tiny lead
    monkeypatch.setattr(nw, "admittance_poly", lambda t, v: (num, den))
    dec = nw.decompose(parse_network("k1 | c1"), {}, 3)
    assert dec.ok.tolist() == [True, False, False]
    assert dec.residual.A.shape == (3, 2, 2) and np.isfinite(dec.residual.A[0]).all()


def test_element_values_of_different_lengths_are_refused_not_broadcast():
    """Arrays of 3 and 2 values cannot be one population (a batch of one row, a scalar, broadcasts)."""
    tree = parse_network("(k1 | c1) - b1")
    with pytest.raises(NetworkError, match=r"k1 \(3,\), c1 \(2,\)"):
        admittance_poly(tree, {"k1": np.ones(3), "c1": np.ones(2), "b1": 1.0})
    num, den = admittance_poly(tree, {"k1": np.ones(3), "c1": np.ones(1), "b1": 1.0})
    assert num.shape[0] == den.shape[0] == 3
    with pytest.raises(NetworkError, match="no value for network element"):
        admittance_poly(tree, {"k1": 1.0})

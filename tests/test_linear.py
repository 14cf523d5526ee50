"""connect(): the closed loop from state-space algebra equals the loop closed frequency by frequency."""
import numpy as np
import pytest

from railopt.linear import SSBatch, append, connect


def _block(rng, n, m, p, prefix, inputs, outputs, direct=True):
    A = rng.normal(size=(n, n)) - 3 * n * np.eye(n)
    B, C = rng.normal(size=(n, m)), rng.normal(size=(p, n))
    D = rng.normal(size=(p, m)) if direct else np.zeros((p, m))
    return SSBatch.from_arrays(A, B, C, D, [f"{prefix}{i}" for i in range(n)], inputs, outputs)


@pytest.mark.parametrize("loop_direct", [False, True], ids=["chain-of-feedthroughs", "true-algebraic-loop"])
def test_connect_matches_frequency_domain_loop(loop_direct):
    """y = H(jw) u, u = K y + E r  =>  y = (I - H K)^-1 H E r, solved at each frequency."""
    rng = np.random.default_rng(7)
    g1 = _block(rng, 3, 2, 2, "a", ["u1", "e"], ["y1", "y2"])
    g2 = _block(rng, 2, 1, 1, "b", ["v"], ["z"], direct=True)
    g3 = _block(rng, 2, 1, 1, "c", ["w"], ["q"], direct=loop_direct)
    conn = {"v": {"y1": 0.5}, "w": {"z": 1.0}, "e": {"q": -0.3}}
    outs = ["y1", "z", "q"]
    ours = connect([g1, g2, g3], conn, {"r": {"u1": 1.0}}, outs)
    blocks = append(g1, g2, g3)
    K = np.zeros((4, 4))
    K[blocks.inputs.index("v"), blocks.outputs.index("y1")] = 0.5
    K[blocks.inputs.index("w"), blocks.outputs.index("z")] = 1.0
    K[blocks.inputs.index("e"), blocks.outputs.index("q")] = -0.3
    E = np.zeros((4, 1)); E[blocks.inputs.index("u1"), 0] = 1.0
    w = np.array([0.1, 1.0, 7.0])
    Hb = blocks.freqresp(w)[0]
    sel = [blocks.outputs.index(o) for o in outs]
    ref = np.stack([np.linalg.solve(np.eye(4) - H @ K, H @ E)[sel] for H in Hb])
    np.testing.assert_allclose(ours.freqresp(w)[0], ref, rtol=1e-10, atol=1e-12)
    # a loop through feedthroughs only (no D in g3) is nilpotent: solved without an inversion
    assert ours.A.shape == (1, 7, 7)


def test_ill_posed_loop_raises():
    one = SSBatch.from_arrays(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)),
                              [], ["u"], ["y"])
    with pytest.raises(ValueError, match="ill-posed"):
        connect([one], {"u": {"y": 1.0}}, [], ["y"])


def _dense_connect(blocks, K, E, sel):
    """The closed loop of one design by the dense formulas of :func:`connect` (an inversion, no plan)."""
    s = append(*blocks)
    L = np.linalg.inv(np.eye(K.shape[1]) - s.D[0] @ K)
    return (s.A[0] + s.B[0] @ K @ L @ s.C[0], s.B[0] @ (E + K @ L @ s.D[0] @ E), (L @ s.C[0])[sel],
            (L @ s.D[0] @ E)[sel])


def test_population_connect_equals_the_dense_formulas_design_by_design():
    """A population of 150 (more than one block of the compiled tape, not a multiple of it), one block shared
    by all designs, a chain of feedthroughs three deep (L = I + M + M^2), a zero pattern that differs between
    designs and a NaN in one design: every design equals the dense formulas; the NaN stays in its design."""
    from railopt.linear import TAPE_BLOCK
    rng = np.random.default_rng(11)
    P = 2 * TAPE_BLOCK + 22

    def batch(n, m, p, prefix, inputs, outputs, size):
        A = rng.normal(size=(size, n, n)) - 3 * n * np.eye(n)
        B, C, D = rng.normal(size=(size, n, m)), rng.normal(size=(size, p, n)), rng.normal(size=(size, p, m))
        return SSBatch(A, B, C, D, tuple(f"{prefix}{i}" for i in range(n)), tuple(inputs), tuple(outputs))

    g1 = batch(3, 2, 2, "a", ["u1", "e"], ["y1", "y2"], P)
    g2 = batch(2, 1, 1, "b", ["v"], ["z"], 1)                      # shared by the population
    g3 = batch(2, 1, 1, "c", ["w"], ["q"], P)
    g1.B[::3, 1, 0] = 0.0                                          # zero in some designs only
    g3.D[:] = 0.0                                                  # no loop back: nilpotent
    g1.A[5, 0, 1] = np.nan
    conn = {"v": {"y1": 0.5, "y2": -1.0}, "w": {"z": 1.0}, "e": {"q": -0.3}}
    outs = ["y1", "z", "q"]
    ours = connect([g1, g2, g3], conn, {"r": {"u1": 1.0}, "s": {"e": 2.0}}, outs)
    ins, ys = g1.inputs + g2.inputs + g3.inputs, g1.outputs + g2.outputs + g3.outputs
    K = np.zeros((4, 4))
    for dest, srcs in conn.items():
        for src, gain in srcs.items():
            K[ins.index(dest), ys.index(src)] = gain
    E = np.zeros((4, 2))
    E[ins.index("u1"), 0], E[ins.index("e"), 1] = 1.0, 2.0
    sel = [ys.index(o) for o in outs]
    for d in range(P):
        if d == 5:
            continue
        ref = _dense_connect([g1.take([d]), g2, g3.take([d])], K, E, sel)
        for got, want in zip((ours.A[d], ours.B[d], ours.C[d], ours.D[d]), ref):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    assert np.isnan(ours.A[5]).any() and np.isfinite(ours.A[np.arange(P) != 5]).all()


def test_population_connect_writes_every_structural_zero():
    """The tape writes the closed loop's matrices whole (they are not zeroed before it): on memory just freed
    from arrays of NaN of the same sizes, each entry outside the non-zero pattern is +0.0 in every design,
    and the entries are those of a second connect on fresh memory."""
    rng = np.random.default_rng(4)
    P = 70
    g1 = SSBatch(*(rng.normal(size=(P,) + s) for s in ((3, 3), (3, 2), (2, 3), (2, 2))), ("a0", "a1", "a2"),
                 ("u1", "e"), ("y1", "y2"))
    g2 = SSBatch(*(np.zeros((P,) + s) for s in ((2, 2), (2, 1), (1, 2), (1, 1))), ("b0", "b1"), ("v",), ("z",))
    g2.A[:, 0, 0], g2.B[:, 1, 0], g2.C[:, 0, 1] = -2.0, 1.0, 1.0    # A, B, C of the closed loop: zero blocks
    conn, inputs, outs = {"v": {"y1": 0.5}, "e": {"z": -0.3}}, {"r": {"u1": 1.0}}, ["y1", "z"]
    first = connect([g1, g2], conn, inputs, outs)
    for n in (first.A[0].size, first.B[0].size, first.C[0].size, first.D[0].size):
        junk = np.full((P, n), np.nan)
        del junk
    ours = connect([g1, g2], conn, inputs, outs)
    for X, Y in zip((ours.A, ours.B, ours.C, ours.D), (first.A, first.B, first.C, first.D)):
        np.testing.assert_array_equal(X.view(np.int64), Y.view(np.int64))
    zero = ~(ours.A != 0).any(axis=0)
    assert zero.any() and (ours.A[:, zero].view(np.int64) == 0).all()


@pytest.mark.parametrize("M", [np.array([[[0.0, -0.0, 1.0], [np.nan, 0.0, 0.0]], [[0.0, 0.0, 0.0], [0.0, 0.0, -2.0]]]),
                               np.zeros((3, 2, 2)), np.ones((1, 1, 4)), np.zeros((2, 0, 3)),
                               np.random.default_rng(5).standard_normal((4, 6, 6))[:, ::2, 1:]])
def test_leaf_values_are_the_columns_nonzero_in_any_design(M):
    """The leaves of a connect: the matrices flattened side by side, their columns non-zero in any design."""
    from railopt.linear import _gather
    rows = M.shape[0]
    other = np.arange(2.0 * rows).reshape(rows, 1, 2) - 1.0            # a second matrix after it
    flat = np.concatenate([M.reshape(rows, -1), other.reshape(rows, -1)], axis=1)
    nz = np.flatnonzero(flat.any(axis=0))         # NaN counts as non-zero, -0.0 as zero
    values, cols = _gather([M, other], rows)
    np.testing.assert_array_equal(cols, nz)
    np.testing.assert_array_equal(values, flat[:, nz])
    assert values.shape == (rows, nz.size)
    M32 = M.astype(np.float32)                    # another float type: the same columns and values
    iv, ic = _gather([M32, other], rows)
    flat32 = np.concatenate([M32.reshape(rows, -1).astype(float), other.reshape(rows, -1)], axis=1)
    np.testing.assert_array_equal(ic, np.flatnonzero(flat32.any(axis=0)))
    np.testing.assert_array_equal(iv, flat32[:, ic])
    e, ec = _gather([], rows)
    assert e.shape == (rows, 0) and ec.size == 0


def _filters(rng, P, special):
    """Two 2-state filters (one input, one output each) and a diagonal static block of two outputs without
    states, with signed zeros, NaN, inf and entries zero in every design where ``special``."""
    def block(n, m, p, prefix, inputs, outputs):
        A, B = rng.normal(size=(P, n, n)), rng.normal(size=(P, n, m))
        C, D = rng.normal(size=(P, p, n)), rng.normal(size=(P, p, m))
        if special:
            for M in (A, B, C, D):
                if M.size:
                    M[0].flat[0] = -0.0            # -0.0 in one design, non-zero in the others
                    M[..., -1] = -0.0              # a column that is zero in every design (with -0.0)
            if n:
                A[-1, 0, 0], B[-1].flat[0] = np.nan, np.inf
        return SSBatch(A, B, C, D, tuple(f"{prefix}{i}" for i in range(n)), tuple(inputs), tuple(outputs))
    static = block(0, 2, 2, "s", ["in_c", "in_d"], ["yc", "yd"])
    static.D[:, [0, 1], [1, 0]] = 0.0              # each input through one output of the static block
    return [block(2, 1, 1, "f", ["in_a"], ["ya"]), block(2, 1, 1, "g", ["in_b"], ["yb"]), static]


@pytest.mark.parametrize("P", [1, 6])
@pytest.mark.parametrize("special", [False, True], ids=["plain", "signed-zeros-nan-inf"])
def test_mix_equals_the_connect_of_its_gain_bit_for_bit(P, special, monkeypatch):
    """mix(): the blocks' outputs summed by a gain, assembled directly, against connect() with the gain as a
    block (the route it replaces), every bit of A, B, C, D; the direct route is the one taken."""
    import railopt.linear as lin
    from railopt.linear import mix, static_gain
    rng = np.random.default_rng(11 + P)
    blocks = _filters(rng, P, special)
    names = [n for b in blocks for n in b.outputs]
    D = rng.normal(size=(P, 2, len(names)))
    if special:
        D[:, 1, 0] = -0.0                          # a gain zero in every design: that path is +0.0
        D[-1, 0, 1], blocks[1].C[-1, 0, 0] = -0.0, 1.5     # a product -0.0 (a zero gain in one design)
        D[-1, 0, 2] = np.nan
    inputs = ["in_b", "in_a", "in_c", "in_d"]      # exposed in another order than the blocks'
    gain = static_gain(D, tuple(f"mix_{n}" for n in names), ("F1", "F2"))
    want = connect(blocks + [gain], {f"mix_{n}": {n: 1.0} for n in names}, inputs, ["F1", "F2"])
    called = []
    monkeypatch.setattr(lin, "connect", lambda *a, **k: called.append(1) or connect(*a, **k))
    got = mix(blocks, D, inputs, ("F1", "F2"))
    assert not called, "one product per entry: assembled directly, not by connect"
    assert (got.states, got.inputs, got.outputs) == (want.states, want.inputs, want.outputs)
    for key in "ABCD":
        a, b = getattr(got, key), getattr(want, key)
        assert a.shape == b.shape and a.tobytes() == b.tobytes(), key


def test_mix_of_blocks_of_one_design_and_a_gain_per_design_is_the_connect():
    """Blocks of one design and a gain of several: every design gets the blocks, as connect broadcasts them."""
    from railopt.linear import mix, static_gain
    blocks = _filters(np.random.default_rng(2), 1, True)
    names = [n for b in blocks for n in b.outputs]
    D = np.random.default_rng(4).normal(size=(3, 2, len(names)))
    gain = static_gain(D, tuple(f"mix_{n}" for n in names), ("F1", "F2"))
    inputs = ["in_a", "in_b", "in_c", "in_d"]
    want = connect(blocks + [gain], {f"mix_{n}": {n: 1.0} for n in names}, inputs, ["F1", "F2"])
    got = mix(blocks, D, inputs, ("F1", "F2"))
    assert got.size == 3
    for key in "ABCD":
        assert getattr(got, key).tobytes() == getattr(want, key).tobytes(), key


def test_mix_with_two_terms_in_an_entry_is_the_connect():
    """A state reaching an output through two block outputs (two products to sum): connect's own route."""
    import railopt.linear as lin
    from railopt.linear import mix, static_gain
    rng = np.random.default_rng(3)
    P = 4
    two = SSBatch(rng.normal(size=(P, 2, 2)), rng.normal(size=(P, 2, 1)), rng.normal(size=(P, 2, 2)),
                  rng.normal(size=(P, 2, 1)), ("x0", "x1"), ("u",), ("y0", "y1"))
    D = rng.normal(size=(P, 1, 2))
    gain = static_gain(D, ("mix_y0", "mix_y1"), ("F",))
    want = connect([two, gain], {"mix_y0": {"y0": 1.0}, "mix_y1": {"y1": 1.0}}, ["u"], ["F"])
    got = mix([two], D, ["u"], ("F",))
    for key in "ABCD":
        assert getattr(got, key).tobytes() == getattr(want, key).tobytes(), key
    assert lin._single_terms(np.ones((1, 2), dtype=bool), np.ones((2, 2), dtype=bool)) is None


def test_finite_is_numpys_isfinite_per_design():
    """SSBatch.finite (compiled) against np.isfinite(...).all() per design: NaN or inf in each matrix in turn,
    a block without states, a non-contiguous view and a batch of one."""
    rng = np.random.default_rng(8)
    P = 7
    mats = [rng.normal(size=(P, 3, 3)), rng.normal(size=(P, 3, 2)), rng.normal(size=(P, 4, 3)), rng.normal(size=(P, 4, 2))]
    for k, (M, bad) in enumerate(zip(mats, (np.nan, np.inf, -np.inf, np.nan))):
        M[k + 1].flat[-1] = bad                     # design k + 1 spoiled in matrix k
    mats[2][6, 0, 0] = np.nan
    sys = SSBatch(*mats, ("a", "b", "c"), ("u", "v"), ("p", "q", "r", "s"))
    want = np.ones(P, bool)
    for M in mats:
        want &= np.isfinite(M.reshape(P, -1)).all(axis=1)
    assert want.tolist() == [True, False, False, False, False, True, False]
    np.testing.assert_array_equal(sys.finite(), want)
    view = sys.select(["v"], ["q", "s"])          # non-contiguous B, C, D
    want_v = np.isfinite(view.A.reshape(P, -1)).all(1) & np.isfinite(view.B.reshape(P, -1)).all(1) \
        & np.isfinite(view.C.reshape(P, -1)).all(1) & np.isfinite(view.D.reshape(P, -1)).all(1)
    np.testing.assert_array_equal(view.finite(), want_v)
    gain = SSBatch(np.zeros((2, 0, 0)), np.zeros((2, 0, 1)), np.zeros((2, 1, 0)), np.array([[[1.0]], [[np.inf]]]),
                   (), ("u",), ("y",))
    np.testing.assert_array_equal(gain.finite(), [True, False])
    np.testing.assert_array_equal(sys.take([5]).finite(), [True])

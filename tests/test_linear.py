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

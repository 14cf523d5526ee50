"""The CSV bytes of the result files: written directly for number tables, pandas' ``to_csv`` to the byte."""
import numpy as np
import pandas as pd
import pytest

from railopt import results as rs


def _pandas(df: pd.DataFrame) -> bytes:
    return df.to_csv(index=False, float_format=rs.FLOAT_FORMAT, lineterminator="\n").encode()


def _awkward_floats(rng, n: int) -> np.ndarray:
    """Values whose 12-digit text is easy to get wrong: NaN, infinities, signed zeros, the extremes of
    float64 and subnormals, integers, halves at the 12th digit, and random magnitudes."""
    special = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-320, -5e-324, np.finfo(float).max,
                        np.finfo(float).tiny, 1.0, -3.0, 2.0**53, 1e16, 123456789012.5, 0.1 + 0.2, 1e-5,
                        9.9999999999995e-5, 0.5e-12, 1e21, -1e100])
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)
    x[:len(special)] = special[:n]
    return x


@pytest.mark.parametrize("rows", [0, 1, 3, 57])
def test_number_tables_are_written_as_pandas_writes_them(rows):
    rng = np.random.default_rng(rows)
    df = pd.DataFrame({"J1sup_pct_g": _awkward_floats(rng, rows), "J2_cm": rng.permutation(_awkward_floats(rng, rows)),
                       "generation": rng.integers(-10**12, 10**12, rows), "stable": rng.random(rows) > 0.5,
                       "min J3_kN (kN)": rng.random(rows), "σ_D1 mm": np.round(rng.random(rows), 3)})
    direct = rs._number_csv(df)
    assert direct is not None, "the number table was not written directly"
    assert direct == _pandas(df) == rs.csv_bytes(df)
    if rows > 20:
        assert b"inf" in direct and b",," in direct and b"-0," in direct


@pytest.mark.parametrize("case", ["text column", "one column", "comma in a name", "quote in a name", "float32",
                                  "nullable ints", "integer names", "no columns"])
def test_other_tables_are_pandas_own(case):
    """A table the direct writer does not take is handed to pandas (the same bytes either way)."""
    rng = np.random.default_rng(1)
    base = pd.DataFrame({"a": rng.random(4), "b": [1.0, np.nan, 2.5, -0.0]})
    df = {"text column": base.assign(note=["x", "y, z", "", 'say "q"']),
          "one column": base[["b"]],
          "comma in a name": base.rename(columns={"a": "a,b"}),
          "quote in a name": base.rename(columns={"a": 'a"'}),
          "float32": base.astype(np.float32),
          "nullable ints": base.assign(n=pd.array([1, None, 3, 4], dtype="Int64")),
          "integer names": base.set_axis([0, 1], axis=1),
          "no columns": pd.DataFrame(index=range(3))}[case]
    assert rs._number_csv(df) is None
    assert rs.csv_bytes(df) == _pandas(df)


def test_a_run_folder_table_round_trips():
    """What is written reads back as the same numbers to 12 digits (and NaN as NaN)."""
    import io
    rng = np.random.default_rng(5)
    df = pd.DataFrame({"x": _awkward_floats(rng, 40), "n": np.arange(40)})
    back = pd.read_csv(io.BytesIO(rs.csv_bytes(df)))
    assert np.array_equal(back["n"], df["n"])
    x, y = df["x"].to_numpy(), back["x"].to_numpy()
    assert np.array_equal(np.isnan(x), np.isnan(y))
    fin = np.isfinite(x)
    assert np.array_equal(np.isinf(x), np.isinf(y)) and np.all(np.sign(x[~fin & ~np.isnan(x)]) == np.sign(y[np.isinf(y)]))
    assert np.allclose(y[fin], x[fin], rtol=1e-11, atol=0)

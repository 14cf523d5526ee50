"""railopt search end to end: a tiny search on a 2-worker cluster equals the serial one; a killed search resumes."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from railopt.search.run import BASELINE, plan, prepare, run_search, thesis_matches

STUDY = {
    "name": "tiny_search", "vehicle": {"base": "reference"}, "strategy": {"type": "passive"},
    "objectives": ["J1sup"], "optimizer": {"algorithm": "ga"}, "seed": 3,
    "search": {"max_elements": 2, "springs": 0, "dampers": 1, "inerters": 1, "pop": 6, "gens": 3},
}
NUMERIC = ["value", "J1sup_pct_g", "J2_cm", "improvement_J1_vs_S0_pct", "improvement_J1_vs_FS0_pct"]


def _write(tmp_path: Path, **search) -> Path:
    data = {**STUDY, "search": {**STUDY["search"], **search}}
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _search(path: Path, **over):
    return prepare(yaml.safe_load(path.read_text()), path, over)


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    assert list(a["network"]) == list(b["network"])
    assert list(a["rank"].astype(str)) == list(b["rank"].astype(str))
    assert list(a["parameters"]) == list(b["parameters"])
    for c in NUMERIC:
        np.testing.assert_allclose(a[c].astype(float), b[c].astype(float), rtol=1e-9, equal_nan=True)


def test_plan_and_thesis_layouts(tmp_path):
    s = _search(_write(tmp_path, output=str(tmp_path / "o")))
    table = plan(s)
    assert sorted(table["code"]) == sorted(["c", "b", "S(c,b)", "P(c,b)"])
    assert (table["status"] == "kept").all()
    m = thesis_matches(s, table)
    # S1 (parasitic damper and inerter behind a bush) and S2 are the family k1 - c1 - b1
    assert m["S1"] == m["S2"] == "S(c,b)"
    assert m["S4"].startswith("outside the budget") and m["S3"].startswith("outside the budget")
    # read back, not recomputed
    assert plan(s).equals(pd.read_csv(tmp_path / "o" / "enumeration.csv", keep_default_na=False))


@pytest.mark.slow
def test_three_networks_on_two_workers_equal_serial(tmp_path):
    path = _write(tmp_path)
    serial = run_search(_search(path, dask="serial", output=str(tmp_path / "serial")), progress=False, limit=2)
    dist = run_search(_search(path, dask="local:2", output=str(tmp_path / "dask")), progress=False, limit=2)
    assert len(serial) == 3 and BASELINE in set(serial["code"])
    _same(serial, dist)
    # the baseline is S0 at its default design: no improvement on itself
    row = serial[serial["code"] == BASELINE].iloc[0]
    assert abs(row["improvement_J1_vs_S0_pct"]) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("checkpoint", [True, False])
def test_killed_search_restarts_to_the_same_table(tmp_path, checkpoint):
    path = _write(tmp_path, checkpoint=checkpoint)
    ref = run_search(_search(path, dask="serial", output=str(tmp_path / "ref")), progress=False)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "railopt.cli", "search", str(path), "--dask", "serial", "--out", str(out)]
    env = {**os.environ, "RAILOPT_KILL_AFTER_GEN": "2"}
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert first.returncode != 0                          # killed inside the first optimised network
    done = sorted(p.parent.name for p in (out / "networks").glob("*/result.json"))
    assert done == ["S0"]
    assert any((out / "networks").glob("*/checkpoint.journal")) == checkpoint
    assert not (out / "search.csv").exists()
    env.pop("RAILOPT_KILL_AFTER_GEN")
    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr
    assert "1/5 networks done (read back)" in second.stderr
    _same(ref, pd.read_csv(out / "search.csv", keep_default_na=False))


def test_cli_search_errors_are_one_line(tmp_path):
    p = _write(tmp_path)
    data = yaml.safe_load(p.read_text())
    data["search"]["inerter"] = 1
    p.write_text(yaml.safe_dump(data))
    r = subprocess.run([sys.executable, "-m", "railopt.cli", "search", str(p)], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "search.inerter: unknown key" in r.stderr

"""scripts/bench_synthetic.py, the QUARCH paper's Section 5.1 protocol (issue 4).

A small seeded run through build/bin/quarch_benchmark: the summary JSON has one row per
method, views and noise level with the fields the issue names; "same minimum or nearer"
counts at least the trials "same minimum" does; noise-free, the multistart reaches the
reference minimum in every trial and succeeds (3D error < 0.02) there; the samples carry
the reference's 3D error; the box plots are written as PNG.

The build directory is $QUARCH_BUILD_DIR (default <repo>/build).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("QUARCH_BUILD_DIR", REPO / "build"))
SCRIPT = REPO / "scripts" / "bench_synthetic.py"

FIELDS = {"method", "views", "noise", "trials", "success_rate", "same_minimum_rate",
          "same_minimum_or_nearer_rate", "median_err3d", "median_err3d_vs_fit", "median_time_s"}


@pytest.mark.skipif(not (BUILD / "bin" / "quarch_benchmark").exists(),
                    reason="quarch_benchmark not built")
def test_a_small_seeded_run(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, str(SCRIPT), "--build", str(BUILD), "--views", "4",
                        "--noise", "0,1", "--trials", "6", "--methods",
                        "quarch_m,quarch_multistart", "--seed", "3", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.load(open(out / "summary.json"))
    assert {(x["method"], x["noise"]) for x in rows} == {
        (m, n) for m in ("quarch_m", "quarch_multistart") for n in (0, 1)}
    for x in rows:
        assert FIELDS <= set(x), sorted(FIELDS - set(x))
        assert x["views"] == 4 and x["trials"] == 6
        assert 0 <= x["same_minimum_rate"] <= x["same_minimum_or_nearer_rate"] <= 1
    multistart0 = next(x for x in rows if x["method"] == "quarch_multistart" and x["noise"] == 0)
    assert multistart0["same_minimum_rate"] == 1.0
    assert multistart0["success_rate"] == 1.0
    samples = json.load(open(out / "samples.json"))
    assert len(samples) == 4 * 6
    for s in samples:
        assert "reference_err3d" in s and "same_minimum_or_nearer" in s
        if s["same_minimum"]:
            assert s["same_minimum_or_nearer"]
    assert (out / "err3d_boxplots.png").stat().st_size > 0
    assert "same_or_nearer" in r.stdout

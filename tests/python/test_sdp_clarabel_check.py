"""sdp_benchmark --export_json and scripts/sdp_clarabel_check.py (issue 3).

Three seeded instances of each class (QUARCH (19) and the LM step (22) at 4 and 16 views,
the DAQ margin at 8) are exported by sdp_benchmark and solved again by Clarabel with our
stopping rule. The test evaluates Clarabel's x in the exported model itself (not
Clarabel's slacks): every LMI is positive semidefinite and every inequality holds there
to 1e-6, and its objective equals ours to 1e-6 relative (issue 3's cross-check tolerance),
which also checks the export's layout (sizes, the order of the upper triangle). The script
must report every row with all statuses agreeing, under both of its stopping rules, and
the objectives within 1e-6 under ours; bad input is a one-line error.

The build directory is $QUARCH_BUILD_DIR (default <repo>/build).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

clarabel = pytest.importorskip("clarabel")

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("QUARCH_BUILD_DIR", REPO / "build"))
BENCH = BUILD / "bin" / "sdp_benchmark"
SCRIPT = REPO / "scripts" / "sdp_clarabel_check.py"
sys.path.insert(0, str(REPO / "scripts"))
import sdp_clarabel_check  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    if not BENCH.exists():
        pytest.skip(f"{BENCH} not built")
    path = tmp_path_factory.mktemp("sdp") / "inst.json"
    subprocess.run([str(BENCH), "--instances", "3", "--views", "4,16", "--ours_only",
                    "--repeat", "1", "--export_json", str(path)],
                   check=True, capture_output=True, text=True,
                   env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    return path


def test_export_is_complete(exported):
    data = json.loads(exported.read_text())
    assert data["format"] == "quarch.sdp_instances" and data["version"] == 1
    classes = {(i["class"], i["views"]) for i in data["instances"]}
    assert classes == {("quarch19", 4), ("quarch19", 16), ("lm22", 4), ("lm22", 16), ("daq", 8)}
    assert len(data["instances"]) == 15
    for inst in data["instances"]:
        n = inst["num_vars"]
        assert len(inst["c"]) == n
        for lmi in inst["lmis"]:
            k = lmi["size"]
            assert len(lmi["upper"]) == k * (k + 1) // 2
            assert all(len(e) == n + 1 for e in lmi["upper"])
        assert inst["ours"]["status"] == "solved"


def upper_to_matrix(lmi, x):
    """The LMI's value at x from the exported upper triangle (column by column)."""
    k = lmi["size"]
    F = np.zeros((k, k))
    e = 0
    for j in range(k):
        for i in range(j + 1):
            row = np.asarray(lmi["upper"][e])
            F[i, j] = F[j, i] = row[0] + row[1:] @ x
            e += 1
    return F


def test_clarabel_agrees_and_its_point_is_feasible(exported):
    data = json.loads(exported.read_text())
    for inst in data["instances"]:
        P, q, A, b, cones = sdp_clarabel_check.build(inst)
        s = sdp_clarabel_check.settings(inst, 1e-8)  # our stopping rule
        sol = clarabel.DefaultSolver(P, q, A, b, cones, s).solve()
        # AlmostSolved: Clarabel's reduced tolerances (it ends there on some DAQ
        # margins at our 1e-8 relative gap, i.e. an absolute ~1e-10).
        assert str(sol.status) in ("Solved", "AlmostSolved"), (inst["class"], inst["views"],
                                                                inst["instance"])
        x = np.asarray(sol.x)
        # Clarabel's point, evaluated in the exported model (not Clarabel's own slack).
        for lmi in inst["lmis"]:
            F = upper_to_matrix(lmi, x)
            scale = max(1.0, np.abs(F).max())
            assert np.linalg.eigvalsh(F).min() >= -1e-6 * scale
        for r in inst["inequalities"]:
            r = np.asarray(r)
            assert r[0] + r[1:] @ x >= -1e-6 * max(1.0, abs(r[0]))
        a = inst["ours"]["objective"]
        c = sdp_clarabel_check.to_ours(inst, float(np.asarray(inst["c"]) @ x))
        assert abs(a - c) <= 1e-6 * max(abs(a), abs(c), inst["objective_scale"]), inst["class"]


@pytest.mark.parametrize("rule", [[], ["--clarabel_gap"]])
def test_script_reports_every_row(exported, rule):
    out = subprocess.run([sys.executable, str(SCRIPT), str(exported), "--repeat", "1"] + rule,
                         check=True, capture_output=True, text=True).stdout
    summary = json.loads(out.strip().splitlines()[-1])
    assert set(summary["status_agreement"]) == {"quarch19_4", "quarch19_16", "lm22_4", "lm22_16",
                                                "daq_8"}
    assert all(v == "3/3" for v in summary["status_agreement"].values())
    if not rule:  # our gap rule: the objectives within issue 3's 1e-6
        assert all(d <= 1e-6 for d in summary["max_rel_objective_diff"].values()), summary


def test_bad_input_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    r = subprocess.run([sys.executable, str(SCRIPT), str(bad)], capture_output=True, text=True)
    assert r.returncode != 0
    assert r.stderr.strip().startswith("ERROR:") and len(r.stderr.strip().splitlines()) == 1

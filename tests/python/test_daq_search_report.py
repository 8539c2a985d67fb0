"""scripts/daq_search_report.py on quarch_benchmark's samples (issue 3).

One seeded DAQ-protocol trial per method through build/bin/quarch_benchmark: the script
must find the search's stage message in every sample and its counts must add up (not
strictly feasible + undetermined <= problems, the shares within [0, 1]). A hand-made
sample checks the parsing exactly; bad input is a one-line error and exit 1.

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
BENCH = BUILD / "bin" / "quarch_benchmark"
SCRIPT = REPO / "scripts" / "daq_search_report.py"
sys.path.insert(0, str(REPO / "scripts"))

import daq_search_report  # noqa: E402

MESSAGE = ("branch-and-prune DAQ search: RESOLVED: ...; 153 boxes (12 discarded), 849 GEV (222 "
           "more taken from the parent box) and 153 feasibility problems (10 not strictly "
           "feasible, 130 undetermined, 90 at the SDP iteration limit; 36417 SDP iterations; "
           "0.15 s GEV, 0.95 s feasibility, 0.04 s refinement), cost (14) 0.27 -> 0.016")


def test_parse_and_summarize_a_hand_made_sample():
    p = daq_search_report.parse_stage(MESSAGE)
    assert p == {"feasibility": 153, "not_strictly_feasible": 10, "undetermined": 130,
                 "iteration_limit": 90, "sdp_iterations": 36417, "gev_s": 0.15,
                 "feasibility_s": 0.95, "refinement_s": 0.04}
    sample = {"method": "daq_branch_and_prune_chirality", "views": 8, "noise": 1,
              "stages": [{"name": "sign_correction", "seconds": 0.001, "message": "x"},
                         {"name": "daq_branch_and_prune", "seconds": 1.25,
                          "message": MESSAGE}]}
    (row,) = daq_search_report.summarize([sample, dict(sample)])
    assert row["trials"] == 2 and row["feasibility_problems"] == 306
    assert row["undetermined"] == pytest.approx(130 / 153)
    assert row["strictly_feasible"] == pytest.approx(13 / 153)
    assert row["iteration_limit"] == pytest.approx(90 / 153)
    assert row["sdp_iterations_per_trial"] == pytest.approx(36417)
    assert row["feasibility_time_share"] == pytest.approx(0.95 / 1.25)
    assert row["gev_time_share"] == pytest.approx(0.15 / 1.25)


@pytest.mark.skipif(not BENCH.exists(), reason="quarch_benchmark not built")
def test_report_on_benchmark_samples(tmp_path):
    samples = tmp_path / "s.json"
    subprocess.run([str(BENCH), "--protocol", "daq", "--views", "5", "--noise", "1",
                    "--trials", "1", "--seed", "1", "--methods",
                    "daq_branch_and_prune,daq_branch_and_prune_chirality",
                    "--samples", str(samples)], check=True, capture_output=True)
    out = tmp_path / "rows.json"
    r = subprocess.run([sys.executable, str(SCRIPT), str(samples), "--json", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())
    assert {x["method"] for x in rows} == {"daq_branch_and_prune",
                                           "daq_branch_and_prune_chirality"}
    for x in rows:
        assert x["trials"] == 1 and x["feasibility_problems"] > 0
        assert x["not_strictly_feasible"] + x["undetermined"] <= 1.0
        for k in ("strictly_feasible", "iteration_limit", "feasibility_time_share",
                  "gev_time_share"):
            assert 0.0 <= x[k] <= 1.0, (k, x)


def test_bad_input_is_one_line_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    for args in ([str(bad)], [str(tmp_path / "missing.json")]):
        r = subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)
        assert r.returncode == 1
        assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("error:")
    empty = tmp_path / "empty.json"
    empty.write_text("[]")
    r = subprocess.run([sys.executable, str(SCRIPT), str(empty)], capture_output=True, text=True)
    assert r.returncode == 1 and r.stderr.startswith("error:")

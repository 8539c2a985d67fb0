"""scripts/bench_rendered.py, the whole stage on rendered scenes with random cameras.

One seeded scene (5 views, the fastest rendering, no mapper) through the script: the
final JSON names every method with its outcome counts, each row its drawn camera and an
outcome among calibrated / wrong / refused with its errors (or its error line), and the
same seed draws the same camera again. The scene is not required to calibrate: a
refusal is a valid outcome of the bench, which counts it.

Needs the quarch binary ($QUARCH_BUILD_DIR, default <repo>/build) and `colmap`.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BUILD = Path(os.environ.get("QUARCH_BUILD_DIR", REPO / "build"))
SCRIPT = REPO / "scripts" / "bench_rendered.py"


@pytest.mark.skipif(not (BUILD / "bin" / "quarch").exists(), reason="quarch not built")
@pytest.mark.skipif(shutil.which("colmap") is None, reason="colmap is not installed")
def test_one_seeded_scene(tmp_path):
    args = [sys.executable, str(SCRIPT), "--scenes", "1", "--seed", "5", "--work_dir",
            str(tmp_path / "w"), "--methods", "quarch_multistart", "--no_mapper",
            "--views_range", "5,5", "--supersampling", "1", "--build_dir", str(BUILD)]
    r = subprocess.run(args, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["scenes"] == 1 and out["seed"] == 5
    assert set(out["methods"]) == {"quarch_multistart"}
    s = out["methods"]["quarch_multistart"]
    assert s["calibrated"] + s["wrong"] + s["refused"] == 1
    (row,) = out["rows"]
    assert row["camera"]["views"] == 5
    assert (row["camera"]["width"], row["camera"]["height"]) in {(640, 480), (800, 600), (1024, 768)}
    assert row["outcome"] in {"calibrated", "wrong", "refused"}
    if row["outcome"] == "refused":
        assert row["error"].startswith("ERROR")
    else:
        assert row["focal_error"] >= 0 and row["pp_error"] >= 0
        assert (row["outcome"] == "calibrated") == (row["focal_error"] <= out["tolerance"])
    # The scene's images are removed unless --keep.
    assert not (tmp_path / "w" / "scene00").exists()

    sys.path.insert(0, str(REPO / "scripts"))
    import bench_rendered

    again = bench_rendered.parse_args(["--views_range", "5,5"])
    assert bench_rendered.draw_camera(5, 0, again) == row["camera"]

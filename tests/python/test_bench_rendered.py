"""scripts/bench_rendered.py, the whole stage on rendered scenes with random cameras.

One seeded scene (5 views, the fastest rendering, no mapper) through the script: the
final JSON names every method with its outcome counts, each row its drawn camera and an
outcome among calibrated / wrong / refused with its errors (or its error line), and the
same seed draws the same camera again; a model written from that undistorted
render carries a distortion check that found nothing. The scene is not required to
calibrate: a refusal is a valid outcome of the bench, which counts it.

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
    assert 0 <= s["warned"] <= s["calibrated"] + s["wrong"]
    (row,) = out["rows"]
    assert row["camera"]["views"] == 5
    assert (row["camera"]["width"], row["camera"]["height"]) in {(640, 480), (800, 600), (1024, 768)}
    assert row["outcome"] in {"calibrated", "wrong", "refused"}
    assert isinstance(row["warnings"], list)
    if row["outcome"] == "refused":
        assert row["error"].startswith("ERROR")
        assert not row["warnings"]
    else:
        assert row["focal_error"] >= 0 and row["pp_error"] >= 0
        # A PINHOLE database of an undistorted render: the distortion check ran
        # and found none (no warning).
        dc = row["distortion_check"]
        assert dc is not None and dc["distortion_found"] is False, dc
        assert dc["explained_rms_px"] < 0.1 and not row["warnings"]
        assert (row["outcome"] == "calibrated") == (row["focal_error"] <= out["tolerance"])
    # The scene's images are removed unless --keep.
    assert not (tmp_path / "w" / "scene00").exists()

    sys.path.insert(0, str(REPO / "scripts"))
    import bench_rendered

    again = bench_rendered.parse_args(["--views_range", "5,5"])
    assert bench_rendered.draw_camera(5, 0, again) == row["camera"]


def test_distortion_draw_keeps_the_corners_inside_the_fold():
    """--k1_range draws k1 after everything else (a seed draws the same camera as
    without it), and raises a negative k1 so that the image corners stay within 90 %
    of the radius where SIMPLE_RADIAL folds back (render_demo_scene.py refuses them
    beyond it)."""
    sys.path.insert(0, str(REPO / "scripts"))
    import bench_rendered
    import numpy as np

    plain = bench_rendered.parse_args(["--focal_range", "0.6,0.7"])
    strong = bench_rendered.parse_args(["--focal_range", "0.6,0.7", "--k1_range=-0.6,-0.5"])
    for scene in range(20):
        a = bench_rendered.draw_camera(3, scene, plain)
        b = bench_rendered.draw_camera(3, scene, strong)
        assert a["k1"] == 0.0 and -0.6 <= b["k1"] < 0
        assert {k: v for k, v in a.items() if k != "k1"} == {k: v for k, v in b.items() if k != "k1"}
        rc = bench_rendered.corner_radius(b["width"], b["height"], b["focal"],
                                          b["focal"] * b["aspect"],
                                          b["width"] / 2 + b["pp_offset"][0],
                                          b["height"] / 2 + b["pp_offset"][1])
        fold = (2.0 / 3.0) / np.sqrt(-3.0 * b["k1"])
        assert rc < 0.9 * fold * (1 + 1e-3)

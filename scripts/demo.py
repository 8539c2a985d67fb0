#!/usr/bin/env python3
"""The built-in example: render a textured synthetic scene with a known camera,
extract and match features with COLMAP, and run quarch on the database.

The camera is chosen where COLMAP's own default guess is wrong: a narrow field
of view (COLMAP guesses f = 1.2 * max(width, height)) and a principal point
visibly off the image centre (COLMAP assumes the centre).

Prints the recovered camera (self-calibrated, then after the metric bundle
adjustment) beside the truth and COLMAP's default guess, with the errors.

Usage: demo.py [--work_dir DIR] [--num_views 12] [--build_dir build]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd, log=None):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    if log is None:
        subprocess.run(cmd, check=True, env=env)
    else:
        with open(log, "w") as f:
            r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)
        if r.returncode != 0:
            sys.exit(f"ERROR: {' '.join(cmd[:2])} failed (exit {r.returncode}); see {log}")


def colmap_focal_and_principal_point(model, params):
    """fx, fy, cx, cy of a COLMAP camera (models with one focal length first)."""
    if model in ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "SIMPLE_RADIAL_FISHEYE",
                 "RADIAL_FISHEYE"):
        return params[0], params[0], params[1], params[2]
    return params[0], params[1], params[2], params[3]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--work_dir", help="keep the example here (default: a temporary folder)")
    parser.add_argument("--num_views", type=int, default=12)
    parser.add_argument("--build_dir", default=os.environ.get("QUARCH_BUILD_DIR", os.path.join(ROOT, "build")))
    args = parser.parse_args()

    work = args.work_dir or tempfile.mkdtemp(prefix="quarch_demo.")
    os.makedirs(work, exist_ok=True)
    quarch = os.path.join(args.build_dir, "bin", "quarch")
    colmap = shutil.which("colmap") or sys.exit("ERROR: colmap is not installed (run scripts/setup.sh)")
    t0 = time.time()

    scene = os.path.join(work, "scene")
    if not os.path.exists(os.path.join(scene, "K.txt")):
        print(f"== rendering {args.num_views} views of the built-in scene into {scene}", flush=True)
        run([sys.executable, os.path.join(ROOT, "scripts", "render_demo_scene.py"),
             "--output_path", scene, "--num_views", str(args.num_views)],
            log=os.path.join(work, "render.log"))
    K = np.loadtxt(os.path.join(scene, "K.txt"))

    db = os.path.join(work, "database.db")
    if not os.path.exists(db):
        print("== colmap feature_extractor + exhaustive_matcher (CPU)", flush=True)
        threads = str(os.cpu_count() or 1)
        run([colmap, "feature_extractor", "--database_path", db,
             "--image_path", os.path.join(scene, "images"),
             "--ImageReader.single_camera", "1", "--ImageReader.camera_model", "PINHOLE",
             "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", threads],
            log=os.path.join(work, "feature_extractor.log"))
        run([colmap, "exhaustive_matcher", "--database_path", db,
             "--SiftMatching.use_gpu", "0", "--SiftMatching.num_threads", threads],
            log=os.path.join(work, "exhaustive_matcher.log"))

    print("== quarch database_info", flush=True)
    info_json = os.path.join(work, "database_info.json")
    run([quarch, "database_info", "--database_path", db, "--output_json", info_json])
    with open(info_json) as f:
        camera = json.load(f)["cameras"][0]
    guess = colmap_focal_and_principal_point(camera["model"], camera["params"])

    print()
    print("== quarch self_calibrator", flush=True)
    model = os.path.join(work, "sparse")
    log = os.path.join(work, "self_calibrator.log")
    t1 = time.time()
    run([quarch, "self_calibrator", "--database_path", db, "--output_path", model,
         "--image_path", os.path.join(scene, "images")], log=log)
    stage_seconds = time.time() - t1
    with open(log) as f:
        lines = f.read().splitlines()
    summary = lines[lines.index("Summary") + 2:] if "Summary" in lines else lines[-6:]
    print("\n".join(summary))
    with open(os.path.join(model, "report.json")) as f:
        report = json.load(f)
    k0 = report["K_self_calibrated"]
    k1 = report["K_final"]

    width = report["image_size"]["width"]
    truth = (K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1])
    rows = [
        ("truth", truth),
        ("COLMAP default guess", (guess[0], guess[1], guess[2], guess[3], 0.0)),
        ("quarch self-calibrated", (k0["fx"], k0["fy"], k0["cx"], k0["cy"], k0["skew"])),
        ("quarch after metric BA", (k1["fx"], k1["fy"], k1["cx"], k1["cy"], 0.0)),
    ]
    print()
    print("== the camera (pixels)")
    print(f"{'':>24} {'fx':>9} {'fy':>9} {'cx':>9} {'cy':>9} {'skew':>7}   {'df %':>7} {'duv %w':>7}")
    for name, (fx, fy, cx, cy, sk) in rows:
        df = 100 * max(abs(fx - truth[0]) / truth[0], abs(fy - truth[1]) / truth[1])
        duv = 100 * max(abs(cx - truth[2]), abs(cy - truth[3])) / width
        print(f"{name:>24} {fx:9.2f} {fy:9.2f} {cx:9.2f} {cy:9.2f} {sk:7.2f}   {df:7.3f} {duv:7.3f}")
    sd = report.get("intrinsics_uncertainty", {}).get("stddev", {})
    if all(isinstance(sd.get(k), (int, float)) for k in ("fx", "fy", "cx", "cy")):
        print(f"{'standard deviation':>24} {sd['fx']:9.2f} {sd['fy']:9.2f} {sd['cx']:9.2f} "
              f"{sd['cy']:9.2f}  (first order, from the metric BA)")
    print()
    print("df %: the larger focal error relative to the true focal; duv %w: the larger")
    print("principal-point error relative to the image width.")
    print(f"Model (COLMAP BIN) and report.json in {model}; self_calibrator took "
          f"{stage_seconds:.0f} s; the demo {time.time() - t0:.0f} s.")


if __name__ == "__main__":
    main()

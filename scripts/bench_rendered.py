#!/usr/bin/env python3
"""The whole stage on rendered scenes with random cameras: does it calibrate
cameras it was not tuned to, and does it refuse rather than answer wrongly?

For each scene (seeded: scene i of --seed S draws from numpy's
default_rng([S, i])), scripts/render_demo_scene.py renders the demo's kind of
scene with a camera drawn at random: image size 640 x 480, 800 x 600 or
1024 x 768; fx uniform in --focal_range times the image width; fy / fx in
--aspect_range; the principal point off the image centre by up to
--pp_offset times the width in each coordinate; zero skew; radial distortion
k1 (SIMPLE_RADIAL's, in normalised coordinates) uniform in --k1_range (default
none; write --k1_range=-0.2,0.1 for a range starting below 0), a negative k1
raised where needed so that the image corners stay within 90 % of the radius
where the mapping folds back; --views_range views along a
path whose azimuth sweeps 60-160 degrees. Then scripts/eval_real.py runs
COLMAP's feature extraction (camera model --camera_model, PINHOLE unless
given; SIMPLE_RADIAL, COLMAP's default, for distorted images) and exhaustive
matching and `quarch self_calibrator` with each method (and `colmap mapper`
unless --no_mapper) on that database.

Each method's outcome on a scene is one of:
  calibrated  within --tolerance (relative focal error (|dfx| + |dfy|) /
              (fx + fy) of the final model, after the metric BA);
  wrong       a model written, but the focal error above the tolerance;
  refused     a non-zero exit with its one-line error (the first words kept).
A refusal is the right answer when the images do not determine the camera
(e.g. a narrow field of view with few views; `colmap mapper` then often fails
too); a wrong model is never. A model written with a warning (report.json's
"warnings", e.g. lens distortion a PINHOLE camera cannot model) keeps its
outcome and is also counted as warned. With a PINHOLE camera each row also
carries its distortion check (k1, the displacement at the farthest observation,
the RMS it explains, how far the focal length moves; see self_calibrator's
--SelfCalibration.check_distortion).

Prints a table per scene and per method, a summary per method, and one final
JSON line: {"scenes", "tolerance", "methods": {method: {"calibrated", "wrong",
"refused", "warned", "median_focal_error", "median_pp_error"}}, "rows": [...]},
the errors relative to the true fx.

Usage: bench_rendered.py [--scenes 8] [--seed 1] [--work_dir /tmp/quarch_rendered]
                         [--methods quarch_multistart,daq_branch_and_prune]
                         [--no_mapper] [--tolerance 0.01] [--focal_range 0.6,2.2]
                         [--aspect_range 0.95,1.05] [--pp_offset 0.08]
                         [--views_range 5,14] [--k1_range=0,0]
                         [--camera_model PINHOLE] [--supersampling 2] [--keep]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = [(640, 480), (800, 600), (1024, 768)]


def pair(text, kind=float):
    a, b = (kind(v) for v in text.split(","))
    if a > b:
        raise argparse.ArgumentTypeError(f"{text}: the first value is above the second")
    return a, b


def corner_radius(width, height, fx, fy, cx, cy):
    """The largest normalised radius of the image corners."""
    return max(np.hypot((u - cx) / fx, (v - cy) / fy) for u in (0, width) for v in (0, height))


def draw_camera(seed, scene, args):
    """The scene's camera and path, from its own seeded generator. (The draws
    of the distortion come last, so that without --k1_range a seed draws the
    cameras it drew before that option existed.)"""
    rng = np.random.default_rng([seed, scene])
    width, height = SIZES[rng.integers(len(SIZES))]
    fx = float(rng.uniform(*args.focal_range) * width)
    cam = {
        "width": int(width), "height": int(height), "focal": round(fx, 2),
        "aspect": round(float(rng.uniform(*args.aspect_range)), 4),
        "pp_offset": [round(float(v), 2) for v in rng.uniform(-args.pp_offset, args.pp_offset, 2) * width],
        "views": int(rng.integers(args.views_range[0], args.views_range[1] + 1)),
        "azimuth_sweep": round(float(rng.uniform(60, 160)), 1),
        "render_seed": int(rng.integers(1 << 30)),
        "k1": 0.0,
    }
    if args.k1_range != (0.0, 0.0):
        k1 = float(rng.uniform(*args.k1_range))
        # For k1 < 0 the mapping folds back at the normalised distorted radius
        # (2/3) / sqrt(-3 k1) (render_demo_scene.py); keep the corners within
        # 90 % of it: k1 >= -0.12 / rc^2.
        rc = corner_radius(width, height, fx, fx * cam["aspect"], width / 2 + cam["pp_offset"][0],
                           height / 2 + cam["pp_offset"][1])
        cam["k1"] = round(max(k1, -0.12 / rc**2), 4)
    return cam


def outcome(row, Kgt, tolerance):
    """(outcome, relative focal error, relative principal point error, error line)."""
    if not row.get("ok") or "df" not in row:
        error = (row.get("error") or ["ERROR: failed"])[-1]
        return "refused", None, None, error
    f = Kgt[0, 0] + Kgt[1, 1]
    focal = row["df"] / f
    pp = row["duv"] / Kgt[0, 0]
    return ("calibrated" if focal <= tolerance else "wrong"), focal, pp, None


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenes", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--work_dir", default="/tmp/quarch_rendered")
    p.add_argument("--methods", default="quarch_multistart,daq_branch_and_prune")
    p.add_argument("--no_mapper", action="store_true", help="skip colmap mapper")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="largest relative focal error counted as calibrated")
    p.add_argument("--focal_range", type=pair, default=(0.6, 2.2), help="fx / image width")
    p.add_argument("--aspect_range", type=pair, default=(0.95, 1.05), help="fy / fx")
    p.add_argument("--pp_offset", type=float, default=0.08,
                   help="largest principal point offset from the centre, times the width")
    p.add_argument("--views_range", type=lambda t: pair(t, int), default=(5, 14))
    p.add_argument("--k1_range", type=pair, default=(0.0, 0.0),
                   help="radial distortion k1 (SIMPLE_RADIAL's, normalised coordinates)")
    p.add_argument("--camera_model", default="PINHOLE",
                   help="the database's camera model (feature_extractor's --ImageReader.camera_model)")
    p.add_argument("--supersampling", type=int, default=2)
    p.add_argument("--build_dir", default=os.environ.get("QUARCH_BUILD_DIR", str(ROOT / "build")))
    p.add_argument("--keep", action="store_true", help="keep each scene's images and databases")
    return p.parse_args(argv)


def main():
    args = parse_args()
    if args.scenes < 1 or args.views_range[0] < 3 or args.tolerance <= 0:
        sys.exit("ERROR: --scenes >= 1, --views_range from 3 and --tolerance > 0")
    methods = [m for m in args.methods.split(",") if m]
    work = Path(args.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    python = sys.executable
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen", QUARCH_BUILD_DIR=args.build_dir)

    rows = []
    for i in range(args.scenes):
        cam = draw_camera(args.seed, i, args)
        scene = work / f"scene{i:02d}"
        shutil.rmtree(scene, ignore_errors=True)
        render = [python, str(ROOT / "scripts" / "render_demo_scene.py"), "--output_path", str(scene),
                  "--num_views", str(cam["views"]), "--width", str(cam["width"]),
                  "--height", str(cam["height"]), "--seed", str(cam["render_seed"]),
                  "--focal", str(cam["focal"]), "--aspect", str(cam["aspect"]),
                  "--pp_offset", str(cam["pp_offset"][0]), str(cam["pp_offset"][1]),
                  "--azimuth_sweep", str(cam["azimuth_sweep"]), "--k1", str(cam["k1"]),
                  "--supersampling", str(args.supersampling)]
        with open(work / f"scene{i:02d}_render.log", "w") as log:
            if subprocess.run(render, stdout=log, stderr=subprocess.STDOUT, env=env).returncode:
                sys.exit(f"ERROR: rendering scene {i} failed (see {log.name})")
        evaluate = [python, str(ROOT / "scripts" / "eval_real.py"), "--image_path", str(scene / "images"),
                    "--gt_K", str(scene / "K.txt"), "--gt_cameras", str(scene / "gt_cameras"),
                    "--work_dir", str(scene / "eval"), "--methods", ",".join(methods),
                    "--camera_model", args.camera_model, "--build_dir", args.build_dir]
        if args.no_mapper:
            evaluate.append("--no_mapper")
        with open(work / f"scene{i:02d}_eval.log", "w") as log:
            if subprocess.run(evaluate, stdout=log, stderr=subprocess.STDOUT, env=env).returncode:
                sys.exit(f"ERROR: eval_real.py failed on scene {i} (see {log.name})")
        result = json.load(open(scene / "eval" / "result.json"))
        Kgt = np.array(result["K_gt"])
        for r in result["rows"]:
            if r.get("from_truth"):
                continue
            kind, focal, pp, error = outcome(r, Kgt, args.tolerance)
            rows.append({"scene": i, "camera": cam, "method": r["method"], "outcome": kind,
                         "focal_error": focal, "pp_error": pp, "error": error,
                         "warnings": r.get("warnings", []), "seconds": r.get("seconds"),
                         "distortion_check": r.get("distortion_check")})
        if not args.keep:
            shutil.rmtree(scene, ignore_errors=True)

    print(f"{'scene':>5} {'size':>9} {'fx':>7} {'fy/fx':>6} {'k1':>7} {'views':>5}  {'method':<22} "
          f"{'outcome':<10} {'focal':>8} {'pp':>8}")
    for r in rows:
        c = r["camera"]
        focal = f"{100 * r['focal_error']:.2f}%" if r["focal_error"] is not None else "-"
        pp = f"{100 * r['pp_error']:.2f}%" if r["pp_error"] is not None else "-"
        note = f"  {r['error'][:110]}" if r["error"] else ""
        note += "".join(f"  WARNING: {w[:110]}" for w in r["warnings"])
        print(f"{r['scene']:>5} {c['width']:>4}x{c['height']:<4} {c['focal']:>7.0f} {c['aspect']:>6.3f} "
              f"{c['k1']:>7.3f} "
              f"{c['views']:>5}  {r['method']:<22} {r['outcome']:<10} {focal:>8} {pp:>8}{note}")
    summary = {}
    for m in ["colmap_mapper"] * (not args.no_mapper) + methods:
        mine = [r for r in rows if r["method"] == m]
        ok = [r for r in mine if r["outcome"] != "refused"]
        summary[m] = {
            "calibrated": sum(r["outcome"] == "calibrated" for r in mine),
            "wrong": sum(r["outcome"] == "wrong" for r in mine),
            "refused": sum(r["outcome"] == "refused" for r in mine),
            "warned": sum(bool(r["warnings"]) for r in mine),
            "median_focal_error": float(np.median([r["focal_error"] for r in ok])) if ok else None,
            "median_pp_error": float(np.median([r["pp_error"] for r in ok])) if ok else None,
        }
    print()
    for m, s in summary.items():
        med = f"{100 * s['median_focal_error']:.3f}%" if s["median_focal_error"] is not None else "-"
        print(f"{m:<22} calibrated {s['calibrated']}/{args.scenes}, wrong {s['wrong']}, "
              f"refused {s['refused']}, warned {s['warned']}; median focal error {med}")
    print(json.dumps({"scenes": args.scenes, "seed": args.seed, "tolerance": args.tolerance,
                      "methods": summary, "rows": rows}))


if __name__ == "__main__":
    main()

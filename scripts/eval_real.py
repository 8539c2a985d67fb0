#!/usr/bin/env python3
"""Evaluate quarch on a real image sequence against the ground truth, with
`colmap mapper` on the same database as the baseline a user would otherwise pick.

Given a folder of images and the true K (and optionally true cameras, in the
format of ../shared/data/README.md), this
  1. extracts and matches features with COLMAP (CPU), cached in --work_dir;
  2. runs `quarch self_calibrator` with every method, each on its own copy of
     the database (the cached one is never modified);
  3. runs `colmap mapper` on another copy;
  4. with --ba_from_truth: `colmap bundle_adjuster` on each quarch model with
     the camera set to the true K (the reprojection-error minimum nearest the
     truth, on the same tracks: where our K lands on it, the remaining error
     is the data's, not the self-calibration's);
and prints and saves (markdown and JSON) per method: df = |fx - fx_gt| +
|fy - fy_gt|, duv = |u0 - u0_gt| + |v0 - v0_gt|, dskew = |skew - skew_gt| (the
skew K[0, 1]; the true skew is 0 on real sequences), the RMS error of
the camera centres after the best similarity alignment to the true ones (in the
true cameras' units), the registered views, the wall time, and the wall time
as a ratio to colmap mapper's in the same run.

Example:
  scripts/eval_real.py --image_path ../shared/data/strecha-entry-P10/images \\
      --gt_K ../shared/data/strecha-entry-P10/K.txt \\
      --gt_cameras ../shared/data/strecha-entry-P10/gt_cameras \\
      --work_dir /tmp/eval_entry --output /tmp/eval_entry/result
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
METHODS = ["quarch_multistart", "quarch_star_m", "quarch_m", "quarc_m"]


def run(cmd, log):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    t0 = time.time()
    with open(log, "w") as f:
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, env=env)
    return r.returncode, time.time() - t0


def read_gt_cameras(folder):
    """name -> (K, R (columns = camera axes in world), C)."""
    cams = {}
    for fn in sorted(os.listdir(folder)):
        if not fn.endswith(".camera"):
            continue
        rows = [list(map(float, line.split())) for line in open(os.path.join(folder, fn))
                if line.strip()]
        K = np.array(rows[0:3])
        R = np.array(rows[4:7])
        C = np.array(rows[7])
        cams[fn[: -len(".camera")]] = (K, R, C)
    return cams


def similarity_align(src, dst):
    """Umeyama: s, R, t minimising ||dst - (s R src + t)||^2; rows are points."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1
    R = U @ S @ Vt
    var = (xs ** 2).sum() / len(src)
    s = np.trace(np.diag(D) @ S) / var
    t = mu_d - s * R @ mu_s
    return s, R, t


def centre_error(model_centres, gt):
    """RMS distance of the aligned centres, over the images in both."""
    names = [n for n in model_centres if n in gt]
    if len(names) < 3:
        return None
    src = np.array([model_centres[n] for n in names])
    dst = np.array([gt[n][2] for n in names])
    s, R, t = similarity_align(src, dst)
    aligned = (s * (R @ src.T)).T + t
    return float(np.sqrt(((aligned - dst) ** 2).sum(1).mean()))


def read_model(path):
    """K (3x3), skew-free, and centres by image name, with pycolmap."""
    import pycolmap
    rec = pycolmap.Reconstruction(path)
    cam = next(iter(rec.cameras.values()))
    K = cam.calibration_matrix()
    centres = {}
    for img in rec.images.values():
        if hasattr(img, "projection_center"):
            c = img.projection_center()
        else:
            c = img.cam_from_world().inverse().translation
        centres[img.name] = np.asarray(c)
    return np.asarray(K), centres, len(rec.images)


def errors(K, Kgt):
    return {
        "fx": float(K[0, 0]), "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2]),
        "skew": float(K[0, 1]),
        "df": float(abs(K[0, 0] - Kgt[0, 0]) + abs(K[1, 1] - Kgt[1, 1])),
        "duv": float(abs(K[0, 2] - Kgt[0, 2]) + abs(K[1, 2] - Kgt[1, 2])),
        "dskew": float(abs(K[0, 1] - Kgt[0, 1])),
    }


def ba_from_truth(colmap, model, Kgt, work, log):
    """(K, seconds, adjusted model's folder) after `colmap bundle_adjuster`
    (focal lengths, principal point and distortion refined) on `model` with its
    camera set to Kgt; K is None if the bundle adjuster failed."""
    import pycolmap
    rec = pycolmap.Reconstruction(model)
    for cam in rec.cameras.values():
        try:
            cam.focal_length_x, cam.focal_length_y = float(Kgt[0, 0]), float(Kgt[1, 1])
        except Exception:  # a single-focal model (SIMPLE_*): the mean focal length
            cam.focal_length = 0.5 * float(Kgt[0, 0] + Kgt[1, 1])
        cam.principal_point_x, cam.principal_point_y = float(Kgt[0, 2]), float(Kgt[1, 2])
    start, out = os.path.join(work, "start"), os.path.join(work, "adjusted")
    for d in (start, out):
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
    rec.write(start)
    rc, seconds = run([colmap, "bundle_adjuster", "--input_path", start, "--output_path", out,
                       "--BundleAdjustment.refine_focal_length", "1",
                       "--BundleAdjustment.refine_principal_point", "1",
                       "--BundleAdjustment.refine_extra_params", "1",
                       "--BundleAdjustment.max_num_iterations", "200"], log)
    if rc:
        return None, seconds, out
    return read_model(out)[0], seconds, out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--image_path", required=True)
    p.add_argument("--gt_K", required=True)
    p.add_argument("--gt_cameras")
    p.add_argument("--work_dir", required=True)
    p.add_argument("--output", help="prefix of OUTPUT.md and OUTPUT.json (default WORK/result)")
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--camera_model", default="PINHOLE",
                   help="COLMAP camera model of the database (feature_extractor's "
                        "--ImageReader.camera_model), e.g. SIMPLE_RADIAL for distorted images")
    p.add_argument("--no_mapper", action="store_true", help="skip colmap mapper")
    p.add_argument("--ba_from_truth", action="store_true",
                   help="also run colmap bundle_adjuster on each quarch model from the true K")
    p.add_argument("--build_dir", default=os.environ.get("QUARCH_BUILD_DIR", os.path.join(ROOT, "build")))
    p.add_argument("--max_image_size", type=int, default=0,
                   help="SiftExtraction.max_image_size (0: COLMAP's default)")
    args = p.parse_args()

    quarch = os.path.join(args.build_dir, "bin", "quarch")
    colmap = shutil.which("colmap") or sys.exit("ERROR: colmap not found")
    os.makedirs(args.work_dir, exist_ok=True)
    out = args.output or os.path.join(args.work_dir, "result")
    Kgt = np.loadtxt(args.gt_K)
    gt = read_gt_cameras(args.gt_cameras) if args.gt_cameras else {}
    threads = str(os.cpu_count() or 1)

    db = os.path.join(args.work_dir, "database.db")
    if not os.path.exists(db):
        tmp = db + ".tmp"
        if os.path.exists(tmp):
            os.remove(tmp)
        cmd = [colmap, "feature_extractor", "--database_path", tmp, "--image_path", args.image_path,
               "--ImageReader.single_camera", "1", "--ImageReader.camera_model", args.camera_model,
               "--SiftExtraction.use_gpu", "0", "--SiftExtraction.num_threads", threads]
        if args.max_image_size:
            cmd += ["--SiftExtraction.max_image_size", str(args.max_image_size)]
        rc, _ = run(cmd, os.path.join(args.work_dir, "feature_extractor.log"))
        if rc:
            sys.exit("ERROR: colmap feature_extractor failed")
        rc, _ = run([colmap, "exhaustive_matcher", "--database_path", tmp, "--SiftMatching.use_gpu", "0",
                     "--SiftMatching.num_threads", threads],
                    os.path.join(args.work_dir, "exhaustive_matcher.log"))
        if rc:
            sys.exit("ERROR: colmap exhaustive_matcher failed")
        os.rename(tmp, db)

    rows = []
    mapper_seconds = None
    if not args.no_mapper:
        mdb = os.path.join(args.work_dir, "mapper.db")
        shutil.copyfile(db, mdb)
        mout = os.path.join(args.work_dir, "mapper")
        shutil.rmtree(mout, ignore_errors=True)
        os.makedirs(mout)
        rc, mapper_seconds = run([colmap, "mapper", "--database_path", mdb, "--image_path", args.image_path,
                                  "--output_path", mout, "--Mapper.num_threads", threads],
                                 os.path.join(args.work_dir, "mapper.log"))
        row = {"method": "colmap_mapper", "seconds": mapper_seconds, "ok": rc == 0}
        models = sorted(os.listdir(mout)) if os.path.isdir(mout) else []
        if rc == 0 and models:
            best = max(models, key=lambda m: read_model(os.path.join(mout, m))[2])
            K, centres, n = read_model(os.path.join(mout, best))
            row.update(errors(K, Kgt), registered=n, centre_rms=centre_error(centres, gt))
        rows.append(row)

    for method in [m for m in args.methods.split(",") if m]:
        mdb = os.path.join(args.work_dir, f"{method}.db")
        shutil.copyfile(db, mdb)
        mout = os.path.join(args.work_dir, method)
        shutil.rmtree(mout, ignore_errors=True)
        rc, seconds = run([quarch, "self_calibrator", "--database_path", mdb, "--output_path", mout,
                           "--SelfCalibration.method", method, "--image_path", args.image_path],
                          os.path.join(args.work_dir, f"{method}.log"))
        row = {"method": method, "seconds": seconds, "ok": rc == 0}
        if rc == 0:
            K, centres, n = read_model(mout)
            report = json.load(open(os.path.join(mout, "report.json")))
            k0 = report["K_self_calibrated"]
            K0 = np.array([[k0["fx"], k0["skew"], k0["cx"]], [0, k0["fy"], k0["cy"]], [0, 0, 1]])
            row.update(errors(K, Kgt), registered=n, centre_rms=centre_error(centres, gt),
                       self_calibrated=errors(K0, Kgt), warnings=report.get("warnings", []))
            dc = report.get("distortion_check")
            if dc:  # a PINHOLE camera's check (self_calibrator --SelfCalibration.check_distortion)
                row["distortion_check"] = {k: dc.get(k) for k in (
                    "distortion_found", "k1", "max_displacement_px", "explained_rms_px",
                    "relative_focal_change")}
        else:
            with open(os.path.join(args.work_dir, f"{method}.log")) as f:
                row["error"] = [l for l in f.read().splitlines() if l.startswith("ERROR")][-1:]
        rows.append(row)

    if args.ba_from_truth:
        for row in [r for r in rows if r["method"] != "colmap_mapper" and "df" in r]:
            K, seconds, _ = ba_from_truth(colmap, os.path.join(args.work_dir, row["method"]), Kgt,
                                       os.path.join(args.work_dir, f"{row['method']}_from_truth"),
                                       os.path.join(args.work_dir, f"{row['method']}_from_truth.log"))
            if K is None:
                print(f"WARNING: bundle_adjuster from the true K failed on {row['method']}'s model")
                continue
            ours = np.array([[row["fx"], row["skew"], row["cx"]], [0, row["fy"], row["cy"]], [0, 0, 1]])
            truth_ba = errors(K, Kgt)
            # How far our K is from the minimum the true K leads to.
            truth_ba["distance_to_ours"] = errors(ours, K)
            rows.append({"method": f"{row['method']}: bundle_adjuster from true K", "seconds": seconds,
                         "ok": True, "registered": row["registered"], "centre_rms": None,
                         "from_truth": True, **truth_ba})

    for row in rows:
        if mapper_seconds and not row.get("from_truth"):  # (a BA alone: no ratio)
            row["time_ratio_vs_mapper"] = row["seconds"] / mapper_seconds

    lines = [f"# {args.image_path}", "",
             f"ground truth: fx {Kgt[0, 0]:.2f} fy {Kgt[1, 1]:.2f} cx {Kgt[0, 2]:.2f} cy {Kgt[1, 2]:.2f}", "",
             "| method | df | duv | dskew | self-calibrated df / duv / dskew | centre RMS | views | time (s) | time / mapper |",
             "|---|---|---|---|---|---|---|---|---|"]
    notes = []
    for r in rows:
        if "df" not in r:
            lines.append(f"| {r['method']} | failed: {' '.join(r.get('error', []))} | | | | | | {r['seconds']:.1f} | |")
            continue
        if r.get("from_truth"):
            d = r["distance_to_ours"]
            notes.append(f"{r['method']}: our K is {d['df']:.2f} (focal) / {d['duv']:.2f} (principal point) px "
                         "from the K it converges to")
        sc = r.get("self_calibrated")
        sc_text = f"{sc['df']:.2f} / {sc['duv']:.2f} / {sc['dskew']:.2f}" if sc else "-"
        cr = f"{r['centre_rms']:.4f}" if r.get("centre_rms") is not None else "-"
        ratio = f"{r['time_ratio_vs_mapper']:.2f}" if "time_ratio_vs_mapper" in r else "-"
        lines.append(f"| {r['method']} | {r['df']:.2f} | {r['duv']:.2f} | {r['dskew']:.2f} | {sc_text} | {cr} | "
                     f"{r['registered']} | {r['seconds']:.1f} | {ratio} |")
        notes += [f"{r['method']}: WARNING: {w}" for w in r.get("warnings", [])]
    text = "\n".join(lines + ([""] + notes if notes else [])) + "\n"
    print(text)
    with open(out + ".md", "w") as f:
        f.write(text)
    with open(out + ".json", "w") as f:
        json.dump({"image_path": args.image_path, "K_gt": Kgt.tolist(), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()

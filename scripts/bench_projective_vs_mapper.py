#!/usr/bin/env python3
"""The projective front end against `colmap mapper` on the same databases.

For each size, build/bin/projective_benchmark writes its synthetic sequence
(1 px noise, 30 % missing, 5 % outliers, local visibility; see the benchmark's
header) as a COLMAP database; then `colmap mapper` (CPU, the images absent:
it only warns when colouring points) and `quarch projective_reconstructor` run
on copies of it, one after the other in this run. Prints wall times, views
registered and the ratio quarch / mapper, and one final JSON line.

Usage: bench_projective_vs_mapper.py [--views 50,200] [--build_dir build]
                                     [--work_dir /tmp/pvm] [--threads 2]
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd, log):
    t = time.time()
    with open(log, "w") as f:
        rc = subprocess.run([str(c) for c in cmd], stdout=f, stderr=subprocess.STDOUT,
                            env=dict(os.environ, QT_QPA_PLATFORM="offscreen")).returncode
    return rc, time.time() - t


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--views", default="50,200")
    p.add_argument("--build_dir", default=str(ROOT / "build"))
    p.add_argument("--work_dir", default="/tmp/quarch_pvm")
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args()
    build = Path(args.build_dir)
    work = Path(args.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    colmap = shutil.which("colmap")
    if colmap is None:
        sys.exit("needs colmap")
    subprocess.run([build / "bin" / "projective_benchmark", "--views", args.views,
                    "--database_dir", work, "--threads", str(args.threads)],
                   check=True, stdout=subprocess.DEVNULL)
    (work / "no_images").mkdir(exist_ok=True)
    rows = []
    print("views | mapper s | mapper views | quarch s | quarch views | quarch / mapper")
    for m in [int(v) for v in args.views.split(",")]:
        db = work / f"synthetic_{m}.db"
        mdb, qdb = work / f"mapper_{m}.db", work / f"quarch_{m}.db"
        shutil.copy(db, mdb)
        shutil.copy(db, qdb)
        mout = work / f"mapper_{m}"
        shutil.rmtree(mout, ignore_errors=True)
        mout.mkdir()
        rc, ms = timed([colmap, "mapper", "--database_path", mdb, "--image_path",
                        work / "no_images", "--output_path", mout,
                        "--Mapper.num_threads", args.threads], work / f"mapper_{m}.log")
        mviews = 0
        if rc == 0 and (mout / "0").is_dir():
            import pycolmap  # the venv's (scripts/requirements.txt)
            mviews = max(pycolmap.Reconstruction(str(d)).num_reg_images()
                         for d in mout.iterdir() if d.is_dir())
        pjson = work / f"quarch_{m}.json"
        rc, qs = timed([build / "bin" / "quarch", "projective_reconstructor", "--database_path", qdb,
                        "--output_path", pjson,
                        "--ProjectiveBundleAdjustment.num_threads", args.threads],
                       work / f"quarch_{m}.log")
        qviews = len(json.load(open(pjson))["views"]) if rc == 0 else 0
        row = {"views": m, "mapper_seconds": ms, "mapper_views": mviews,
               "quarch_seconds": qs, "quarch_views": qviews, "ratio": qs / ms}
        rows.append(row)
        print(f"{m} | {ms:.1f} | {mviews} | {qs:.1f} | {qviews} | {qs / ms:.2f}", flush=True)
    print(json.dumps({"rows": rows}))


if __name__ == "__main__":
    main()

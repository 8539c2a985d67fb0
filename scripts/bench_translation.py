#!/usr/bin/env python3
"""How the synthetic protocol's unspecified "small random translation" moves the
"same minimum" rates (the QUARCH paper's Section 5.1 says only that the cameras,
2.75-3.45 units from the sphere's centre and facing it, "were then perturbed by a
small random translation"; quarch_benchmark draws it uniformly in a ball of
radius --translation_perturbation, default 0.1, so every optical axis passes
within that distance of the centre).

Runs build/bin/quarch_benchmark once per radius and seed (same views, noise
levels, trials and methods in each run) and prints, per radius, views and
method, the "same minimum" rate averaged over the noise levels and seeds, with
its lowest and highest cell; then one JSON line with the same figures.

  python3 scripts/bench_translation.py --build build --radii 0.1,0.2 --seeds 1,2,3 \
      --views 4,5,6 --noise 0,0.5,1,1.5,2 --trials 100 --out bench_translation_out
"""
import argparse
import json
import os
import subprocess
from collections import defaultdict


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", default=os.environ.get("QUARCH_BUILD_DIR", "build"))
    p.add_argument("--radii", default="0.1,0.2")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--views", default="4,5,6")
    p.add_argument("--noise", default="0,0.5,1,1.5,2")
    p.add_argument("--trials", default="100")
    p.add_argument("--methods", default="quarc_m,quarch_m,quarch_star_m,quarch_multistart")
    p.add_argument("--out", default="bench_translation_out")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    exe = os.path.join(a.build, "bin", "quarch_benchmark")
    methods = a.methods.split(",")
    result = []
    for radius in a.radii.split(","):
        cells = defaultdict(list)  # (views, method) -> rates of every (seed, noise) cell
        for seed in a.seeds.split(","):
            path = os.path.join(a.out, f"r{radius}_s{seed}.json")
            cmd = [exe, "--views", a.views, "--noise", a.noise, "--trials", a.trials,
                   "--methods", a.methods, "--seed", seed, "--translation_perturbation", radius,
                   "--json", path]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            data = json.load(open(path))
            for row in data["rows"] if isinstance(data, dict) else data:
                cells[(row["views"], row["method"])].append(row["same_minimum_rate"])
        for views in sorted({v for v, _ in cells}):
            for m in methods:
                rates = cells.get((views, m))
                if not rates:
                    continue
                mean = sum(rates) / len(rates)
                print(f"radius {radius:>5}  {views} views  {m:18s} mean {mean:.3f}  "
                      f"cells {min(rates):.2f}-{max(rates):.2f} ({len(rates)})")
                result.append({"radius": float(radius), "views": views, "method": m,
                               "mean_same_minimum_rate": round(mean, 4),
                               "min_cell": min(rates), "max_cell": max(rates),
                               "cells": len(rates)})
    print(json.dumps({"rows": result}))


if __name__ == "__main__":
    main()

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
its lowest and highest cell; per radius and views, when both are run, the paired
count of trials QUARCH*M reaches the same minimum and QUARCH-M does not and the
reverse (same instances), with a two-sided sign test, and the number of cells
(seed, noise) where QUARCH*M's rate is below QUARCH-M's; then one JSON line with
the same figures.

  python3 scripts/bench_translation.py --build build --radii 0.1,0.2 --seeds 1,2,3 \
      --views 4,5,6 --noise 0,0.5,1,1.5,2 --trials 100 --out bench_translation_out
"""
import argparse
import json
import math
import os
import subprocess
from collections import defaultdict


def sign_test(a, b):
    """Two-sided sign test p-value of a against b discordant pairs."""
    n = a + b
    if n == 0:
        return 1.0
    k = min(a, b)
    return min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n)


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
        # views -> [QUARCH*M alone, QUARCH-M alone, cells with QUARCH*M < QUARCH-M, cells]
        paired = defaultdict(lambda: [0, 0, 0, 0])
        for seed in a.seeds.split(","):
            path = os.path.join(a.out, f"r{radius}_s{seed}.json")
            samples_path = os.path.join(a.out, f"r{radius}_s{seed}_samples.json")
            cmd = [exe, "--views", a.views, "--noise", a.noise, "--trials", a.trials,
                   "--methods", a.methods, "--seed", seed, "--translation_perturbation", radius,
                   "--json", path, "--samples", samples_path]
            print(" ".join(cmd), flush=True)
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
            data = json.load(open(path))
            rate = {}
            for row in data["rows"] if isinstance(data, dict) else data:
                cells[(row["views"], row["method"])].append(row["same_minimum_rate"])
                rate[(row["views"], row["noise"], row["method"])] = row["same_minimum_rate"]
            trial = defaultdict(dict)
            for x in json.load(open(samples_path)):
                trial[(x["views"], x["noise"], x["trial"])][x["method"]] = x["same_minimum"]
            for (views, _, _), m in trial.items():
                if "quarch_m" in m and "quarch_star_m" in m:
                    paired[views][0] += m["quarch_star_m"] and not m["quarch_m"]
                    paired[views][1] += m["quarch_m"] and not m["quarch_star_m"]
            for (views, noise, m) in rate:
                if m == "quarch_m" and (views, noise, "quarch_star_m") in rate:
                    paired[views][2] += rate[(views, noise, "quarch_star_m")] < rate[(views, noise, m)]
                    paired[views][3] += 1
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
        for views in sorted(paired):
            w, l, short, n = paired[views]
            p = sign_test(w, l)
            print(f"radius {radius:>5}  {views} views  paired: QUARCH*M alone {w}, QUARCH-M alone "
                  f"{l} (sign test p {p:.3g}); cells with QUARCH*M below QUARCH-M {short} of {n}")
            result.append({"radius": float(radius), "views": views,
                           "quarch_star_m_alone": w, "quarch_m_alone": l, "sign_test_p": p,
                           "cells_quarch_star_m_below": short, "cells": n})
    print(json.dumps({"rows": result}))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Runs quarch_benchmark (the QUARCH paper's Section 5.1 protocol) and writes
box plots like the paper's Figures 2 and 3 (3D error per method and noise level,
one panel per number of views; samples beyond 0.02 compressed into a small band
above the dashed line, keeping their order; failures drawn at the top of the
band) plus the JSON summary.

  /work/main/.venv/bin/python scripts/bench_synthetic.py --build build \
      --views 4,5,6 --noise 0,0.5,1,1.5,2 --trials 100 --out bench_out
"""
import argparse
import json
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LIMIT = 0.02


def compress(values):
    """Values above LIMIT mapped uniformly, in order, into (LIMIT, 1.25 LIMIT]."""
    v = np.asarray(values, dtype=float)
    out = v.copy()
    above = np.where(~(v <= LIMIT))[0]
    if above.size:
        order = above[np.argsort(np.where(np.isfinite(v[above]), v[above], np.inf), kind="stable")]
        band = np.linspace(LIMIT * 1.02, LIMIT * 1.25, order.size)
        out[order] = band
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--build", default=os.environ.get("QUARCH_BUILD_DIR", "build"))
    p.add_argument("--views", default="4,5,6")
    p.add_argument("--noise", default="0,0.5,1,1.5,2")
    p.add_argument("--trials", default="100")
    p.add_argument("--methods", default="quarc_m,quarch_m,quarch_star_m,quarch_multistart")
    p.add_argument("--seed", default="1")
    p.add_argument("--out", default="bench_synthetic_out")
    a = p.parse_args()
    os.makedirs(a.out, exist_ok=True)
    summary = os.path.join(a.out, "summary.json")
    samples_path = os.path.join(a.out, "samples.json")
    exe = os.path.join(a.build, "bin", "quarch_benchmark")
    cmd = [exe, "--views", a.views, "--noise", a.noise, "--trials", a.trials, "--methods",
           a.methods, "--seed", a.seed, "--json", summary, "--samples", samples_path]
    print(" ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)
    samples = json.load(open(samples_path))
    methods = a.methods.split(",")
    views = [int(v) for v in a.views.split(",")]
    noise = [float(v) for v in a.noise.split(",")]
    rng = np.random.default_rng(0)
    fig, axes = plt.subplots(1, len(views), figsize=(5 * len(views), 4), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, nv in zip(axes[0], views):
        width = 0.8 / len(methods)
        for m, method in enumerate(methods):
            data, pos = [], []
            for k, s in enumerate(noise):
                e = [x["err3d"] if x["ok"] else np.inf for x in samples
                     if x["method"] == method and x["views"] == nv and abs(x["noise"] - s) < 1e-9]
                if not e:
                    continue
                c = compress(e)
                data.append(c)
                pos.append(k + (m - (len(methods) - 1) / 2) * width)
                ax.scatter(pos[-1] + rng.uniform(-0.3, 0.3, len(c)) * width, c, s=4,
                           color=colors[m % len(colors)], alpha=0.5)
            if data:
                b = ax.boxplot(data, positions=pos, widths=width * 0.9, showfliers=False,
                               patch_artist=True)
                for patch in b["boxes"]:
                    patch.set_facecolor(colors[m % len(colors)])
                    patch.set_alpha(0.4)
            ax.plot([], [], color=colors[m % len(colors)], label=method, lw=6, alpha=0.5)
        ax.axhline(LIMIT, ls="--", color="k", lw=0.8)
        ax.set_xticks(range(len(noise)))
        ax.set_xticklabels([f"{s:g}" for s in noise])
        ax.set_xlabel("noise (px)")
        ax.set_ylabel("3D error")
        ax.set_ylim(0, LIMIT * 1.3)
        ax.set_title(f"{nv} views")
        ax.legend(fontsize=7)
    fig.tight_layout()
    png = os.path.join(a.out, "err3d_boxplots.png")
    fig.savefig(png, dpi=120)
    print("wrote", png, "and", summary)
    for row in json.load(open(summary)):
        print(f"{row['method']:18s} {row['views']:3d} {row['noise']:4.1f} "
              f"success {row['success_rate']:.3f} same_min {row['same_minimum_rate']:.3f} "
              f"same_or_nearer {row['same_minimum_or_nearer_rate']:.3f} "
              f"med_err3d {row['median_err3d']} med_vs_fit {row['median_err3d_vs_fit']} "
              f"time {row['median_time_s']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

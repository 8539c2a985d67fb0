#!/usr/bin/env python3
"""The bundled SDP solver's instances solved again by Clarabel (issue 3).

Clarabel (https://clarabel.org, PyPI `clarabel`) is an interior-point solver of the
same family as ours: a homogeneous self-dual embedding with Nesterov-Todd scaling and a
Mehrotra-type predictor-corrector. Its iteration count on the same instances, at the same
stopping rule, tells whether ours is where the algorithm puts it; its time is a third
reference beside SDPA and DSDP (sdp_benchmark).

    build/bin/sdp_benchmark --instances 100 --ours_only --export_json inst.json
    .venv/bin/python scripts/sdp_clarabel_check.py inst.json [--tol 1e-8] [--clarabel_gap]
        [--repeat 3]

Stopping rules. Ours stops at a relative gap of 1e-8 against max(|p|, |d|) (no floor;
SdpOptions::relative_gap_tolerance, with an absolute floor of 1e-16). Clarabel's relative
gap is |p - d| / max(1, min(|p|, |d|)), i.e. an absolute gap for objectives below 1. By
default each instance gets Clarabel's tolerances so that it stops where ours does:
tol_gap_rel and tol_gap_abs = tol * max(|our objective|, 1e-12) (for the "log2det"
class, QUARCH (19), that of the linear model's objective, -exp(ours / 2)). With
--clarabel_gap Clarabel keeps its own rule (tol_gap_rel = tol_gap_abs = tol).
tol_feas = tol in both.

Per class and size: instances, status agreement (our "solved" / "solved to reduced
accuracy" against Clarabel's Solved / AlmostSolved), mean iterations (ours, Clarabel),
the largest relative objective difference (floored by the instance's objective_scale,
as in sdp_benchmark), median CPU ms (ours, from the export: the median of sdp_benchmark's
--repeat solves, from the SdpModel) and Clarabel's time (the median over --repeat solves
of its own solve_time, which starts from its data already in Clarabel's form: the
conversion in this script is not counted), and the median per-instance ratio
Clarabel / ours. The two times come from two processes run one after the other, so
their ratio moves with the machine's speed between the runs. One final JSON line.
"""
import argparse
import json
import math
import sys

import numpy as np

try:
    import clarabel
    import scipy.sparse as sparse
except ImportError as e:  # pragma: no cover - a set-up problem, reported in one line
    sys.exit(f"ERROR: {e}: run scripts/setup.sh (scripts/requirements.txt lists clarabel)")


def build(inst):
    """Clarabel's form: min c'x s.t. b - A x in K (zero, nonnegative, PSD triangle)."""
    n = inst["num_vars"]
    rows, rhs, cones = [], [], []
    eqs = inst["equalities"]
    if eqs:
        e = np.array(eqs, dtype=float).reshape(len(eqs), n + 1)
        rhs += list(e[:, 0])
        rows += list(-e[:, 1:])
        cones.append(clarabel.ZeroConeT(len(eqs)))
    lp_const, lp_rows = [], []
    for lmi in inst["lmis"]:
        k = lmi["size"]
        u = np.array(lmi["upper"], dtype=float).reshape(-1, n + 1)
        if k == 1:
            lp_const.append(u[0, 0])
            lp_rows.append(-u[0, 1:])
            continue
        # Clarabel's PSD triangle: the upper triangle by columns, off-diagonal
        # entries times sqrt(2). Our "upper" is in that order already.
        e = 0
        for j in range(k):
            for i in range(j + 1):
                w = 1.0 if i == j else math.sqrt(2.0)
                rhs.append(w * u[e, 0])
                rows.append(-w * u[e, 1:])
                e += 1
        cones.append(clarabel.PSDTriangleConeT(k))
    for r in inst["inequalities"]:
        r = np.array(r, dtype=float)
        lp_const.append(r[0])
        lp_rows.append(-r[1:])
    if lp_const:
        rhs += lp_const
        rows += lp_rows
        cones.append(clarabel.NonnegativeConeT(len(lp_const)))
    A = sparse.csc_matrix(np.array(rows).reshape(len(rows), n))
    return (sparse.csc_matrix((n, n)), np.array(inst["c"], dtype=float), A, np.array(rhs),
            cones)


def to_ours(inst, clarabel_objective):
    """Clarabel's c'x as our reported objective."""
    if inst["objective_map"] == "log2det":
        return 2.0 * math.log(-clarabel_objective) if clarabel_objective < 0 else -math.inf
    return clarabel_objective + inst["c0"]


def linear_objective(inst):
    """Our objective on the linear model (what Clarabel's gap is measured on)."""
    v = inst["ours"]["objective"]
    return -math.exp(v / 2.0) if inst["objective_map"] == "log2det" else v - inst["c0"]


def settings(inst, tol, clarabel_gap=False):
    """Clarabel's settings for one instance (see the module's docstring)."""
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.max_iter = 200
    s.tol_feas = tol
    if clarabel_gap:
        s.tol_gap_rel = s.tol_gap_abs = tol
    else:
        s.tol_gap_rel = 1e-14  # off: the absolute gap below is our relative one
        s.tol_gap_abs = tol * max(abs(linear_objective(inst)), 1e-12)
    return s


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("instances", help="the JSON of sdp_benchmark --export_json")
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--repeat", type=int, default=3, help="solves per instance (median time)")
    ap.add_argument("--clarabel_gap", action="store_true",
                    help="Clarabel's own relative gap (floor 1) instead of ours")
    args = ap.parse_args()
    try:
        with open(args.instances) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"ERROR: {args.instances}: {e}")
    if data.get("format") != "quarch.sdp_instances" or data.get("version") != 1:
        sys.exit(f"ERROR: {args.instances}: not a quarch.sdp_instances file (version 1)")
    groups = {}
    for inst in data["instances"]:
        groups.setdefault((inst["class"], inst["views"]), []).append(inst)
    print(f"{'class':9s} {'views':>5s} {'n':>4s} {'agree':>7s} {'iters':>6s} {'clar_it':>7s} "
          f"{'max_relobj':>10s} {'ours_cpu':>8s} {'clar_ms':>8s} {'ratio':>6s}")
    summary = {"mean_iterations_ours": {}, "mean_iterations_clarabel": {},
               "median_clarabel_over_ours": {}, "max_rel_objective_diff": {},
               "status_agreement": {}}
    for (cls, views), insts in groups.items():
        agree = 0
        it_o, it_c, t_o, t_c, ratios = [], [], [], [], []
        max_rel = 0.0
        for inst in insts:
            P, q, A, b, cones = build(inst)
            s = settings(inst, args.tol, args.clarabel_gap)
            # Solved `repeat` times, its time the median (as sdp_benchmark does
            # for every solver; the first solve in the process is ~20x slower).
            times = []
            for _ in range(args.repeat):
                sol = clarabel.DefaultSolver(P, q, A, b, cones, s).solve()
                times.append(1e3 * sol.solve_time)
            clar_ms = float(np.median(times))
            status = str(sol.status)
            ours = inst["ours"]
            ours_ok = ours["status"].startswith("solved")
            clar_ok = status in ("Solved", "AlmostSolved")
            agree += ours_ok == clar_ok
            if ours_ok and clar_ok:
                a, c = ours["objective"], to_ours(inst, sol.obj_val)
                max_rel = max(max_rel, abs(a - c) / max(abs(a), abs(c), inst["objective_scale"]))
            it_o.append(ours["iterations"])
            it_c.append(sol.iterations)
            t_o.append(ours["cpu_ms"])
            t_c.append(clar_ms)
            ratios.append(clar_ms / max(ours["cpu_ms"], 1e-6))
        key = f"{cls}_{views}"
        ratio = float(np.median(ratios))
        print(f"{cls:9s} {views:5d} {len(insts):4d} {agree:3d}/{len(insts):<3d} "
              f"{np.mean(it_o):6.2f} {np.mean(it_c):7.2f} {max_rel:10.2e} "
              f"{np.median(t_o):8.3f} {np.median(t_c):8.3f} {ratio:6.1f}")
        summary["mean_iterations_ours"][key] = round(float(np.mean(it_o)), 2)
        summary["mean_iterations_clarabel"][key] = round(float(np.mean(it_c)), 2)
        summary["median_clarabel_over_ours"][key] = round(ratio, 2)
        summary["max_rel_objective_diff"][key] = float(f"{max_rel:.3e}")
        summary["status_agreement"][key] = f"{agree}/{len(insts)}"
    summary["reference"] = (f"Clarabel {clarabel.__version__} (tol {args.tol:g}, "
                            f"{'its own gap rule' if args.clarabel_gap else 'our gap rule'})")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

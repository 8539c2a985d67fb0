#!/usr/bin/env python3
"""What the DAQ branch-and-prune search's LMI feasibility tests answered (issue 3).

Reads the per-trial samples of `build/bin/quarch_benchmark --samples PATH` (methods
daq_branch_and_prune and daq_branch_and_prune_chirality) and prints, per method, views
and noise, how the search's feasibility problems ended: not strictly feasible, strictly
feasible, undetermined (the box is kept: the margin problem's SDP stopped short of its
stopping rule and no witness was found), and how many of the SDPs ran to their iteration
limit; the SDP iterations per search (GEV and feasibility problems); and the shares of the
search's time spent in the feasibility problems and in the GEV problems. Issue 3 asks that
these questions be answered reliably, since the search prunes on them.

    build/bin/quarch_benchmark --protocol daq --views 5,8 --noise 0,1 --trials 10 \\
        --methods daq_branch_and_prune,daq_branch_and_prune_chirality --seed 1 \\
        --samples S.json
    python3 scripts/daq_search_report.py S.json [--json OUT.json]
"""

import argparse
import collections
import json
import re
import sys

STAGE = "daq_branch_and_prune"
PATTERN = re.compile(
    r"and (\d+) feasibility problems \((\d+) not strictly feasible, (\d+) undetermined, "
    r"(\d+) at the SDP iteration limit; (\d+) SDP iterations; ([0-9.e+-]+) s GEV, "
    r"([0-9.e+-]+) s feasibility, ([0-9.e+-]+) s refinement\)")
FIELDS = ("feasibility", "not_strictly_feasible", "undetermined", "iteration_limit",
          "sdp_iterations")


def parse_stage(message):
    """The counts and times of one search's stage message, or None."""
    m = PATTERN.search(message)
    if m is None:
        return None
    out = {f: int(m.group(i + 1)) for i, f in enumerate(FIELDS)}
    out["gev_s"] = float(m.group(6))
    out["feasibility_s"] = float(m.group(7))
    out["refinement_s"] = float(m.group(8))
    return out


def summarize(samples):
    """Rows per (method, views, noise), sorted."""
    agg = collections.OrderedDict()
    for s in samples:
        for st in s.get("stages", []):
            if st.get("name") != STAGE:
                continue
            parsed = parse_stage(st.get("message", ""))
            if parsed is None:
                continue
            key = (s["method"], s["views"], s["noise"])
            a = agg.setdefault(key, collections.Counter())
            a["trials"] += 1
            a["stage_s"] += float(st.get("seconds", 0.0))
            for k, v in parsed.items():
                a[k] += v
    rows = []
    for (method, views, noise), a in sorted(agg.items()):
        n = a["feasibility"]
        frac = (lambda k: a[k] / n) if n else (lambda k: 0.0)
        t = a["stage_s"]
        rows.append({
            "method": method, "views": views, "noise": noise, "trials": a["trials"],
            "feasibility_problems": n,
            "not_strictly_feasible": frac("not_strictly_feasible"),
            "strictly_feasible": (1.0 - frac("not_strictly_feasible") - frac("undetermined"))
            if n else 0.0,
            "undetermined": frac("undetermined"),
            "iteration_limit": frac("iteration_limit"),
            "sdp_iterations_per_trial": a["sdp_iterations"] / a["trials"],
            "feasibility_time_share": a["feasibility_s"] / t if t > 0 else 0.0,
            "gev_time_share": a["gev_s"] / t if t > 0 else 0.0,
        })
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("samples", help="quarch_benchmark --samples output")
    ap.add_argument("--json", help="also write the rows here")
    args = ap.parse_args(argv)
    try:
        with open(args.samples) as f:
            samples = json.load(f)
    except (OSError, ValueError) as e:
        print(f"error: cannot read {args.samples}: {e}", file=sys.stderr)
        return 1
    if not isinstance(samples, list):
        print(f"error: {args.samples} is not a list of samples", file=sys.stderr)
        return 1
    rows = summarize(samples)
    if not rows:
        print(f"error: no {STAGE} stage with feasibility counts in {args.samples}",
              file=sys.stderr)
        return 1
    print(f"{'method':32s} {'views':>5s} {'noise':>5s} {'problems':>8s} {'not_feas':>8s} "
          f"{'feas':>6s} {'undet':>6s} {'it_lim':>6s} {'it/trial':>8s} {'t_feas':>6s} "
          f"{'t_gev':>6s}")
    for r in rows:
        print(f"{r['method']:32s} {r['views']:5d} {r['noise']:5.2f} "
              f"{r['feasibility_problems']:8d} {r['not_strictly_feasible']:8.2f} "
              f"{r['strictly_feasible']:6.2f} {r['undetermined']:6.2f} "
              f"{r['iteration_limit']:6.2f} {r['sdp_iterations_per_trial']:8.0f} "
              f"{r['feasibility_time_share']:6.2f} {r['gev_time_share']:6.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())

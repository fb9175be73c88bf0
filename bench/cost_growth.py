#!/usr/bin/env python3
"""Cost growth (issue 6): time and peak memory of filling case 1 (one layer,
fixed point to 1e-3, no opening) against the number of dofs, P1, on 1 and 2
MPI ranks, with the fitted exponent t ~ dofs^p. Writes
bench/results/cost_growth.csv and cost_growth.png.

    python3 bench/cost_growth.py [--hopper build/hopper] [--sizes 0.01 0.005 ...]
"""
import argparse
import json
import os
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "cost"
RESULTS = ROOT / "bench" / "results"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--sizes", type=float, nargs="+", default=[0.01, 0.005, 0.0025, 0.0015, 0.001])
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    RUNS.mkdir(parents=True, exist_ok=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows = []
    for ranks in args.ranks:
        for h in args.sizes:
            name = f"h{h * 1e3:g}mm_np{ranks}"
            case = RUNS / f"{name}.toml"
            case.write_text(f'base = "{ROOT}/cases/case1.toml"\n[mesh]\nsize_bulk = {h}\n'
                            f'size_outlet = {h / 4}\nsize_transition = {h / 4}\n'
                            '[filling]\ntolerance = 1e-3\n[opening]\nenabled = false\n'
                            '[output]\nplots = false\n')
            cmd = [args.hopper, "run", str(case), "--out", str(RUNS / name)]
            if ranks > 1:
                cmd = ["mpirun", "--allow-run-as-root", "-n", str(ranks)] + cmd
            p = subprocess.run(cmd, env=dict(os.environ, OMP_NUM_THREADS="1"),
                               capture_output=True, text=True)
            if p.returncode != 0:
                print(name, "failed:", p.stderr[-500:], flush=True)
                continue
            s = json.loads((RUNS / name / "summary.json").read_text())
            t = s["timings"]
            row = {"ranks": ranks, "h": h, "dofs": s["mesh"]["dofs"], "seconds": s["seconds"],
                   "mesh_s": t["mesh"]["seconds"], "solve_s": t["linear solve"]["seconds"],
                   "solves": t["linear solve"]["calls"],
                   "memory_mb": s["peak_memory_mb"]["all_ranks"]}
            rows.append(row)
            print(row, flush=True)
    with open(RESULTS / "cost_growth.csv", "w") as f:
        f.write("ranks,h,dofs,seconds,mesh_s,solve_s,solves,memory_mb\n")
        for r in rows:
            f.write(",".join(str(r[k]) for k in ["ranks", "h", "dofs", "seconds", "mesh_s",
                                                  "solve_s", "solves", "memory_mb"]) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    lines = []
    for ranks in args.ranks:
        rr = [r for r in rows if r["ranks"] == ranks]
        if len(rr) < 2:
            continue
        d = np.array([r["dofs"] for r in rr])
        t = np.array([r["seconds"] for r in rr])
        m = np.array([r["memory_mb"] for r in rr])
        pt = np.polyfit(np.log(d[1:]), np.log(t[1:]), 1)[0] if len(rr) > 2 else np.nan
        pm = np.polyfit(np.log(d[1:]), np.log(m[1:]), 1)[0] if len(rr) > 2 else np.nan
        a.loglog(d, t, "o-", label=f"{ranks} rank(s): t ~ dofs^{pt:.2f}")
        b.loglog(d, m, "o-", label=f"{ranks} rank(s): memory ~ dofs^{pm:.2f}")
        lines.append(f"{ranks} rank(s): time exponent {pt:.2f}, memory exponent {pm:.2f} "
                     f"(fitted above the smallest mesh)")
    for ax, lab in ((a, "run time (s)"), (b, "peak memory, all ranks (MB)")):
        ax.set_xlabel("dofs")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("case 1 filled (1 layer, P1): cost growth", fontsize=9)
    fig.tight_layout()
    fig.savefig(RESULTS / "cost_growth.png", dpi=110)
    (RESULTS / "cost_growth.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

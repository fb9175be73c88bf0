#!/usr/bin/env python3
"""The rounded apex against the sharp yield surface (issue 13, run time of
case 1's F): the first round of cases/case1_collapse.toml (flow
consolidation, P2) on the 40/10 mm mesh M1 and on the case's own 20/5 mm
mesh M2, with the sharp surface at Newton's cap of 150 (the default) and
the rounded apex ([opening] apex_rounding) at caps of 40 and 150. One run
at a time, one core each. Writes bench/results/apex_rounding.{csv,md}:
F's bracket, the linear solves, the Newton iterations of the converged
steps, the seconds of the release, the search and the whole run.

    python3 bench/apex_rounding.py [--hopper build/hopper] [--quick]

--quick: M1 only, with Coulomb and with frictionless walls (about 2 min).
"""
import argparse
import csv
import json
import os
import re
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "apex_rounding"
RESULTS = ROOT / "bench" / "results"
CASE = ROOT / "cases" / "case1_collapse.toml"
M1 = "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.01\nsize_transition = 0.01\n"
MESHES = {"M1 40/10 mm": M1,
          "M1, frictionless walls": M1 + '[walls]\ncondition = "slip"\n',
          "M2 20/5 mm (the case's)": ""}
VARIANTS = [("sharp", 0.0, 150), ("eps 0.1", 0.1, 40), ("eps 0.2", 0.2, 40), ("eps 0.2", 0.2, 150)]


def run(hopper, name, mesh, eps, cap):
    tag = re.sub(r"[^a-z0-9]+", "_", f"{name} {eps} {cap}".lower())
    case = RUNS / f"{tag}.toml"
    out = RUNS / tag
    case.write_text(f'base = "{CASE}"\n{mesh}[opening]\nmax_rounds = 1\napex_rounding = {eps}\n'
                    f"newton_max_iterations = {cap}\n[output]\nplots = false\n")
    start = time.time()
    p = subprocess.run([str(hopper), "run", str(case), "--out", str(out)],
                       env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, text=True)
    seconds = time.time() - start
    if p.returncode != 0:
        return {"error": (p.stderr.strip().splitlines() or ["?"])[-1], "seconds": seconds}
    s = json.loads((out / "summary.json").read_text())
    c = s["opening"]["collapse"]
    its = [int(re.search(r"in (\d+) it", l).group(1)) for l in c["log"] if "converged" in l]
    return {"F_lo": c["bracket"][0], "F_hi": c["bracket"][1],
            "linear_solves": s["timings"]["linear solve"]["calls"],
            "search_solves": c["solves"], "failed": sum("NO EQUILIBRIUM" in l for l in c["log"]),
            "newton_converged": f"{min(its)}-{max(its)}" if its else "",
            "release_s": round(c["gate_release_seconds"], 1),
            "search_s": round(c["search_seconds"], 1), "run_s": round(s["seconds"], 1),
            "verdict": c["verdict"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    RUNS.mkdir(parents=True, exist_ok=True)
    rows = []
    for mesh_name, mesh in MESHES.items():
        if a.quick and not mesh_name.startswith("M1"):
            continue
        for name, eps, cap in VARIANTS:
            if "frictionless" in mesh_name and cap == 150 and eps > 0:
                continue
            r = run(a.hopper, mesh_name, mesh, eps, cap)
            r.update({"mesh": mesh_name, "surface": name, "cap": cap})
            rows.append(r)
            print(mesh_name, name, cap, r, flush=True)
    keys = ["mesh", "surface", "cap", "F_lo", "F_hi", "linear_solves", "search_solves", "failed",
            "newton_converged", "release_s", "search_s", "run_s", "verdict", "error"]
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "apex_rounding.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in keys})
    lines = ["# The rounded apex against the sharp surface (`python3 bench/apex_rounding.py`)", "",
             "Case 1's first round (flow consolidation, P2), one run at a time on one core. "
             "docs/numerics.md, \"Where Newton stalls\", says what it shows.", "",
             "| mesh | surface | cap | F bracket | linear solves | search solves (failed) | "
             "Newton per converged step | release s | search s | run s | verdict |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['mesh']} | {r['surface']} | {r['cap']} | failed: {r['error']} |"
                         " | | | | | | |")
            continue
        lines.append(f"| {r['mesh']} | {r['surface']} | {r['cap']} | [{r['F_lo']:.3f}, "
                     f"{r['F_hi']:.3f}] | {r['linear_solves']} | {r['search_solves']} "
                     f"({r['failed']}) | {r['newton_converged']} | {r['release_s']} | "
                     f"{r['search_s']} | {r['run_s']} | {r['verdict']} |")
    (RESULTS / "apex_rounding.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Case 1's first round as a collapse analysis, end to end (fill, open, F):
run time by phase and the answer, for the two ways F is found: the Newton
search (load steps in F, `[opening] search = "newton"`, the default) and the
discrete static limit alone (`search = "static_limit"`, a cone program
solved by the driver's interior point, src/plasticity/static_limit.h).

The Newton search reports F to its bracket (0.5 %); the static limit the
discrete limit itself where the walls make it the FE's problem, and for the
case's non-dilating Coulomb wall its F by the fixed point on the wall's
normal traction, with the bracket [adhesion alone, associated friction]
that holds it (docs/numerics.md, "The static limit in the driver"). The
static limit also after a fill in one layer instead of ten, with and
without the bracket's lower end (cases/case1_collapse_quick.toml is the
last): with Jenike's flow consolidation it needs of the fill only the
density. One core, one run at a time, the ratio against the Newton search
on the same mesh.

    /usr/bin/python3 bench/collapse_cost.py [--hopper build/hopper] [--meshes M1 M2]
        [--runs DIR]

Writes bench/results/collapse_cost.{md,csv}.
"""
import argparse
import csv
import json
import os
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
CASE = ROOT / "cases" / "case1_collapse.toml"
MESHES = {"M1": (0.04, 0.01), "M2": (0.02, 0.005), "M3": (0.01, 0.0025)}
# (search, filling layers, the static limit's lower end computed): the case's
# 10 layers, and the static limit after a fill in one layer (the static limit
# needs only the filled density, as the consolidation is Jenike's flow
# state), with and without the lower end (cases/case1_collapse_quick.toml)
CONFIGS = [("newton", 10, True), ("static_limit", 10, True), ("static_limit", 1, True),
           ("static_limit", 1, False)]


def run(hopper, runs, mesh, search, layers, bracket):
    bulk, fine = MESHES[mesh]
    name = f"{mesh}_{search}_{layers}" + ("" if bracket else "_nobracket")
    out = runs / name
    toml = runs / f"{name}.toml"
    toml.write_text(f'base = "{CASE}"\n[opening]\nmax_rounds = 1\nsearch = "{search}"\n'
                    f"static_limit_bracket = {'true' if bracket else 'false'}\n"
                    f"[filling]\nlayers = {layers}\n"
                    f"[mesh]\nsize_bulk = {bulk}\nsize_outlet = {fine}\n"
                    f"size_transition = {fine}\n[output]\nplots = false\n")
    start = time.time()
    p = subprocess.run([hopper, "run", str(toml), "--out", str(out)], capture_output=True,
                       text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    wall = time.time() - start
    if p.returncode != 0:
        raise SystemExit(f"collapse_cost.py: {toml}: hopper failed: {p.stderr.strip()[-400:]}")
    s = json.loads((out / "summary.json").read_text())
    c = s["opening"]["collapse"]
    sl = c["static_limit"]
    static_s = sl["seconds"] if sl["computed"] else 0.0
    collapse_s = c["gate_release_seconds"] + c["search_seconds"] + static_s
    return {"mesh": mesh, "search": search, "layers": layers, "bracket": bracket,
            "dofs": s["mesh"].get("dofs", ""),
            "seconds": round(wall, 1),
            "fill_s": round(s["seconds"] - collapse_s, 1),
            "gate_release_s": round(c["gate_release_seconds"], 1),
            "search_s": round(c["search_seconds"], 1), "static_limit_s": round(static_s, 1),
            "newton_solves": c["solves"] if search == "newton" else 0,
            "cone_programs": sl["cone_programs"],
            "interior_point_iterations": sl["interior_point_iterations"],
            "F_lo": round(c["bracket"][0], 4), "F_hi": round(c["bracket"][1], 4),
            "static_F_lower": round(sl["factor_of_safety_lower"], 4)
            if sl.get("factor_of_safety_lower") is not None else "",
            "static_F": round(sl["factor_of_safety"], 4) if sl["computed"] else "",
            "static_F_wall": round(sl["factor_of_safety_non_dilating_wall"], 4)
            if sl.get("factor_of_safety_non_dilating_wall") is not None else "",
            "wall_programs": sl.get("non_dilating_wall_steps", 0),
            "verdict": s["verdict"]["outcome"],
            "dome_mm": round(1e3 * c["mechanism"].get("height", float("nan")), 0)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--meshes", nargs="+", default=["M1", "M2"], choices=list(MESHES))
    ap.add_argument("--runs", default=str(ROOT / "bench" / "runs" / "collapse_cost"))
    args = ap.parse_args()
    runs = Path(args.runs)
    runs.mkdir(parents=True, exist_ok=True)
    rows = []
    for mesh in args.meshes:
        for search, layers, bracket in CONFIGS:
            r = run(args.hopper, runs, mesh, search, layers, bracket)
            print(r, flush=True)
            rows.append(r)
    for r in rows:
        base = next(b for b in rows if b["mesh"] == r["mesh"] and b["search"] == "newton")
        r["x_newton"] = round(r["seconds"] / base["seconds"], 2)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / "collapse_cost.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# Case 1's first round end to end: Newton search against the static limit",
             "", "`/usr/bin/python3 bench/collapse_cost.py` (one core, one run at a time; "
             "cases/case1_collapse.toml with `max_rounds = 1`; layers: the fill's; bracket: the "
             "static limit's lower end computed). F: the Newton search's bracket, or the static "
             "limit's F for the non-dilating wall (the fixed point on its normal traction, of "
             "wall programs; to 0.5 %). Static bracket: [adhesion alone, associated friction], "
             "which holds it. Fill: the run's time outside the opening.", "",
             "| mesh | search | layers | bracket | run s | x Newton | fill s | gate release s | "
             "Newton search s | static limit s | Newton solves | cone programs (IP iterations) | "
             "wall programs | F | static bracket | verdict | dome mm |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        F = (f"[{r['F_lo']:.4f}, {r['F_hi']:.4f}]" if r["F_lo"] != r["F_hi"]
             else f"{r['F_lo']:.4f}")
        bracket = (f"[{r['static_F_lower']}, {r['static_F']}]" if r["static_F_lower"] != ""
                   else f"(, {r['static_F']}]")
        lines.append(f"| {r['mesh']} | {r['search']} | {r['layers']} | "
                     f"{'yes' if r['bracket'] else 'no'} | {r['seconds']} | {r['x_newton']} | "
                     f"{r['fill_s']} | {r['gate_release_s']} | {r['search_s']} | "
                     f"{r['static_limit_s']} | {r['newton_solves']} | {r['cone_programs']} "
                     f"({r['interior_point_iterations']}) | {r['wall_programs']} | {F} | {bracket} | "
                     f"{r['verdict']} | "
                     f"{r['dome_mm']:.0f} |")
    (RESULTS / "collapse_cost.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

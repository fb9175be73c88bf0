#!/usr/bin/env python3
"""Numerical-stability stress test (issue 6): case 1 on a 20 mm mesh, one
parameter pushed to an extreme at a time. Every run must finish without NaN
or say clearly why not. Writes bench/results/stability.csv and
bench/results/stability.md.

    python3 bench/stability.py [--hopper build/hopper] [--subset] [--collapse]

--subset runs a few extremes only (the ctest `stability_subset`) and exits
non-zero if any of them fails or produces NaN.
--collapse stresses the elastoplastic pipeline instead (issue 13):
cases/case1_collapse.toml on the 40/10 mm mesh, first round only, one
thing pushed at a time; writes bench/results/stability_collapse.{csv,md}
with F, whether it is determined, the verdict, and the most steps of its
weight a filling layer needed.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "stability"
RESULTS = ROOT / "bench" / "results"
CASE = ROOT / "cases" / "case1.toml"
COARSE = "[mesh]\nsize_bulk = 0.02\nsize_outlet = 0.005\nsize_transition = 0.005\n"


def run_hopper(hopper, case, out, timeout):
    """`hopper run` on one core: (exit code, seconds, summary.json or None,
    the last line it wrote to stderr)."""
    start = time.time()
    p = subprocess.run([str(hopper), "run", str(case), "--out", str(out)],
                       env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, text=True,
                       timeout=timeout)
    seconds = round(time.time() - start, 1)
    summary = out / "summary.json"
    s = json.loads(summary.read_text()) if p.returncode == 0 and summary.exists() else None
    return p.returncode, seconds, s, (p.stderr.strip().splitlines() or ["?"])[-1]


def sweep():
    s = []
    for g in [1, 10, 1e2, 1e3, 1e4, 1e5, 1e6]:
        s.append((f"gamma0 = {g:g}", f"[walls]\nnitsche_gamma0 = {g}\n"))
    for theta in [0, -1]:
        for g in [1, 1e6]:
            s.append((f"theta = {theta}, gamma0 = {g:g}",
                      f"[walls]\nnitsche_theta = {theta}\nnitsche_gamma0 = {g}\n"))
    for phi in [0.0, 30.0, 45.0, 63.43]:
        s.append((f"mu = {math.tan(math.radians(phi)):.2f}", f"[walls]\nfriction_angle = {phi}\n"))
    for nu in [0.0, 0.2, 0.45, 0.49]:
        s.append((f"nu = {nu}", None, nu))
    s.append(("orthotropic, anisotropy up to 10",
              "[filling]\nclosure = \"orthotropic\"\nmax_anisotropy = 10.0\n"))
    s.append(("very coarse mesh (80 mm)", "[mesh]\nsize_bulk = 0.08\nsize_outlet = 0.02\nsize_transition = 0.02\n"))
    s.append(("fine mesh (5 mm)", "[mesh]\nsize_bulk = 0.005\nsize_outlet = 0.00125\nsize_transition = 0.00125\n"))
    s.append(("strongly graded (40 mm -> 1.25 mm)", "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.00125\nsize_transition = 0.00125\nrefine_radius = 0.2\n"))
    for layers in [1, 50, 500]:
        s.append((f"{layers} layers", f"[filling]\nlayers = {layers}\n"))
    for b in [0.01, 0.275]:
        s.append((f"outlet {b * 1e3:g} mm", f"[geometry]\noutlet_width = {b}\n"))
    for alpha in [10, 75]:
        hc = 0.235 / math.tan(math.radians(alpha))
        s.append((f"half angle {alpha} deg", f"[geometry]\nheight_converging = {hc:.5f}\n"))
    s.append(("1e4 modulus contrast", f'material = "{ROOT}/bench/materials/flour_contrast.toml"\n'))
    return s


COLLAPSE_CASE = ROOT / "cases" / "case1_collapse.toml"
COLLAPSE_MESH = "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.01\nsize_transition = 0.01\n"


def collapse_sweep():
    """(name, [section] edits, material edits): each from case1_collapse.toml."""
    s = [("case 1 collapse (flow consolidation)", "", "")]
    s.append(("walls fixed (rigid, rough)", '[walls]\ncondition = "fixed"\n', ""))
    s.append(("walls slip (frictionless)", '[walls]\ncondition = "slip"\n', ""))
    for phi in [30.0, 45.0]:
        s.append((f"wall friction {phi:g} deg", f"[walls]\nfriction_angle = {phi}\n", ""))
    for nu in [0.0, 0.45]:
        s.append((f"nu = {nu}", "", f"[elasticity]\nnu = {nu}\n"))
    s.append(("filling consolidation", '[opening]\nconsolidation = "filling"\n', ""))
    s.append(("published flour (c0 = 0)", "", "[strength]\nc0 = 0.0\nc1 = 0.1669\n"))
    s.append(("cohesion x 10", "", "[strength]\nc0 = 325.0\nc1 = 1.669\n"))
    s.append(("tension cut-off 0.1 of the apex", "", "[strength]\ntension_cutoff = 0.1\n"))
    s.append(("P1", "[model]\ndegree = 1\n", ""))
    for layers in [1, 30]:
        s.append((f"{layers} layers", f"[filling]\nlayers = {layers}\n", ""))
    s.append(("very coarse mesh (80 mm)",
              "[mesh]\nsize_bulk = 0.08\nsize_outlet = 0.02\nsize_transition = 0.02\n", ""))
    s.append(("strongly graded (40 mm -> 2.5 mm)",
              "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.0025\nsize_transition = 0.0025\n"
              "refine_radius = 0.2\n", ""))
    for b in [0.01, 0.2]:
        s.append((f"outlet {b * 1e3:g} mm", f"[geometry]\noutlet_width = {b}\n", ""))
    for alpha in [15, 70]:
        hc = 0.235 / math.tan(math.radians(alpha))
        s.append((f"half angle {alpha} deg", f"[geometry]\nheight_converging = {hc:.5f}\n", ""))
    return s


def run_collapse(hopper, name, edits, material):
    slug = "collapse_" + "".join(ch if ch.isalnum() else "_" for ch in name)
    RUNS.mkdir(parents=True, exist_ok=True)
    case = RUNS / f"{slug}.toml"
    text = f'base = "{COLLAPSE_CASE}"\n'
    if material:
        mat = RUNS / f"{slug}_material.toml"
        mat.write_text(f'base = "{ROOT}/cases/materials/flour_intercept.toml"\n{material}')
        text += f'material = "{mat}"\n'
    body = "" if edits.startswith("[mesh]") else COLLAPSE_MESH
    first_round = "[opening]\nmax_rounds = 1\n"
    edits = (edits.replace("[opening]\n", first_round) if "[opening]\n" in edits
             else edits + first_round)
    text += body + edits + "[output]\nplots = false\n"
    case.write_text(text)
    code, seconds, s, last = run_hopper(hopper, case, RUNS / slug, 3600)
    row = {"name": name, "exit": code, "seconds": seconds}
    if s is not None:
        c = s["opening"]["collapse"]
        first = c.get("first_round", {})
        steps = [st.get("plasticity", {}).get("weight_steps", 1) for st in s["steps"]]
        values = [v for k in ("density_range", "Ex_range", "cohesion_range")
                  for v in s["end_of_filling"][k]] + [st["vertical_imbalance"] for st in s["steps"]]
        row.update({"complete": s["complete"],
                    "nan": any(v is None or not math.isfinite(v) for v in values),
                    "cells": s["mesh"]["cells"],
                    "weight_steps": max(steps),
                    "F": first.get("factor_of_safety"),
                    "lower_bound": first.get("lower_bound"),
                    "determined": c.get("determined"),
                    "verdict": s["verdict"]["outcome"]})
    else:
        # (400 characters: the filling's hint on the walls comes last)
        row.update({"complete": False, "message": last[:400]})
    print(row, flush=True)
    return row


def main_collapse(hopper):
    rows = [run_collapse(hopper, *item) for item in collapse_sweep()]
    keys = ["name", "exit", "complete", "nan", "cells", "weight_steps", "F", "lower_bound",
            "determined", "verdict", "seconds", "message"]
    with open(RESULTS / "stability_collapse.csv", "w") as f:
        f.write(",".join(keys) + "\n")
        for r in rows:
            f.write(",".join(str(r.get(k, "")).replace(",", ";") for k in keys) + "\n")
    bad = [r for r in rows if not r.get("complete") or r.get("nan")]
    with open(RESULTS / "stability_collapse.md", "w") as f:
        f.write("`python3 bench/stability.py --collapse`: cases/case1_collapse.toml on 40/10 mm "
                "(P2), first round, one thing changed at a time; one core.\n\n")
        f.write("| run | finished | NaN | cells | most weight steps of a layer | F (first round) "
                "| determined | verdict | s |\n|---|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            if r.get("complete"):
                F = r["F"]
                Ft = "-" if F is None else (">= " if r["lower_bound"] else "") + f"{F:.3f}"
                f.write(f"| {r['name']} | yes | {'YES' if r['nan'] else 'no'} | {r['cells']} | "
                        f"{r['weight_steps']} | {Ft} | {'yes' if r['determined'] else 'no'} | "
                        f"{r['verdict']} | {r['seconds']} |\n")
            else:
                f.write(f"| {r['name']} | NO (exit {r['exit']}): {r.get('message', '')} "
                        f"| | | | | | | {r['seconds']} |\n")
        f.write(f"\n{len(rows) - len(bad)} of {len(rows)} runs finished without NaN.\n")
    print((RESULTS / "stability_collapse.md").read_text())


# Extremes that must pass (the ctest): see stability.md for the full sweep.
SUBSET = ["gamma0 = 1e+06", "theta = -1, gamma0 = 1", "mu = 2.00", "nu = 0.49",
          "outlet 10 mm", "1e4 modulus contrast"]


def run(hopper, name, edits, nu=None):
    slug = "".join(ch if ch.isalnum() else "_" for ch in name)
    RUNS.mkdir(parents=True, exist_ok=True)
    case = RUNS / f"{slug}.toml"
    text = f'base = "{CASE}"\n'
    extra = ""
    if nu is not None:
        mat = RUNS / f"{slug}_material.toml"
        mat.write_text(f'base = "{ROOT}/cases/materials/flour.toml"\n[elasticity]\nnu = {nu}\n')
        text += f'material = "{mat}"\n'
    if edits and edits.startswith("material"):
        text += edits
        edits = ""
    body = COARSE if not (edits and edits.startswith("[mesh]")) else ""
    text += body + (edits or "") + "[output]\nplots = false\n"
    case.write_text(text)
    code, seconds, s, last = run_hopper(hopper, case, RUNS / slug, 1800)
    row = {"name": name, "exit": code, "seconds": seconds}
    if s is not None:
        newton = [n for st in s["steps"] for n in st["newton_iterations"]]
        # nlohmann::json writes NaN and Inf as null.
        values = [v for k in ("density_range", "Ex_range", "Ey_range", "s1_hist_range")
                  for v in s["end_of_filling"][k]] + [st["vertical_imbalance"] for st in s["steps"]]
        nan = any(v is None or not math.isfinite(v) for v in values)
        row.update({"complete": s["complete"], "nan": nan,
                    "max_newton": max(newton), "fixed_point_not_converged": s["filling"].get("layers_not_converged", 0),
                    "imbalance": max(math.inf if st["vertical_imbalance"] is None
                                     else st["vertical_imbalance"] for st in s["steps"]),
                    "density_max": s["end_of_filling"]["density_range"][1],
                    "verdict": s["verdict"]["outcome"],
                    "fallen": round(s["verdict"]["evidence"]["fallen_fraction"], 3)})
    else:
        row.update({"complete": False, "message": last[:200]})
    print(row, flush=True)
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--subset", action="store_true")
    ap.add_argument("--runs", help="directory for the runs (default bench/runs/stability)")
    ap.add_argument("--collapse", action="store_true",
                    help="the elastoplastic sweep (stability_collapse.md) instead")
    args = ap.parse_args()
    global RUNS
    if args.runs:
        RUNS = Path(args.runs)
    if args.collapse:
        RESULTS.mkdir(parents=True, exist_ok=True)
        return main_collapse(args.hopper)
    rows = []
    missing = set(SUBSET) - {item[0] for item in sweep()}
    if args.subset and missing:
        sys.exit(f"stability --subset: no such runs in the sweep: {sorted(missing)}")
    for item in sweep():
        name, edits = item[0], item[1]
        nu = item[2] if len(item) > 2 else None
        if args.subset and name not in SUBSET:
            continue
        rows.append(run(args.hopper, name, edits, nu))
    bad = [r for r in rows if not r.get("complete") or r.get("nan")]
    if args.subset:
        print(f"{len(rows) - len(bad)} passed, {len(bad)} failed")
        sys.exit(1 if bad else 0)
    RESULTS.mkdir(parents=True, exist_ok=True)
    keys = ["name", "exit", "complete", "nan", "max_newton", "fixed_point_not_converged",
            "imbalance", "density_max", "verdict", "fallen", "seconds", "message"]
    with open(RESULTS / "stability.csv", "w") as f:
        f.write(",".join(keys) + "\n")
        for r in rows:
            f.write(",".join(str(r.get(k, "")).replace(",", ";") for k in keys) + "\n")
    with open(RESULTS / "stability.md", "w") as f:
        f.write("| run | finished | NaN | max Newton it | layers FP not converged | max imbalance | rho max | verdict | fallen | s |\n")
        f.write("|---|---|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            if r.get("complete"):
                f.write(f"| {r['name']} | yes | {'YES' if r['nan'] else 'no'} | {r['max_newton']} | "
                        f"{r['fixed_point_not_converged']} | {r['imbalance']:.1e} | {r['density_max']:.0f} | "
                        f"{r['verdict']} | {100 * r['fallen']:.1f} % | {r['seconds']} |\n")
            else:
                f.write(f"| {r['name']} | NO (exit {r['exit']}): {r.get('message', '')} | | | | | | | | {r['seconds']} |\n")
        f.write(f"\n{len(rows) - len(bad)} of {len(rows)} runs finished without NaN.\n")
    print((RESULTS / "stability.md").read_text())


if __name__ == "__main__":
    main()

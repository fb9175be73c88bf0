#!/usr/bin/env python3
"""Filling case 1 with Mohr-Coulomb plasticity against the elastic fill
(issue 12): cost and end-of-filling figures, on the same machine in one run.

    python3 bench/plastic_filling.py [--hopper build/hopper] [--repeat 2]

Runs, at the default mesh of cases/case1.toml, filling only:
  elastic plane stress (case 1 as published), elastic plane strain
  (cases/case1_plane_strain.toml), and plane strain with plasticity
  (cases/case1_plastic.toml) with 1, 5, 10 and 20 layers.
Each configuration runs --repeat times; the fastest filling time counts.
Writes bench/results/plastic_filling.md and .csv.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "plastic_filling"
RESULTS = ROOT / "bench" / "results"

CONFIGS = [
    ("elastic, plane stress (the source's)", "case1.toml", 1, "elastic"),
    ("elastic, plane strain", "case1_plane_strain.toml", 1, "elastic"),
    ("elastic, plane strain, theta 0", "case1_plane_strain.toml", 1, "elastic_theta0"),
] + [(f"Mohr-Coulomb, plane strain, {n} layers", "case1_plastic.toml", n, "plastic")
     for n in (1, 5, 10, 20)]


def run(hopper, name, case, layers, kind, repeat):
    RUNS.mkdir(parents=True, exist_ok=True)
    tag = f"{kind}_{layers}"
    case_file = RUNS / f"{tag}.toml"
    extra = "[walls]\nnitsche_theta = 0\n" if kind == "elastic_theta0" else ""
    case_file.write_text(f'base = "{ROOT / "cases" / case}"\n{extra}'
                         f"[filling]\nlayers = {layers}\n"
                         "[opening]\nenabled = false\n[output]\nplots = false\n")
    best = None
    for _ in range(repeat):
        out = RUNS / tag
        env = dict(os.environ, OMP_NUM_THREADS="1")
        p = subprocess.run([hopper, "run", str(case_file), "--out", str(out)],
                           capture_output=True, text=True, env=env)
        if p.returncode != 0:
            return {"name": name, "error": (p.stderr or p.stdout).strip().splitlines()[-1]}
        s = json.loads((out / "summary.json").read_text())
        steps = s["steps"]
        fill_seconds = sum(st["seconds"] for st in steps)
        if best is None or fill_seconds < best["fill_seconds"]:
            newton = [n for st in steps for n in st["newton_iterations"]]
            wall = s["wall"]
            jan = wall.get("janssen_straight_wall", {})
            last = steps[-1].get("plasticity", {})
            best = {
                "name": name, "layers": layers, "fill_seconds": fill_seconds,
                "linear_solves": len(newton) and sum(newton),
                "equilibrium_solves": len(newton),
                "fixed_point_iterations": sum(st["fixed_point_iterations"] for st in steps),
                "newton_per_solve": sum(newton) / max(len(newton), 1),
                "K_straight_wall": wall.get("K_straight_wall_mean"),
                "fe_over_janssen": jan.get("mean_ratio_fe_to_janssen"),
                "density_max": s["end_of_filling"]["density_range"][1],
                "E_max": s["end_of_filling"]["Ex_range"][1],
                "yielded_fraction": last.get("yielded_fraction"),
                "max_yield_excess": last.get("max_yield_excess"),
                "all_converged": all(st["fixed_point_converged"] for st in steps),
            }
    return best


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    rows = []
    for cfg in CONFIGS:
        r = run(a.hopper, *cfg, a.repeat)
        rows.append(r)
        print(r, flush=True)
    base = next(r for r in rows if r["name"].startswith("elastic, plane strain")
                and "error" not in r)
    RESULTS.mkdir(parents=True, exist_ok=True)
    keys = ["name", "layers", "fill_seconds", "linear_solves", "equilibrium_solves",
            "fixed_point_iterations", "newton_per_solve", "K_straight_wall",
            "fe_over_janssen", "density_max", "E_max", "yielded_fraction",
            "max_yield_excess", "all_converged", "error"]
    with open(RESULTS / "plastic_filling.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in keys})
    lines = ["# Filling case 1 with Mohr-Coulomb plasticity",
             "",
             "`python3 bench/plastic_filling.py` (default mesh of case 1, filling only, "
             f"best of {a.repeat}, OMP_NUM_THREADS=1, one rank). Ratio: filling time over "
             "the elastic plane-strain fill (1 layer, case1_plane_strain.toml).",
             "",
             "| configuration | fill s | ratio | linear solves | equilibrium solves | "
             "fixed-point its | Newton its / solve | K straight wall | FE / Janssen | "
             "rho max | yielded | max yield excess |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['name']} | failed: {r['error']} |" + " |" * 10)
            continue
        lines.append(
            f"| {r['name']} | {r['fill_seconds']:.2f} | {r['fill_seconds'] / base['fill_seconds']:.2f} "
            f"| {r['linear_solves']} | {r['equilibrium_solves']} | {r['fixed_point_iterations']} "
            f"| {r['newton_per_solve']:.1f} | {fmt(r['K_straight_wall'], '.3f')} "
            f"| {fmt(r['fe_over_janssen'], '.3f')} | {r['density_max']:.0f} "
            f"| {fmt(r['yielded_fraction'], '.3f')} | {fmt(r['max_yield_excess'], '.1e')} |")
    (RESULTS / "plastic_filling.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0 if all("error" not in r for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())

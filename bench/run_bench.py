#!/usr/bin/env python3
"""Run time against error for case 1 (issue 6): one command,

    python3 bench/run_bench.py [--hopper build/hopper] [--quick]

runs a matrix of configurations of case 1 on this machine, measures each
against a reference run (the finest configuration) on what a user reads —
the wall normal pressure at the end of filling (relative L2 along the wall),
the s1_hist field (relative L2 over the hopper), the fallen region after
opening (area of the symmetric difference) and the verdict — and writes
bench/results/bench.csv, bench/results/bench.md and
bench/results/work_precision.png. Runs go to bench/runs/ (not committed).

Corners are excluded from the wall and field errors (within 5 cm of the
transition corner, 2 cm of the gate edge): they are stress singularities,
whose values grow without bound under refinement, so an error there
measures the singularity, not the method.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs"
RESULTS = ROOT / "bench" / "results"
CASE = ROOT / "cases" / "case1.toml"


def mesh(size):
    return (f"[mesh]\nsize_bulk = {size}\nsize_outlet = {size / 4}\n"
            f"size_transition = {size / 4}\n")


def configurations(quick):
    """(name, TOML edits of case 1, ranks, PETSc options)."""
    c = []
    sizes = [0.04, 0.02, 0.01] if quick else [0.04, 0.02, 0.01, 0.005]
    for h in sizes:
        c.append((f"P1 h={h * 1e3:g}mm", mesh(h), 1, []))
    for h in sizes[:-1]:
        c.append((f"P2 h={h * 1e3:g}mm", mesh(h) + "[model]\ndegree = 2\n", 1, []))
    # (case 1 fills in one layer by default: the P1 h=10mm row)
    for layers in ([10, 165] if not quick else [10]):
        c.append((f"P1 h=10mm {layers} layers", f"[filling]\nlayers = {layers}\n", 1, []))
    # between the mesh levels, near the 1 % line
    c.append(("P2 h=30mm", mesh(0.03) + "[model]\ndegree = 2\n", 1, []))
    c.append(("P1 h=14mm", mesh(0.014), 1, []))
    # (case 1's fixed-point tolerance is 1e-2: the P1 h=10mm row)
    for tol in [1e-3, 1e-4]:
        c.append((f"P1 h=10mm tol={tol:g}", f"[filling]\ntolerance = {tol}\n", 1, []))
    for solver in ["umfpack", "superlu"]:
        c.append((f"P1 h=10mm {solver}", "", 1, ["-hopper_pc_factor_mat_solver_type", solver]))
    c.append(("P1 h=10mm 2 ranks", "", 2, []))
    c.append(("source scheme (air, lagged, 165 layers)",
              "[filling]\nunfilled = \"air\"\nupdate = \"lagged\"\nlayers = 165\n", 1, []))
    return c


def reference(quick):
    h = 0.01 if quick else 0.005
    return (f"reference P2 h={h * 1e3:g}mm tol=1e-4",
            mesh(h) + "[model]\ndegree = 2\n[filling]\ntolerance = 1e-4\n", 1, [])


def run_repeated(hopper, repeat, name, edits, ranks, petsc):
    """The fastest of `repeat` identical runs: on a shared 2-core machine a
    single run of a few seconds varies by ~25 %."""
    runs = [run(hopper, name, edits, ranks, petsc) for _ in range(repeat)]
    if any(r is None for r in runs):
        return None
    return min(runs, key=lambda r: r["summary"]["seconds"])


def run(hopper, name, edits, ranks, petsc):
    slug = "".join(ch if ch.isalnum() else "_" for ch in name)
    out = RUNS / slug
    case = RUNS / f"{slug}.toml"
    RUNS.mkdir(parents=True, exist_ok=True)
    case.write_text(f'base = "{CASE}"\n[output]\nplots = false\n' + edits)
    cmd = [str(hopper), "run", str(case), "--out", str(out)] + petsc
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "-n", str(ranks)] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1")
    start = time.time()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.time() - start
    if proc.returncode != 0:
        print(f"  {name}: FAILED\n{proc.stderr[-2000:]}", file=sys.stderr)
        return None
    summary = json.loads((out / "summary.json").read_text())
    print(f"  {name}: {wall:.1f} s, {summary['mesh']['dofs']} dofs, "
          f"verdict {summary['verdict']['outcome']}", flush=True)
    return {"name": name, "dir": out, "summary": summary, "wall": wall, "ranks": ranks}


def wall_profile(run_dir):
    """sigma_n against distance along the wall (side x > 0)."""
    s, p = [], []
    with open(run_dir / "wall_profile.csv") as f:
        for r in csv.DictReader(f):
            if int(r["side"]) > 0:
                s.append(float(r["s_along_wall_m"]))
                p.append(float(r["sigma_n_Pa"]))
    order = np.argsort(s)
    return np.array(s)[order], np.array(p)[order]


def cells(run_dir):
    data = np.genfromtxt(run_dir / "final_state.csv", delimiter=",", names=True)
    cx = (data["x0"] + data["x1"] + data["x2"]) / 3
    cy = (data["y0"] + data["y1"] + data["y2"]) / 3
    return np.column_stack([cx, cy]), data["fallen"], data["s1_hist"]


def sample_points(geometry):
    """A grid over the half hopper, away from the corner singularities."""
    W, B = geometry["width"] / 2, geometry["outlet_width"] / 2
    Hc, H = geometry["height_converging"], geometry["height_converging"] + geometry["height_straight"]
    xs, ys = np.meshgrid(np.linspace(0.005, W - 0.005, 28), np.linspace(0.005, H - 0.005, 165))
    x, y = xs.ravel(), ys.ravel()
    inside = np.where(y < Hc, x < B + (W - B) * y / Hc - 0.005, True)
    far = (np.hypot(x - W, y - Hc) > 0.05) & (np.hypot(x - B, y) > 0.02)
    keep = inside & far
    return np.column_stack([x[keep], y[keep]])


def nearest(centroids, points):
    idx = np.empty(len(points), dtype=int)
    for i in range(0, len(points), 256):
        d = ((points[i:i + 256, None, :] - centroids[None, :, :]) ** 2).sum(-1)
        idx[i:i + 256] = d.argmin(1)
    return idx


def errors(run, ref, geometry, points, ref_fields):
    s, p = wall_profile(run["dir"])
    s_ref, p_ref = ref_fields["wall"]
    s_t = geometry["transition_s"]
    grid = np.linspace(0.02, s_ref.max() - 0.02, 400)
    grid = grid[np.abs(grid - s_t) > 0.05]
    pr = np.interp(grid, s_ref, p_ref)
    wall_err = np.linalg.norm(np.interp(grid, s, p) - pr) / np.linalg.norm(pr)
    c, fallen, s1 = cells(run["dir"])
    idx = nearest(c, points)
    s1_err = np.linalg.norm(s1[idx] - ref_fields["s1"]) / np.linalg.norm(ref_fields["s1"])
    area = ref_fields["area"]
    fallen_diff = np.mean(fallen[idx] != ref_fields["fallen"]) * area
    return wall_err, s1_err, fallen_diff


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--quick", action="store_true", help="coarser reference, fewer runs")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="use bench/runs/<reference> from an earlier run if complete")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs per configuration; the fastest counts (default 3)")
    args = ap.parse_args()
    RESULTS.mkdir(parents=True, exist_ok=True)

    print("reference:", flush=True)
    ref = None
    if args.reuse_reference:
        name = reference(args.quick)[0]
        d = RUNS / "".join(ch if ch.isalnum() else "_" for ch in name)
        if (d / "summary.json").exists():
            sm = json.loads((d / "summary.json").read_text())
            ref = {"name": name, "dir": d, "summary": sm, "wall": sm["seconds"], "ranks": 1}
            print(f"  {name}: reused ({sm['seconds']:.1f} s)", flush=True)
    if ref is None:
        ref = run(args.hopper, *reference(args.quick))
    if ref is None:
        sys.exit("the reference run failed")
    g = json.loads((ref["dir"] / "analytic.json").read_text())["geometry"]
    geometry = {"width": g["straight_width"], "outlet_width": g["outlet_width"],
                "height_converging": g["converging_height"],
                "height_straight": g["straight_height"],
                "transition_s": np.hypot((g["straight_width"] - g["outlet_width"]) / 2,
                                         g["converging_height"])}
    points = sample_points(geometry)
    c, fallen, s1 = cells(ref["dir"])
    idx = nearest(c, points)
    W, B, Hc, Hs = (geometry["width"] / 2, geometry["outlet_width"] / 2,
                    geometry["height_converging"], geometry["height_straight"])
    ref_fields = {"wall": wall_profile(ref["dir"]), "s1": s1[idx], "fallen": fallen[idx],
                  "area": W * Hs + (W + B) / 2 * Hc}

    rows = []
    print("configurations:", flush=True)
    for conf in configurations(args.quick):
        r = run_repeated(args.hopper, args.repeat, *conf)
        if r is None:
            rows.append({"name": conf[0], "failed": True})
            continue
        wall_err, s1_err, fallen_diff = errors(r, ref, geometry, points, ref_fields)
        sm = r["summary"]
        t = sm["timings"]
        solves = t["linear solve"]["calls"]
        per_solve = t["linear solve"]["seconds"] / max(solves, 1)
        steps = len(sm["steps"]) + len(sm["opening"]["steps"])
        limit = per_solve * steps   # one factorisation of the active system per step
        rows.append({
            "name": r["name"], "ranks": r["ranks"], "dofs": sm["mesh"]["dofs"],
            "cells": sm["mesh"]["cells"], "seconds": round(sm["seconds"], 3),
            "linear_solves": solves, "steps": steps,
            "overhead_ratio": round(sm["seconds"] / limit, 2),
            "wall_pressure_error": round(wall_err, 5), "s1_hist_error": round(s1_err, 5),
            "fallen_symmetric_difference_m2": round(fallen_diff, 5),
            "verdict": sm["verdict"]["outcome"],
            "verdict_as_reference": sm["verdict"]["outcome"] == ref["summary"]["verdict"]["outcome"],
        })

    keys = [k for k in rows[0] if k != "failed"] if rows else []
    with open(RESULTS / "bench.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            if not r.get("failed"):
                w.writerow(r)
    base = next(r for r in rows if r["name"] == "P1 h=10mm")
    src = next((r for r in rows if r["name"].startswith("source")), None)
    with open(RESULTS / "bench.md", "w") as f:
        f.write(f"Reference: {ref['name']} ({ref['summary']['mesh']['dofs']} dofs, "
                f"{ref['summary']['seconds']:.1f} s, verdict {ref['summary']['verdict']['outcome']}).\n\n")
        f.write("| configuration | dofs | time (s) | x default | overhead | wall p error | s1_hist error | fallen diff (m2) | verdict |\n")
        f.write("|---|---|---|---|---|---|---|---|---|\n")
        for r in rows:
            if r.get("failed"):
                f.write(f"| {r['name']} | failed | | | | | | | |\n")
                continue
            f.write(f"| {r['name']} | {r['dofs']} | {r['seconds']:.2f} | "
                    f"{r['seconds'] / base['seconds']:.2f} | {r['overhead_ratio']:.1f} | "
                    f"{100 * r['wall_pressure_error']:.2f} % | {100 * r['s1_hist_error']:.2f} % | "
                    f"{r['fallen_symmetric_difference_m2']:.4f} | {r['verdict']} |\n")
        if src:
            f.write(f"\nSource scheme against the default: time ratio {src['seconds'] / base['seconds']:.2f} "
                    f"at wall-pressure error {100 * src['wall_pressure_error']:.2f} % "
                    f"(default {100 * base['wall_pressure_error']:.2f} %).\n")
    print((RESULTS / "bench.md").read_text())

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 6))
    for r in rows:
        if r.get("failed"):
            continue
        marker = "s" if r["name"].startswith("P2") else ("*" if r["name"].startswith("source") else "o")
        ax.loglog(r["seconds"], max(r["wall_pressure_error"], 1e-5), marker, ms=8)
        ax.annotate(r["name"], (r["seconds"], max(r["wall_pressure_error"], 1e-5)), fontsize=7,
                    xytext=(4, 2), textcoords="offset points")
    ax.axhline(0.01, color="grey", ls=":", lw=1)
    ax.set_xlabel("run time (s), whole run: mesh, filling, opening, output")
    ax.set_ylabel("wall normal pressure error (relative L2, corners excluded)")
    ax.set_title(f"case 1, work against precision (reference: {ref['name']})", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(RESULTS / "work_precision.png", dpi=110)


if __name__ == "__main__":
    main()

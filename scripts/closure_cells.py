"""Where a filled state sits against the single-cell stability of the
orthotropic closure (docs/orthotropic_closure.md): per cell K = s_h/s_v,
r = Ey/Ex and the anisotropy slope p w = p (1 - nu/K) / (1 - nu^2 r) (plane
stress), counted as stable (p |w| < 1), unstable, floored (s_h or s_v below
the density floor's stress: no feedback) or in tension; and the body-level
tangent D = d sigma / d eps of each cell (scripts/closure_tangent.py):
the cells where sym(D) is indefinite (Hill's condition fails) and where D
has an eigenvalue that is complex or not positive. The tangent count also
runs on an isotropic or plane-strain run (closure and formulation from its
summary.json), for comparison.

    xvfb-run -a pvbatch scripts/closure_cells.py RUN_DIR [MATERIAL_TOML]

RUN_DIR is a `hopper run` of a plane-stress case with `closure =
"orthotropic"` (its hopper.xdmf, last step); MATERIAL_TOML its material
file (default cases/materials/flour.toml), from which nu, p = B_E a_rho
and the density floor's stress exp((rho0 - b) / a) are taken. Runs under
ParaView's Python (pvbatch), which reads the XDMF.
"""
import csv
import json
import math
import os
import sys
import tempfile
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import numpy as np  # noqa: E402
import closure_tangent as ct  # noqa: E402

from paraview.simple import SaveData, XDMFReader


def cell_columns(xdmf, grid, columns, out_dir):
    reader = XDMFReader(FileNames=[xdmf])
    reader.UpdatePipelineInformation()
    reader.GridStatus = [grid]
    times = reader.TimestepValues
    reader.UpdatePipeline(times[-1] if hasattr(times, "__len__") and times else 1.0)
    path = os.path.join(out_dir, grid + ".csv")
    SaveData(path, proxy=reader, FieldAssociation="Cell Data", Precision=10)
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return [[float(r[c]) for r in rows] for c in columns]


def main():
    run = sys.argv[1]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    material = (sys.argv[2] if len(sys.argv) > 2
                else os.path.join(root, "cases", "materials", "flour.toml"))
    with open(material, "rb") as f:
        m = tomllib.load(f)
    nu = m["elasticity"]["nu"]
    p = m["modulus"]["b"] * m["density"]["a"]
    s_floor = math.exp((m["density"]["rho0"] - m["density"]["b"]) / m["density"]["a"])
    xdmf = os.path.join(run, "hopper.xdmf")
    with tempfile.TemporaryDirectory() as tmp:
        (Ex,) = cell_columns(xdmf, "Ex", ["Ex"], tmp)
        (Ey,) = cell_columns(xdmf, "Ey", ["Ey"], tmp)
        sxx, syy, txy = cell_columns(xdmf, "stress", ["stress:0", "stress:4", "stress:1"], tmp)
    with open(os.path.join(run, "summary.json")) as f:
        summary = json.load(f)
    closure = summary["filling"]["closure"]
    plane_strain = summary["formulation"] == "plane_strain"
    ln_clamp = math.log(summary["filling"].get("max_anisotropy", math.inf))
    laws = ct.Laws(m)
    counts = {"stable": 0, "unstable": 0, "floored": 0, "tension": 0}
    not_positive = dict.fromkeys(counts, 0)  # D not positive, by category
    tangent_counts = {"sym(D) indefinite": 0, "D not positive": 0, "clamped": 0}
    slopes, hill = [], []
    for ex, ey, a, b, t in zip(Ex, Ey, sxx, syy, txy):
        s_h, s_v = -a, -b
        if s_h <= 0 or s_v <= 0:
            kind = "tension"
        elif min(s_h, s_v) < s_floor:
            kind = "floored"
        else:
            pw = p * (1 - nu * s_v / s_h) / (1 - nu * nu * ey / ex)
            slopes.append(pw)
            kind = "stable" if abs(pw) < 1 else "unstable"
        counts[kind] += 1
        # The consistent tangent of the cell's law at its state.
        sigma = np.array([a, b, t])
        eps = np.linalg.solve(ct.stiffness(ex, ey, nu, plane_strain), sigma)
        clamped = closure == "orthotropic" and abs(math.log(ey / ex)) > ln_clamp - 1e-6
        tangent_counts["clamped"] += clamped
        D, _ = ct.tangent(laws, eps, ex, ey, closure, plane_strain, clamped, math.exp(ln_clamp))
        hill.append(ct.monotonicity(D))
        tangent_counts["sym(D) indefinite"] += hill[-1] < 0
        ev = np.linalg.eigvals(D)
        positive = (np.all(np.abs(ev.imag) <= 1e-9 * np.max(np.abs(ev))) and np.all(ev.real > 0))
        tangent_counts["D not positive"] += not positive
        not_positive[kind] += not positive
    n = len(Ex)
    # (The categories are the published closure's single-cell criterion,
    # p w from its law; for other closures they only locate the cells.)
    print(f"{n} cells (single-cell criterion of the published closure): " + ", ".join(f"{k} {v} ({100 * v / n:.1f} %)" for k, v in counts.items()))
    slopes.sort()
    q = lambda f: slopes[int(f * (len(slopes) - 1))]
    print("p w quantiles (0, 1, 50, 99, 100 %): "
          + ", ".join(f"{q(f):+.3f}" for f in (0, 0.01, 0.5, 0.99, 1)))
    print(f"tangent ({closure}, {'plane strain' if plane_strain else 'plane stress'}): "
          + ", ".join(f"{k} {v} ({100 * v / n:.1f} %)" for k, v in tangent_counts.items()))
    print("D not positive, by the single-cell category: "
          + ", ".join(f"{k} {v}" for k, v in not_positive.items()))
    hill.sort()
    print("lambda_min/lambda_max of sym(D), quantiles (0, 1, 50, 99, 100 %): "
          + ", ".join(f"{hill[int(f * (n - 1))]:+.3f}" for f in (0, 0.01, 0.5, 0.99, 1)))
    ratios = sorted(ey / ex for ex, ey in zip(Ex, Ey))
    print(f"Ey/Ex median {ratios[n // 2]:.3f} (5 %: {ratios[n // 20]:.3f}, "
          f"95 %: {ratios[19 * n // 20]:.3f})")


main()

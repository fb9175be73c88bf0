"""Where a filled state sits against the single-cell stability of the
orthotropic closure (docs/orthotropic_closure.md): per cell K = s_h/s_v,
r = Ey/Ex and the anisotropy slope p w = p (1 - nu/K) / (1 - nu^2 r) (plane
stress), counted as stable (p |w| < 1), unstable, floored (s_h or s_v below
the density floor's stress: no feedback) or in tension.

    xvfb-run -a pvbatch scripts/closure_cells.py RUN_DIR [MATERIAL_TOML]

RUN_DIR is a `hopper run` of a plane-stress case with `closure =
"orthotropic"` (its hopper.xdmf, last step); MATERIAL_TOML its material
file (default cases/materials/flour.toml), from which nu, p = B_E a_rho
and the density floor's stress exp((rho0 - b) / a) are taken. Runs under
ParaView's Python (pvbatch), which reads the XDMF.
"""
import csv
import math
import os
import sys
import tempfile
import tomllib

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
        sxx, syy = cell_columns(xdmf, "stress", ["stress:0", "stress:4"], tmp)
    counts = {"stable": 0, "unstable": 0, "floored": 0, "tension": 0}
    slopes = []
    for ex, ey, a, b in zip(Ex, Ey, sxx, syy):
        s_h, s_v = -a, -b
        if s_h <= 0 or s_v <= 0:
            counts["tension"] += 1
        elif min(s_h, s_v) < s_floor:
            counts["floored"] += 1
        else:
            pw = p * (1 - nu * s_v / s_h) / (1 - nu * nu * ey / ex)
            slopes.append(pw)
            counts["stable" if abs(pw) < 1 else "unstable"] += 1
    n = len(Ex)
    print(f"{n} cells: " + ", ".join(f"{k} {v} ({100 * v / n:.1f} %)" for k, v in counts.items()))
    slopes.sort()
    q = lambda f: slopes[int(f * (len(slopes) - 1))]
    print("p w quantiles (0, 1, 50, 99, 100 %): "
          + ", ".join(f"{q(f):+.3f}" for f in (0, 0.01, 0.5, 0.99, 1)))
    ratios = sorted(ey / ex for ex, ey in zip(Ex, Ey))
    print(f"Ey/Ex median {ratios[n // 2]:.3f} (5 %: {ratios[n // 20]:.3f}, "
          f"95 %: {ratios[19 * n // 20]:.3f})")


main()

#!/usr/bin/env python3
"""Design charts of case 1 (`hopper chart`, issue 13): the collapse analysis
over outlet width x half angle, on the coarse mesh (40/10 mm, P2), the grid
shared out over two ranks.

    python3 bench/chart.py [--hopper build/hopper] [--ranks 2] [--only NAME]

Charts:
  uniform    case 1's bin and flour with a uniform cohesion of 250 Pa (c1 = 0):
             the FE's F = 1 curve against the self-weight arch
             H sigma_c / (rho g), the closed form it is validated against
             (the first round only: F is what is compared, and the rounds of
             small domes in this bin cost minutes a point);
  flow       cases/case1_collapse.toml (the shear tester's intercept fit,
             Jenike's flow consolidation): the FE against Jenike's B_min;
  filling    the same with the source's consolidation (the filling with the
             gate closed);
  flow_static  the flow chart's first round with F by the static limit
             ([opening] search = "static_limit", max_rounds = 1): no Newton
             where the wall's dilatancy does not matter, the second route to
             the flow chart's F = 1 curve.
Each writes bench/results/chart_<name>.{png,json,csv}; the runs stay in
bench/runs/chart (not committed). Run it on a quiet machine: the chart's
seconds are its run time.
"""
import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "chart"
RESULTS = ROOT / "bench" / "results"
COARSE = """
[mesh]
size_bulk = 0.040
size_outlet = 0.010
size_transition = 0.010
"""
ANGLES = "20,30,40,50,60"


def chart(overrides, widths):
    """A chart of cases/case1_collapse.toml with these case-file lines, on the
    coarse mesh, over these outlet widths and the five half angles."""
    case = f'base = "{ROOT}/cases/case1_collapse.toml"\n' + overrides + COARSE
    return dict(case=case, widths=widths, angles=ANGLES)


CHARTS = {
    "uniform": chart(f"""title = "case 1's bin, flour with a uniform cohesion of 250 Pa (first round only)"
material = "{ROOT}/tests/cases/uniform_cohesion_250.toml"
[opening]
consolidation = "filling"
max_rounds = 1
""", "0.04,0.08,0.12,0.16,0.24"),
    "flow": chart("", "0.02,0.04,0.08,0.12,0.16"),
    "flow_static": chart("""title = "case 1, flow consolidation, the first round by the static limit"
[opening]
search = "static_limit"
max_rounds = 1
""", "0.02,0.04,0.08,0.12,0.16"),
    "filling": chart("""title = "case 1 in plane strain, Mohr-Coulomb, collapse analysis (filling consolidation)"
[opening]
consolidation = "filling"
""", "0.08,0.16,0.24,0.32,0.40"),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--only", choices=sorted(CHARTS))
    args = ap.parse_args()
    RUNS.mkdir(parents=True, exist_ok=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    for name, spec in CHARTS.items():
        if args.only and name != args.only:
            continue
        case = RUNS / f"{name}.toml"
        case.write_text(spec["case"])
        out = RUNS / name
        # paths relative to the repository, so that the committed chart.json
        # names no machine's directories
        cmd = ["mpirun", "--allow-run-as-root", "-n", str(args.ranks), args.hopper, "chart",
               str(case.relative_to(ROOT)), "--out", str(out.relative_to(ROOT)),
               "--widths", spec["widths"], "--half-angles", spec["angles"]]
        print(" ".join(cmd), flush=True)
        subprocess.run(cmd, check=True, env=env, cwd=ROOT)
        for ext in ("png", "json", "csv"):
            shutil.copy(out / f"chart.{ext}", RESULTS / f"chart_{name}.{ext}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

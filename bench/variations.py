#!/usr/bin/env python3
"""The shipped variations of case 1 under three answers (issue 13): the
source's brittle removal cascade (the shipped cases/case1_*.toml, elastic,
plane stress), the collapse analysis (plane strain, Mohr-Coulomb, P2, the
shear tester's intercept fit, on the coarse 40/10 mm mesh) with the flow
consolidation and with the filling consolidation, and Jenike.

    python3 bench/variations.py [--hopper build/hopper] [--jobs 2] [--report-only]

The collapse runs overlay each variation's one change on
cases/case1_collapse.toml. "strong" there is the intercept fit x 2 (c0, c1
and the modulus doubled, cases/materials/flour_intercept_strong.toml): the
brittle "strong" doubles the published fit through the origin, which P2
does not fill (docs/known_limits.md 8b). "through origin" is the published
fit itself. Writes bench/results/variations.md and .csv.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNS = ROOT / "bench" / "runs" / "variations"
RESULTS = ROOT / "bench" / "results"
COARSE = "[mesh]\nsize_bulk = 0.040\nsize_outlet = 0.010\nsize_transition = 0.010\n"

# name -> (brittle case file, the change overlaid on case1_collapse.toml)
VARIATIONS = {
    "case 1": ("case1", ""),
    "phi_w 20": ("case1_phiw20", "[walls]\nfriction_angle = 20.0\n"),
    "strong (x2)": ("case1_strong", 'material = "{root}/cases/materials/flour_intercept_strong.toml"\n'),
    "through origin": ("case1", 'material = "{root}/cases/materials/flour.toml"\n'),
    "outlet 40 mm": ("case1_outlet40", "[geometry]\noutlet_width = 0.040\n"),
    "outlet 160 mm": ("case1_outlet160", "[geometry]\noutlet_width = 0.160\n"),
    "half angle 30": ("case1_alpha30", "[geometry]\nheight_converging = 0.40703\n"),
    "half angle 60": ("case1_alpha60", "[geometry]\nheight_converging = 0.13568\n"),
}


REPORT_ONLY = False


def run(hopper, case, out):
    """Run a case (or, with --report-only, read its earlier summary)."""
    if REPORT_ONLY:
        f = out / "summary.json"
        return (json.loads(f.read_text()), None) if f.exists() else (None, "not run")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([hopper, "run", str(case), "--out", str(out)], env=env,
                       capture_output=True, text=True)
    (out.parent / (out.name + ".log")).write_text(p.stdout + p.stderr)
    if p.returncode != 0:
        return None, (p.stderr.strip().splitlines() or ["exit %d" % p.returncode])[-1]
    return json.loads((out / "summary.json").read_text()), None


def tag_of(name, model):
    return name.replace(" ", "_").replace("(", "").replace(")", "") + "_" + model


def collapse_job(hopper, name, consolidation):
    _, change = VARIATIONS[name]
    tag = tag_of(name, consolidation)
    case = RUNS / f"{tag}.toml"
    body = change.format(root=ROOT)
    # keys before the first table belong at the top
    top, tables = (body, "") if not body.startswith("[") else ("", body)
    if not REPORT_ONLY:
        case.write_text(f'base = "{ROOT}/cases/case1_collapse.toml"\n{top}'
                        f'[opening]\nconsolidation = "{consolidation}"\n{COARSE}{tables}')
    s, err = run(hopper, case, RUNS / tag)
    row = {"variation": name, "model": f"collapse, {consolidation}"}
    if s is None:
        row.update(outcome="run failed", why=err)
        return row
    c = s["opening"]["collapse"]
    first = c["first_round"]
    F = first["factor_of_safety"]
    jenike = s["analytic"]["jenike"]["with_intercept"]
    row.update(outcome=s["verdict"]["outcome"],
               F="not determined" if F is None
               else (">= " if first["lower_bound"] else "") + f"{F:.3f}",
               rounds=c["rounds"]["analysed"],
               pattern=s["verdict"].get("evidence", {}).get("pattern", ""),
               jenike=(f"{jenike['verdict_for_this_outlet']} (B_min "
                       f"{1e3 * jenike['B_min']:.0f} mm)" if jenike.get("B_min")
                       else jenike["verdict_for_this_outlet"]) if consolidation == "flow" else "",
               jenike_pattern=s["analytic"].get("flow_pattern", ""),
               seconds=f"{s['seconds']:.1f}", why=s["verdict"]["why"])
    return row


def brittle_job(hopper, name):
    case_name, _ = VARIATIONS[name]
    s, err = run(hopper, ROOT / "cases" / f"{case_name}.toml", RUNS / tag_of(name, "brittle"))
    row = {"variation": name, "model": "brittle (source)"}
    if s is None:
        row.update(outcome="run failed", why=err)
        return row
    j = s["analytic"]["jenike"]
    row.update(outcome=s["verdict"]["outcome"],
               F="", rounds="",
               pattern=f"{100 * s['verdict']['evidence']['fallen_fraction']:.1f} % fell",
               jenike=f"{j['with_intercept']['verdict_for_this_outlet']} (intercept) / "
                      f"{j['through_origin']['verdict_for_this_outlet']} (origin)",
               jenike_pattern=s["analytic"].get("flow_pattern", ""),
               seconds=f"{s['seconds']:.1f}", why=s["verdict"]["why"])
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hopper", default=str(ROOT / "build" / "hopper"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--report-only", action="store_true",
                    help="rebuild the tables from bench/runs/variations")
    args = ap.parse_args()
    global REPORT_ONLY
    REPORT_ONLY = args.report_only
    RUNS.mkdir(parents=True, exist_ok=True)
    jobs = []
    with ThreadPoolExecutor(args.jobs) as pool:
        for name in VARIATIONS:
            jobs.append(pool.submit(collapse_job, args.hopper, name, "flow"))
            jobs.append(pool.submit(collapse_job, args.hopper, name, "filling"))
            if name != "through origin":  # the brittle "case 1" already is
                jobs.append(pool.submit(brittle_job, args.hopper, name))
        rows = [j.result() for j in jobs]
    keys = ["variation", "model", "outcome", "F", "rounds", "pattern", "jenike", "jenike_pattern",
            "seconds", "why"]
    with open(RESULTS / "variations.csv", "w", newline="") as f:
        w = csv.DictWriter(f, keys, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    lines = ["# Case 1's variations: brittle cascade, collapse analysis, Jenike",
             "",
             "Written by `python3 bench/variations.py`. Collapse: plane strain, P2, 40/10 mm mesh, "
             "intercept fit (c = 32.5 + 0.1669 s1), psi = phi in the search. Brittle: the shipped "
             "cases (plane stress, elastic, the source's cascade). Jenike: plane flow, the shear "
             "tester's flow function (intercept fit), flow consolidation by assumption (so quoted "
             "beside the flow rows only); his flow pattern from the mass-flow boundary. F: the "
             "first round's (the powder over the outlet as filled; >= where only the verdict is "
             "proven); the verdict follows the last round; the mechanism is the last round's. "
             "Newton's cap per collapse step: the cases' `[opening] newton_max_iterations` "
             "(150, no retry of stalled steps, since the table of 2026-12-16; it was 40).",
             "",
             "| variation | model | verdict | F (first round) | rounds | mechanism / fallen | Jenike | "
             "Jenike's pattern | s |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variation']} | {r['model']} | {r['outcome']} | {r.get('F', '')} | "
                     f"{r.get('rounds', '')} | {r.get('pattern', '')} | {r.get('jenike', '')} | "
                     f"{r.get('jenike_pattern', '')} | {r.get('seconds', '')} |")
        if r["outcome"] == "run failed":
            lines[-1] += f" <!-- {r.get('why', '')} -->"
    lines += ["",
              "Jenike's column is his criterion with the material's shear-tester table. The strong "
              "variants do not double that table, so their Jenike entry is the plain flour's. With "
              "the flow function doubled (sigma_c = 1.072 s1 + 360 Pa, slope above 1/ff = 0.806) "
              "Jenike says arching at any outlet. Past the mass-flow boundary (phi_w 20, half angle "
              "60) his arching criterion assumes a mass flow that does not happen, and is quoted "
              "only as a reference."]
    (RESULTS / "variations.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""The quick case (cases/case1_collapse_quick.toml: one filling layer, F by
the static limit alone) against the same static search after the ten
layers of cases/case1_collapse.toml, both on the 40/10 mm mesh: the one
layer must leave the verdict and F where the ten put them (the
associated wall's F to 1 %, measured 0.3 % on this mesh and on 20/5 mm;
the non-dilating wall's to 1.5 %, measured 0.5 %, as it is a fixed point
to 0.5 %), or the case's claim that the static limit needs of the fill
only its density is wrong. The ten layers'
F must lie in their bracket [adhesion alone, associated friction], and the
quick case's F must be the one it reports. With filling consolidation,
whose mechanism slides along the wall, the wall's fixed point must lie
well below the associated wall's (4.2 % measured) and must not be taken
for F: the static search reports the bracket there. At a 40 mm outlet the
Newton search stops more than 3 % below the static limit (5.1 % measured:
a stall its criterion takes for a mechanism, F 0.972 < 1), and the static
limit must overrule it: F and the verdict the static limit's (1.025,
arching), the search's bracket kept beside them.
`hopper critical-outlet` on the quick case must bracket F(B) = 1 in at
most 8 trials, at a width within [0.5, 2] of Jenike's self-weight arch
over the outlet (the issue's criterion; measured 0.98 on this mesh, 0.93
on 20/5 mm).

    /usr/bin/python3 tests/quick_collapse_case.py --hopper build/hopper --runs DIR
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
M1 = "[mesh]\nsize_bulk = 0.04\nsize_outlet = 0.01\nsize_transition = 0.01\n[output]\nplots = false\n"


def run(hopper, runs, name, toml_text):
    toml = runs / f"{name}.toml"
    toml.write_text(toml_text)
    out = runs / name
    p = subprocess.run([hopper, "run", str(toml), "--out", str(out)], capture_output=True,
                       text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    if p.returncode != 0:
        sys.exit(f"quick_collapse_case.py: {toml}: hopper failed: {p.stderr.strip()[-400:]}")
    return json.loads((out / "summary.json").read_text())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hopper", required=True)
    ap.add_argument("--runs", required=True)
    args = ap.parse_args()
    runs = Path(args.runs)
    runs.mkdir(parents=True, exist_ok=True)
    quick = run(args.hopper, runs, "quick",
                f'base = "{ROOT / "cases" / "case1_collapse_quick.toml"}"\n' + M1)
    ten = run(args.hopper, runs, "ten_layers",
              f'base = "{ROOT / "cases" / "case1_collapse.toml"}"\n'
              '[opening]\nmax_rounds = 1\nsearch = "static_limit"\n' + M1)
    failures = []
    if len(quick["steps"]) != 1 or len(ten["steps"]) != 10:
        failures.append(f"layers: {len(quick['steps'])} and {len(ten['steps'])}, not 1 and 10")
    q, t = quick["opening"]["collapse"]["static_limit"], ten["opening"]["collapse"]["static_limit"]
    if not (q["computed"] and t["computed"]):
        failures.append(f"static limit not computed: {q.get('note')} / {t.get('note')}")
    else:
        for key in ("factor_of_safety", "factor_of_safety_non_dilating_wall"):
            if q.get(key) is None or t.get(key) is None:
                failures.append(f"{key} missing: {q.get(key)} / {t.get(key)}")
                continue
            ratio = q[key] / t[key]
            print(f"{key}: one layer {q[key]:.4f}, ten {t[key]:.4f} (ratio {ratio:.4f})")
            # The wall's F is a fixed point to its tolerance, 0.5 %, on each side.
            if abs(ratio - 1) > (0.01 if key == "factor_of_safety" else 0.015):
                failures.append(f"{key}: {q[key]:.4f} against {t[key]:.4f}")
        F, lo, hi = (t.get("factor_of_safety_non_dilating_wall"), t.get("factor_of_safety_lower"),
                     t.get("factor_of_safety"))
        if None in (F, lo, hi) or not lo <= F <= hi:
            failures.append(f"ten layers: F {F} not in the bracket [{lo}, {hi}]")
        reported = quick["opening"]["collapse"]["factor_of_safety"]
        if reported is None or q.get("factor_of_safety_non_dilating_wall") is None \
                or abs(reported - q["factor_of_safety_non_dilating_wall"]) > 1e-9:
            failures.append(f"the quick case reports F = {reported}, not the wall's "
                            f"{q.get('factor_of_safety_non_dilating_wall')}")
        fill = run(args.hopper, runs, "filling_consolidation",
                   f'base = "{ROOT / "cases" / "case1_collapse.toml"}"\n'
                   '[opening]\nmax_rounds = 1\nsearch = "static_limit"\n'
                   'consolidation = "filling"\n' + M1)
        f = fill["opening"]["collapse"]
        lo, hi, Fw = (f["static_limit"].get("factor_of_safety_lower"),
                      f["static_limit"].get("factor_of_safety"),
                      f["static_limit"].get("factor_of_safety_non_dilating_wall"))
        print(f"filling consolidation: bracket [{lo}, {hi}], the wall's fixed point {Fw}, "
              f"reported {f['bracket']}")
        if None in (lo, hi, Fw) or not lo <= Fw <= 0.98 * hi:
            failures.append(f"filling consolidation: the wall's F {Fw} not inside "
                            f"[{lo}, 0.98 x {hi}]")
        elif f["bracket"] != [lo, hi]:
            failures.append(f"filling consolidation: reported {f['bracket']}, not the bracket "
                            f"[{lo}, {hi}]")
        narrow = run(args.hopper, runs, "narrow_newton",
                     f'base = "{ROOT / "cases" / "case1_collapse.toml"}"\n'
                     '[geometry]\noutlet_width = 0.040\n[opening]\nmax_rounds = 1\n' + M1)
        n = narrow["opening"]["collapse"]
        short, own = n.get("search_short_of_static_limit"), \
            n["static_limit"].get("factor_of_safety_non_dilating_wall")
        newton_F = sum(n["search_bracket"]) / 2
        print(f"40 mm: the Newton search's F {newton_F:.4f}, short of the static limit's {own} "
              f"by {short}; reported F {n['factor_of_safety']}, {narrow['verdict']['outcome']}")
        if short is None or not 0.03 < short < 0.1:
            failures.append(f"40 mm: the Newton search's shortfall {short}, not in (3 %, 10 %)")
        elif not n.get("overruled_by_static_limit") or n["factor_of_safety"] != own:
            failures.append(f"40 mm: F {n['factor_of_safety']} is not the static limit's {own} "
                            f"(overruled: {n.get('overruled_by_static_limit')})")
        elif not (newton_F < 1 <= own and n["stands"]
                  and narrow["verdict"]["outcome"] == "arching"):
            failures.append(f"40 mm: the search's F {newton_F:.4f} and the static limit's {own} "
                            f"are not on two sides of 1, or the verdict "
                            f"{narrow['verdict']['outcome']} is not the static limit's")
    crit = runs / "critical_outlet"
    p = subprocess.run([args.hopper, "critical-outlet", str(runs / "quick.toml"), "--out", str(crit),
                        "--min", "0.0245", "--max", "0.126"], capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if p.returncode != 0:
        failures.append(f"critical-outlet on the quick case failed: {p.stderr.strip()[-300:]}")
    else:
        r = json.loads((crit / "critical_outlet.json").read_text())
        Bc = r.get("critical_width")
        near = min(r["trials"], key=lambda t: abs(t["outlet_width"] - (Bc or 0)))
        ratio = Bc / near["arch_theory"]["B_arch"] if Bc else None
        print(f"critical-outlet: B_crit {Bc}, {len(r['trials'])} trials, "
              f"B_crit / B_arch {ratio}")
        if not all(t.get("factor_of_safety_by_static_limit") for t in r["trials"]):
            failures.append("critical-outlet on the quick case: a trial's F not marked as the "
                            "static limit's")
        if not r.get("bracketed") or len(r["trials"]) > 8 or not 0.5 <= ratio <= 2:
            failures.append(f"critical-outlet on the quick case: bracketed {r.get('bracketed')}, "
                            f"{len(r['trials'])} trials, B_crit / B_arch {ratio}")
    vq, vt = quick["verdict"]["outcome"], ten["verdict"]["outcome"]
    print(f"verdict: {vq} / {vt}")
    if vq != vt:
        failures.append(f"verdict {vq} against {vt}")
    if failures:
        sys.exit("quick_collapse_case.py: " + "; ".join(failures))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The design chart of `hopper chart`: outlet width against half angle, the
collapse analysis's verdict at every grid point (marker) with its factor of
safety (its first round's: the powder over the outlet as filled), contours
of F and the FE's F = 1 curve, over Jenike's mass-flow
boundary (plane flow) and his minimum outlet width B_min. Reads chart.json
and writes chart.png in the same directory.

    python3 scripts/plot_chart.py results/chart
"""
import json
import math
import statistics
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.tri as mtri

STYLE = {  # outcome -> (marker, colour, legend)
    "arching": ("s", "tab:blue", "FE: arching (F >= 1, or an arch after domes fell)"),
    "rat-holing": ("D", "tab:purple", "FE: rat-holing (a channel empties, the rest stands)"),
    "flow": ("o", "tab:orange", "FE: flows (domes collapse; the rounds ran out or what follows "
                                "is not determined)"),
    "mass flow": ("^", "tab:green", "FE: mass flow"),
    "funnel flow": ("v", "tab:red", "FE: funnel flow"),
    "undetermined": ("x", "0.4", "FE: not determined"),
    "failed": ("X", "k", "FE: run failed"),
}


def column_value(points, angle, key):
    """The median of a per-point value over a column (None if nowhere)."""
    vals = [p[key] for p in points if p["half_angle_deg"] == angle and p.get(key) is not None]
    return statistics.median(vals) if vals else None


def main(chart_dir):
    d = Path(chart_dir)
    chart = json.loads((d / "chart.json").read_text())
    points = chart["points"]
    angles = chart["half_angles_deg"]
    fig, ax = plt.subplots(figsize=(8, 7.5))

    # Jenike: the mass-flow boundary of plane flow, and B_min per half angle.
    limits = [p["mass_flow_limit_deg"] for p in points if p.get("mass_flow_limit_deg")]
    if limits:
        lim = statistics.median(limits)
        ax.axvspan(lim, max(angles[-1], lim) + 5, color="0.92", zorder=0)
        ax.axvline(lim, color="0.5", ls="--", lw=1)
        ax.text(lim + 0.5, 0.98, f"Jenike: funnel flow\nbeyond {lim:.1f} deg", va="top",
                transform=ax.get_xaxis_transform(), fontsize=8, color="0.35")
    for key, label, ls in (("jenike_B_min_model_law", "Jenike B_min (the model's strength law)", "-"),
                           ("B_arch", "self-weight arch H sigma_c/(rho g), filled state", ":")):
        xs, ys = [], []
        for a in angles:
            v = column_value(points, a, key)
            if v is not None and (key != "jenike_B_min_model_law" or not limits or a < lim):
                xs.append(a)
                ys.append(1e3 * v)
        if xs:
            ax.plot(xs, ys, ls, color="0.2", lw=1.2, label=label)
    xs, ys = [], []
    for a in angles:
        fits = [p.get("jenike_B_min", {}).get("with_intercept") for p in points
                if p["half_angle_deg"] == a]
        fits = [f for f in fits if f is not None]
        if fits and (not limits or a < lim):
            xs.append(a)
            ys.append(1e3 * statistics.median(fits))
    if xs:
        ax.plot(xs, ys, "-.", color="0.45", lw=1.2,
                label="Jenike B_min (shear-tester flow function, intercept fit)")

    # The FE: F contours over the points with an F, and the F = 1 crossings.
    known = [p for p in points if p.get("factor_of_safety") is not None]
    if len(known) >= 3 and len({p["half_angle_deg"] for p in known}) >= 2 \
            and len({p["outlet_width"] for p in known}) >= 2:
        try:
            tri = mtri.Triangulation([p["half_angle_deg"] for p in known],
                                     [1e3 * p["outlet_width"] for p in known])
            F = [p["factor_of_safety"] for p in known]
            levels = sorted({0.5, 0.75, 1.25, 1.5, 2.0, 3.0})
            cs = ax.tricontour(tri, F, levels=levels, colors="tab:blue", linewidths=0.6,
                               alpha=0.6)
            ax.clabel(cs, fmt="F %.3g", fontsize=7)
        except (ValueError, RuntimeError):
            pass  # collinear points: no contours, the markers remain
    cx, cy = [], []
    for col in chart["critical_width"]:
        for c in col["crossings"]:
            cx.append(col["half_angle_deg"])
            cy.append(1e3 * c["critical_width"])
    if cx:
        ax.plot(cx, cy, "-", color="tab:blue", lw=2.5, label="FE: F = 1 (critical outlet width)")

    seen = set()
    for p in points:
        m, colour, label = STYLE.get(p["outcome"], STYLE["undetermined"])
        ax.plot(p["half_angle_deg"], 1e3 * p["outlet_width"], m, color=colour,
                ms=5 if p.get("confirmation") else 8, mfc="none" if p.get("confirmation") else colour,
                label=None if p["outcome"] in seen else label)
        seen.add(p["outcome"])
        F = p.get("factor_of_safety")
        if F is not None:
            txt = (">=" if p.get("factor_of_safety_is_lower_bound") else "") + f"{F:.2f}"
            if f"{F:.2f}" == "1.00":
                # At the margin two digits hide the answer: the bracket
                # (equilibrium at its lower end) where it straddles 1, else
                # three digits.
                lo, hi = p.get("factor_of_safety_bracket") or (None, None)
                txt = (f"{lo:.3f}-{hi:.3f}" if lo is not None and lo < 1 <= hi
                       else txt[:-4] + f"{F:.3f}")
            if p.get("factor_of_safety_by_static_limit"):
                txt += "*"
            ax.annotate(txt, (p["half_angle_deg"], 1e3 * p["outlet_width"]),
                        xytext=(5, -9) if p.get("confirmation") else (5, 3),
                        textcoords="offset points", fontsize=7)

    ax.set_xlabel("half angle of the converging section alpha (deg)")
    ax.set_ylabel("outlet width B (mm)")
    ax.set_xlim(min(angles) - 3, max(angles) + 5)
    ax.set_ylim(0, 1.1e3 * max(p["outlet_width"] for p in points))
    ax.set_title(f"{chart.get('title', '')}\ndesign chart: wall friction "
                 f"{chart['wall_friction_angle_deg']:g} deg, consolidation "
                 f"\"{chart['consolidation']}\", {len(points)} runs, {chart['seconds']:.0f} s on "
                 f"{chart['mpi_ranks']} rank(s)\nlabels: F (>= a lower bound; lo-hi: the bracket "
                 "where it straddles 1"
                 + ("; *: the static limit's" if any(p.get("factor_of_safety_by_static_limit")
                                                     for p in points) else "")
                 + ")", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2,
              framealpha=0.9)
    fig.tight_layout()
    fig.savefig(d / "chart.png", dpi=130)


if __name__ == "__main__":
    main(sys.argv[1])

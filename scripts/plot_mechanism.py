#!/usr/bin/env python3
"""The collapse mechanism of a collapse analysis ([opening] model =
"collapse"): the displacement increment of the last step beyond collapse,
cell by cell relative to its largest value, the region that moves (at
least 10 % of it), and the verdict with F in the title. Reads final_state.csv
and summary.json of a `hopper run` results directory and writes
mechanism.png.

    python3 scripts/plot_mechanism.py results/case1_collapse
"""
import json
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import PolyCollection
from matplotlib.colors import LogNorm

from final_state_cells import read_cells


def main(run_dir):
    run = Path(run_dir)
    summary = json.loads((run / "summary.json").read_text())
    tris, rows, fields = read_cells(run)
    if "mechanism" not in fields:
        return
    mag = [float(r["mechanism"]) for r in rows]
    active = [r["fallen"] == "0" for r in rows]
    collapse = summary["opening"]["collapse"]
    mech = collapse.get("mechanism", {})
    threshold = mech.get("moving_threshold", 0.1)
    fig, axes = plt.subplots(1, 2, figsize=(8, 9))
    norm = LogNorm(vmin=1e-3, vmax=1.0)
    shown = [t for t, a in zip(tris, active) if a]
    pc = PolyCollection(shown, array=[max(m, 1e-3) for m, a in zip(mag, active) if a],
                        cmap="viridis", norm=norm, edgecolors="none")
    axes[0].add_collection(pc)
    fig.colorbar(pc, ax=axes[0], shrink=0.6, label="|increment| / max (cell mean)")
    axes[0].set_title("the collapse mechanism", fontsize=9)
    # Zoom on the converging section, the moving cells outlined.
    ys = [y for t in shown for _, y in t]
    top = min(max(ys), max(2.5 * mech.get("height", 0), 0.3))
    pc2 = PolyCollection(shown, array=[max(m, 1e-3) for m, a in zip(mag, active) if a],
                         cmap="viridis", norm=norm, edgecolors="none")
    axes[1].add_collection(pc2)
    moving = [t for t, m, a in zip(tris, mag, active) if a and m >= threshold]
    axes[1].add_collection(PolyCollection(moving, facecolors="none", edgecolors="#d62728",
                                          linewidths=0.4))
    axes[1].set_title(f"near the outlet; red: moving (>= {100 * threshold:.0f} % of max)\n"
                      f"pattern: {mech.get('pattern', '')}", fontsize=9)
    for ax in axes:
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[1].set_ylim(min(ys), top)
    axes[0].set_ylabel("y (m)")
    verdict = summary.get("verdict", {}).get("outcome", "?")
    first = collapse.get("first_round", {})
    F = first.get("factor_of_safety", collapse.get("factor_of_safety"))
    F_text = ("F not determined" if F is None
              else f"F {'>=' if first.get('lower_bound') else '='} {F:.3f}")
    rounds = collapse.get("rounds", {}).get("analysed", 1)
    what = (f"verdict: {verdict}; {F_text}" if rounds == 1 else
            f"verdict: {verdict} after {rounds} rounds; first round {F_text}\n"
            f"shown: the last round's mechanism, the fallen powder left out")
    fig.suptitle(f"{summary.get('title', '')}\n{what}", fontsize=10)
    fig.tight_layout()
    fig.savefig(run / "mechanism.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

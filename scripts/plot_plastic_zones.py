#!/usr/bin/env python3
"""The plastic zones at the end of an elastoplastic filling ([model] material
= "mohr_coulomb"): the equivalent plastic strain cell by cell, and the cells
that yielded in the last layer. Reads final_state.csv of a `hopper run`
results directory and writes plastic_zones.png (nothing for an elastic run).

    python3 scripts/plot_plastic_zones.py results/case1_plastic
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
    if "plastic_strain" not in fields:
        return
    strain = [float(r["plastic_strain"]) for r in rows]
    yielding = [float(r["yielding"]) for r in rows]
    p = summary.get("end_of_filling", {}).get("plasticity", {})
    collapse = summary.get("opening", {}).get("collapse")
    fig, axes = plt.subplots(1, 2, figsize=(8, 9))
    positive = [e for e in strain if e > 0]
    vmax = max(positive) if positive else 1.0
    norm = LogNorm(vmin=max(vmax * 1e-4, 1e-12), vmax=vmax)
    pc = PolyCollection(tris, array=[max(e, norm.vmin) for e in strain], cmap="magma_r",
                        norm=norm, edgecolors="none")
    axes[0].add_collection(pc)
    fig.colorbar(pc, ax=axes[0], shrink=0.6, label="equivalent plastic strain (accumulated)")
    colours = ["#d62728" if y > 0.5 else "#dddddd" for y in yielding]
    axes[1].add_collection(PolyCollection(tris, facecolors=colours, edgecolors="none"))
    axes[1].set_title("red: yielding at the last equilibrium" if collapse
                      else "red: yielding in the last layer", fontsize=9)
    for ax in axes:
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    if collapse:  # the state left by the collapse analysis: its last equilibrium
        F = collapse.get("factor_of_safety")
        what = (f"gate open, strength / {collapse['bracket'][0]:.3f} (the last equilibrium); "
                + (f"F = {F:.3f}" if F is not None else "F not determined"))
    else:
        what = (f"filled: yielded {100 * p.get('yielded_fraction', 0):.1f} % of the material "
                f"points; largest yield excess {p.get('max_yield_excess', float('nan')):.1e}")
    fig.suptitle(f"{summary.get('title', '')}\n{what}", fontsize=10)
    fig.tight_layout()
    fig.savefig(run / "plastic_zones.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

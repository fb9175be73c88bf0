#!/usr/bin/env python3
"""Density and cohesion at the end of filling, cell by cell: how the powder
compacted and how strong it became. Reads final_state.csv of a `hopper run`
results directory and writes filled_state.png.

    python3 scripts/plot_filled_state.py results/case1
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
    title = json.loads((run / "summary.json").read_text()).get("title", "")
    tris, rows, _ = read_cells(run)
    rho = [float(r["rho"]) for r in rows]
    coh = [max(float(r["cohesion"]), 1e-3) for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(8, 9))
    for ax, values, label, norm in ((axes[0], rho, "bulk density (kg/m3)", None),
                                    (axes[1], coh, "cohesion c = c0 + c1 s1_hist (Pa)",
                                     LogNorm(vmin=max(min(coh), 1.0), vmax=max(coh)))):
        pc = PolyCollection(tris, array=values, cmap="viridis", norm=norm, edgecolors="none")
        ax.add_collection(pc)
        ax.autoscale_view()
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        fig.colorbar(pc, ax=ax, shrink=0.6, label=label)
    axes[0].set_ylabel("y (m)")
    fig.suptitle(f"{title}\nend of filling (the corner maxima are the transition singularity)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(run / "filled_state.png", dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

#!/usr/bin/env python3
"""The hopper after the outlet opened: fallen cells and the failure
indicator of the cells that stayed, with the verdict in the title. Reads a
results directory of `hopper run` (final_state.csv, summary.json) and writes
final_state.png.

    python3 scripts/plot_final_state.py results/case1
"""
import json
import sys
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import PolyCollection
from matplotlib.colors import TwoSlopeNorm

from final_state_cells import read_cells


def main(run_dir):
    run = Path(run_dir)
    summary = json.loads((run / "summary.json").read_text())
    fallen, stayed, F = [], [], []
    for tri, r in zip(*read_cells(run)[:2]):
        if r["fallen"] == "1":
            fallen.append(tri)
        else:
            stayed.append(tri)
            F.append(float(r["failure_indicator"]))
    fig, ax = plt.subplots(figsize=(5, 9))
    if stayed:
        lim = max(1.0, max(abs(v) for v in F))
        pc = PolyCollection(stayed, array=F, cmap="RdBu_r",
                            norm=TwoSlopeNorm(vcenter=0.0, vmin=-lim, vmax=max(lim * 1e-3, max(F))),
                            edgecolors="none")
        ax.add_collection(pc)
        fig.colorbar(pc, ax=ax, shrink=0.6,
                     label="failure indicator F = R_g - R_F (Pa), fails at F >= 0")
    if fallen:
        ax.add_collection(PolyCollection(fallen, facecolors="gold", edgecolors="none",
                                         label="fallen"))
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    v = summary.get("verdict", {})
    e = v.get("evidence", {})
    ax.set_title("%s\nverdict: %s (fallen %.1f %% in gold, void up to %.2f m)"
                 % (summary.get("title", ""), v.get("outcome", "?"),
                    100 * e.get("fallen_fraction", 0), e.get("void_top_m", 0)), fontsize=9)
    fig.tight_layout()
    fig.savefig(run / "final_state.png", dpi=110)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

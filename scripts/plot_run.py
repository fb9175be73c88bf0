#!/usr/bin/env python3
"""All pictures of a `hopper run` results directory in one Python process
(matplotlib is imported once): wall_pressure.png, and after an opening
final_state.png and filled_state.png; after an elastoplastic filling
filled_state.png and plastic_zones.png, and after its collapse analysis
mechanism.png.

    python3 scripts/plot_run.py results/case1
"""
import sys
from pathlib import Path

import json

import plot_filled_state
import plot_final_state
import plot_mechanism
import plot_plastic_zones
import plot_wall_profile


def main(run_dir):
    run = Path(run_dir)
    plot_wall_profile.main(run)
    if (run / "final_state.csv").exists():
        summary = json.loads((run / "summary.json").read_text())
        collapse = summary.get("opening", {}).get("model") == "collapse"
        if "verdict" in summary and not collapse:
            plot_final_state.main(run)  # the cascade's fallen region and verdict
        plot_filled_state.main(run)
        plot_plastic_zones.main(run)
        if collapse:
            plot_mechanism.main(run)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])

"""The cells of final_state.csv (written by `hopper run`): each row's
triangle and its fields, for the pictures of plot_final_state.py,
plot_filled_state.py and plot_plastic_zones.py."""
import csv
from pathlib import Path


def read_cells(run_dir):
    """(triangles, rows, field names): triangles as three (x, y) vertices,
    rows as the CSV's dicts, in the file's order."""
    tris, rows = [], []
    with open(Path(run_dir) / "final_state.csv") as f:
        reader = csv.DictReader(f)
        for r in reader:
            tris.append([(float(r["x0"]), float(r["y0"])), (float(r["x1"]), float(r["y1"])),
                         (float(r["x2"]), float(r["y2"]))])
            rows.append(r)
        return tris, rows, reader.fieldnames or []

#!/usr/bin/python3
"""Angle of attack against time per probe (report Figures 5-13) from a spinaxis solution folder.

Usage: /usr/bin/python3 tools/plot_gyro.py SOLUTION_DIR
Reads SOLUTION_DIR/angles.csv (columns t, aoa_axis_deg, aoa_<probe>_deg ...) and writes
SOLUTION_DIR/aoa_<probe>.png for the axis and for every probe (matplotlib, Agg backend).
Exit code 1 with a message when the folder or angles.csv is missing or unreadable.
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv):
    if len(argv) != 2:
        print("usage: plot_gyro.py SOLUTION_DIR", file=sys.stderr)
        return 2
    folder = argv[1]
    path = os.path.join(folder, "angles.csv")
    if not os.path.isfile(path):
        print(f"{path}: no angles.csv (run spinaxis gyro ... --out {folder} first)", file=sys.stderr)
        return 1
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2 or rows[0][0] != "t":
        print(f"{path}: expected a header starting with t and at least one row", file=sys.stderr)
        return 1
    header = rows[0]
    t = [float(r[0]) for r in rows[1:]]
    written = []
    for k, name in enumerate(header):
        if not (name.startswith("aoa_") and name.endswith("_deg")):
            continue
        probe = name[len("aoa_"):-len("_deg")]
        y = [float(r[k]) if r[k] != "" else float("nan") for r in rows[1:]]
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(t, y, lw=0.6)
        ax.set_xlabel("time after launch [s]")
        ax.set_ylabel("angle of attack [deg]")
        ax.set_title(f"angle of attack of the {'rocket axis' if probe == 'axis' else 'probe ' + probe}")
        ax.grid(True, alpha=0.3)
        out = os.path.join(folder, f"aoa_{probe}.png")
        fig.tight_layout()
        fig.savefig(out, dpi=110)
        plt.close(fig)
        written.append(out)
    print("wrote " + ", ".join(written))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

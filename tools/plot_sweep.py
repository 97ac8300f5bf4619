#!/usr/bin/python3
"""Plots of a `spinaxis sweep` output folder (docs/sweep.md).

Usage: /usr/bin/python3 tools/plot_sweep.py DIR [--factor KEY] [--out PNG]

Reads DIR/summary.csv (and DIR/trials.csv for the per-trial points) and writes one PNG (default
DIR/sweep.png) with two panels against the factor KEY (default: the first factor column):
  1. axis error [deg] per method: RMS over trials (solid, markers), each trial's RMS (dots), and the
     mean predicted sigma_axis (dashed, same colour): the Monte Carlo error beside the linearised one;
  2. coverage: fraction of epochs inside the 1-sigma (chi2 < 2.279, ideal 0.683) and 95% (chi2 < 5.991,
     ideal 0.95) ellipses, per method.
With more than one factor, one line per combination of the other factors. Needs Debian's
python3-matplotlib (Agg backend); without it the script says so and exits 0, writing nothing.
"""
import argparse
import csv
import math
import os
import sys

FIXED_SUMMARY = {"cell", "method", "trials", "failures", "axis_rms_deg", "axis_p95_deg",
                 "lunar_pitch_rms_deg", "sigma_mean_deg", "cover_68", "cover_95",
                 "error_over_sigma", "solve_s_mean"}


def number(text):
    try:
        v = float(text)
    except ValueError:
        return math.nan
    return v


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", help="sweep output folder (summary.csv, trials.csv)")
    parser.add_argument("--factor", help="factor column for the x axis (default: the first)")
    parser.add_argument("--out", help="PNG to write (default: DIR/sweep.png)")
    args = parser.parse_args()

    summary_path = os.path.join(args.dir, "summary.csv")
    if not os.path.exists(summary_path):
        print(f"plot_sweep: {summary_path} does not exist (run spinaxis sweep first)", file=sys.stderr)
        return 1
    with open(summary_path, newline="") as f:
        header = next(csv.reader(f))
    factors = [c for c in header if c not in FIXED_SUMMARY]
    if not factors:
        print("plot_sweep: the study has no factor: nothing to plot against", file=sys.stderr)
        return 1
    factor = args.factor or factors[0]
    if factor not in factors:
        print(f"plot_sweep: no factor '{factor}' (factors: {', '.join(factors)})", file=sys.stderr)
        return 1
    others = [c for c in factors if c != factor]
    summary = read_csv(summary_path)
    trials_path = os.path.join(args.dir, "trials.csv")
    trials = read_csv(trials_path) if os.path.exists(trials_path) else []

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_sweep: matplotlib is not available (install python3-matplotlib): no plot written")
        return 0

    labels = sorted({r[factor] for r in summary}, key=lambda s: (math.isnan(number(s)), number(s), s))
    numeric = all(not math.isnan(number(s)) for s in labels)
    def x_of(label):
        return number(label) if numeric else labels.index(label)

    def group_key(row):
        return (row["method"],) + tuple(row[o] for o in others)

    groups = {}
    for r in summary:
        groups.setdefault(group_key(r), []).append(r)
    fig, (ax_err, ax_cov) = plt.subplots(1, 2, figsize=(12, 4.8))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (key, rows) in enumerate(sorted(groups.items())):
        rows.sort(key=lambda r: x_of(r[factor]))
        colour = colours[i % len(colours)]
        name = key[0] + "".join(f", {o}={v}" for o, v in zip(others, key[1:]))
        xs = [x_of(r[factor]) for r in rows]
        rms = [number(r["axis_rms_deg"]) for r in rows]
        sigma = [number(r["sigma_mean_deg"]) for r in rows]
        if any(not math.isnan(v) for v in rms):
            ax_err.plot(xs, rms, "o-", color=colour, label=f"{name}: RMS axis error")
        if any(not math.isnan(s) for s in sigma):
            ax_err.plot(xs, sigma, "--", color=colour, label=f"{name}: mean predicted sigma")
        pts = [t for t in trials if group_key(t) == key and t["status"] == "ok"]
        if pts:
            ax_err.plot([x_of(t[factor]) for t in pts], [number(t["axis_rms_deg"]) for t in pts], ".",
                        color=colour, alpha=0.35, markersize=4)
        c68 = [number(r["cover_68"]) for r in rows]
        c95 = [number(r["cover_95"]) for r in rows]
        if any(not math.isnan(c) for c in c68 + c95):
            ax_cov.plot(xs, c68, "o-", color=colour, label=f"{name}: 1 sigma (chi2 < 2.279)")
            ax_cov.plot(xs, c95, "s--", color=colour, label=f"{name}: 95% (chi2 < 5.991)")
        failed = [r for r in rows if int(r["failures"]) > 0 and int(r["failures"]) == int(r["trials"])]
        if failed:
            print(f"plot_sweep: {name}: every trial failed at {factor} = "
                  f"{', '.join(r[factor] for r in failed)} (see trials.csv messages)")
    ax_cov.axhline(0.683, color="grey", lw=0.8, ls=":")
    ax_cov.axhline(0.95, color="grey", lw=0.8, ls=":")
    for ax in (ax_err, ax_cov):
        ax.set_xlabel(factor)
        ax.grid(alpha=0.3)
        if not numeric:
            ax.set_xticks(range(len(labels)), labels)
    ax_err.set_ylabel("axis error [deg]")
    ax_err.set_title("Monte Carlo axis error and predicted sigma")
    ax_err.set_ylim(bottom=0)
    ax_cov.set_ylabel("fraction of epochs inside the ellipse")
    ax_cov.set_title("covariance coverage (ideal: 0.683, 0.95)")
    ax_cov.set_ylim(0, 1.05)
    for ax in (ax_err, ax_cov):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    out = args.out or os.path.join(args.dir, "sweep.png")
    fig.savefig(out, dpi=110)
    print(f"plot_sweep: wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/python3
"""Plot a flight bundle (simulated or real): /usr/bin/python3 tools/plot_bundle.py BUNDLE --out PNG_DIR

Writes, when the files exist:
  magnetometer.png  the three magnetometer channels [V] against time (like the report's Figure 30),
                    whole span and a 2 s zoom
  lunar_sensor.png  lunar sensor readouts: times (all) and angles [deg] where not saturated, with
                    the flight's reference readouts (Figure 29) and the photometer lunar angles
  photometers.png   the photometer series [a.u.] (like Figure 24)
  truth.png         truth.csv: rocket axis elevation and azimuth [deg]
Needs Debian's python3-matplotlib and python3-numpy (/usr/bin/python3); no other packages.
"""
import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_csv(path):
    """(header names, float array with NaN for empty fields) of a spinaxis CSV."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    try:  # fast path: no empty fields
        data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=float, ndmin=2)
    except ValueError:  # empty fields (e.g. saturated lunar angles) -> NaN
        data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float, filling_values=np.nan)
    if data.ndim == 1:
        data = data.reshape(-1, len(names))
    return names, data


def reference_readouts(bundle):
    """Figure 29 reference readouts (t_s, angle_deg) from flight.yaml, if yaml is available."""
    try:
        import yaml  # python3-yaml (Debian); optional
    except ImportError:
        return []
    path = os.path.join(bundle, "flight.yaml")
    if not os.path.exists(path):
        return []
    with open(path) as f:
        cfg = yaml.safe_load(f)
    import re
    launch = re.search(r"T(\d+):(\d+):([\d.]+)", str(cfg.get("launch_epoch_utc", "")))
    launch_s = (int(launch.group(1)) * 3600 + int(launch.group(2)) * 60 + float(launch.group(3))) if launch else None
    out = []
    for r in (cfg.get("lunar_sensor", {}) or {}).get("reference_readouts", []) or []:
        if "t_s" in r:
            out.append((float(r["t_s"]), float(r["angle_deg"])))
        elif "gmt" in r and launch_s is not None:  # "11 hrs. 10 min. 18.02 sec." (same day as launch)
            g = re.match(r"\s*(\d+)\s*hrs\.?\s*(\d+)\s*min\.?\s*([\d.]+)", r["gmt"])
            if g:
                t = int(g.group(1)) * 3600 + int(g.group(2)) * 60 + float(g.group(3)) - launch_s
                out.append((t, float(r["angle_deg"])))
    return out


def plot_magnetometer(bundle, out):
    names, d = read_csv(os.path.join(bundle, "magnetometer.csv"))
    t = d[:, 0]
    fig, axes = plt.subplots(3, 2, figsize=(13, 8), sharex="col", gridspec_kw={"width_ratios": [3, 1]})
    mid = t[0] + 0.5 * (t[-1] - t[0])
    zoom = (t >= mid) & (t <= mid + 2.0)
    for i, label in enumerate(["x (axial)", "y", "z"]):
        axes[i, 0].plot(t, d[:, i + 1], lw=0.3)
        axes[i, 0].set_ylabel(label + " [V]")
        axes[i, 1].plot(t[zoom], d[zoom, i + 1], lw=0.8, marker=".", ms=2)
    axes[0, 0].set_title("magnetometer channels (cf. report Figure 30)")
    axes[0, 1].set_title("2 s zoom")
    axes[2, 0].set_xlabel("time after launch [s]")
    axes[2, 1].set_xlabel("time after launch [s]")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "magnetometer.png"), dpi=110)
    plt.close(fig)


def plot_lunar(bundle, out):
    names, d = read_csv(os.path.join(bundle, "lunar_sensor.csv"))
    t, ang = d[:, 0], d[:, 1]
    fig, axes = plt.subplots(2, 1, figsize=(11, 7))
    axes[0].plot(t[:-1], np.diff(t), ".", ms=2)
    axes[0].set_ylabel("interval between readouts [s]")
    axes[0].set_title("lunar sensor: %d readouts, %d with an angle" % (len(t), np.count_nonzero(~np.isnan(ang))))
    ok = ~np.isnan(ang)
    axes[1].plot(t[ok], ang[ok], "o", ms=4, label="simulated / telemetered angle")
    ref = reference_readouts(bundle)
    if ref:
        rt, ra = zip(*ref)
        axes[1].errorbar(rt, ra, yerr=4.0, fmt="x", color="r", capsize=3, label="Figure 29 (+-4 deg)")
    la_path = os.path.join(bundle, "lunar_angles.csv")
    if os.path.exists(la_path):
        _, la = read_csv(la_path)
        axes[1].errorbar(la[:, 0], la[:, 1], yerr=la[:, 2], xerr=la[:, 3], fmt="s", ms=2, color="g",
                         alpha=0.5, label="photometer lunar angles (1 sigma)")
    if ok.any():
        lo, hi = t[ok].min() - 2.0, t[ok].max() + 2.0
        axes[1].set_xlim(lo, hi)
    axes[1].set_xlabel("time after launch [s]")
    axes[1].set_ylabel("lunar angle [deg], + toward the nose")
    axes[1].legend(fontsize=8)
    axes[1].set_title("lunar readouts with an angle (cf. report Figure 29)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "lunar_sensor.png"), dpi=110)
    plt.close(fig)


def plot_photometers(bundle, out):
    path = os.path.join(bundle, "photometer.csv")
    names, d = read_csv(path)
    n = len(names) - 1
    fig, axes = plt.subplots(n, 1, figsize=(12, 2.6 * n + 1), sharex=True, squeeze=False)
    for i in range(n):
        axes[i, 0].plot(d[:, 0], d[:, i + 1], lw=0.3)
        axes[i, 0].set_ylabel(names[i + 1] + " [a.u.]")
    axes[0, 0].set_title("photometers (cf. report Figure 24)")
    axes[-1, 0].set_xlabel("time after launch [s]")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "photometers.png"), dpi=110)
    plt.close(fig)


def plot_truth(bundle, out):
    names, d = read_csv(os.path.join(bundle, "truth.csv"))
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    axes[0].plot(d[:, 0], d[:, 1], lw=0.6)
    axes[0].set_ylabel("axis elevation [deg]")
    axes[1].plot(d[:, 0], d[:, 2], ".", ms=0.8)
    axes[1].set_ylabel("axis azimuth [deg]")
    axes[1].set_xlabel("time after launch [s]")
    axes[0].set_title("truth: rocket axis (NEU)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "truth.png"), dpi=110)
    plt.close(fig)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bundle", help="bundle folder (flight.yaml, magnetometer.csv, ...)")
    p.add_argument("--out", required=True, help="folder for the PNG files (created)")
    a = p.parse_args(argv)
    if not os.path.isdir(a.bundle):
        print("plot_bundle: no bundle folder %s" % a.bundle, file=sys.stderr)
        return 1
    os.makedirs(a.out, exist_ok=True)
    written = []
    for name, fn in [("magnetometer.csv", plot_magnetometer), ("lunar_sensor.csv", plot_lunar),
                     ("photometer.csv", plot_photometers), ("truth.csv", plot_truth)]:
        if os.path.exists(os.path.join(a.bundle, name)):
            fn(a.bundle, a.out)
            written.append(name)
    print("plot_bundle: plotted %s into %s" % (", ".join(written), a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/python3
"""Flights made with another geometry or telemetry rate than the A09.209-1 preset (issue 5:
"Flights made elsewhere will not [share your assumptions]: different seeds, rates, geometries").

Each variant is configs/sim/a09_209_1.yaml (and, for the telemetry rate, configs/a09_209_1.yaml)
with one value changed: the half cone, the spin or precession period, the direction of the
angular momentum, the magnetometer's sample rate, the transverse inertia asymmetry. For each,
bench/accuracy.py runs seeds 1..N (simulate, reprocess with the default options, eval) and this
prints one row: seeds solved, the
axis RMS pooled over all epochs of all seeds, the largest per-seed p95, err/sigma (pooled RMS
error over pooled RMS sigma; target 0.8-1.25), the chi2 fraction (target 0.90-0.98), how many
seeds the dynamic stage's growth fallback solved (summary.json convergence.growth_fallback), and
the mean reprocess wall time. A seed that fails is counted and its error shown (reprocess exits 1
on a fit that did not follow the data, saying so).

It measures; it never tunes: reprocess gets no option.
Usage: /usr/bin/python3 bench/geometry.py [--seeds 3] [--jobs 2] [--out DIR] [--only NAME ...]
"""
import argparse
import csv
import json
import math
import os
import re
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIM = os.path.join(REPO, "configs", "sim", "a09_209_1.yaml")
FLIGHT = os.path.join(REPO, "configs", "a09_209_1.yaml")

# name, what changes, [(file, key, value)]: file "sim" (attitude.initial keys), "inertia"
# (attitude.inertia keys) or "flight" (the magnetometer block's sample_rate_hz).
VARIANTS = [
    ("preset", "the preset itself (half cone 26.2 deg, spin 0.175 s, precession 8.67 s)", []),
    ("cone_40", "half cone 40 deg", [("sim", "half_cone_deg", "40.0")]),
    ("cone_18", "half cone 18 deg", [("sim", "half_cone_deg", "18.0")]),
    ("cone_12", "half cone 12 deg", [("sim", "half_cone_deg", "12.0")]),
    ("cone_9", "half cone 9 deg", [("sim", "half_cone_deg", "9.0")]),
    ("cone_6", "half cone 6 deg", [("sim", "half_cone_deg", "6.0")]),
    ("spin_0.12", "spin period 0.12 s", [("sim", "spin_period_s", "0.12")]),
    ("spin_0.25", "spin period 0.25 s", [("sim", "spin_period_s", "0.25")]),
    ("precession_6", "precession period 6 s", [("sim", "precession_period_s", "6.0")]),
    ("L_el_50", "angular momentum elevation 50 deg", [("sim", "momentum_el_deg", "50.0")]),
    ("L_el_85", "angular momentum elevation 85 deg", [("sim", "momentum_el_deg", "85.0")]),
    ("L_az_200", "angular momentum azimuth 200 deg", [("sim", "momentum_az_deg", "200.0")]),
    ("rate_100", "magnetometer at 100 samples/s", [("flight", "sample_rate_hz", "100")]),
    ("rate_1000", "magnetometer at 1000 samples/s", [("flight", "sample_rate_hz", "1000")]),
    ("rate_2000", "magnetometer at 2000 samples/s", [("flight", "sample_rate_hz", "2000")]),
    ("asym_0.8", "transverse inertia asymmetry 0.8% (I_yy = 1.008 I_t, I_zz = 0.992 I_t)",
     [("inertia", "transverse_asymmetry", "0.008")]),
]


def set_key(text, key, value, after=None):
    """text with the first `key: number` (after the line matching `after`, if given) set to value;
    raises if there is none (the preset changed: the variant would silently be the preset)."""
    start = 0
    if after is not None:
        m = re.search(after, text, re.M)
        if not m:
            raise SystemExit(f"geometry.py: no line matching {after!r} in the preset")
        start = m.end()
    pat = re.compile(r"^(\s*" + re.escape(key) + r":\s*)([-+0-9.eE]+)", re.M)
    m = pat.search(text, start)
    if not m:
        raise SystemExit(f"geometry.py: no key {key!r} in the preset")
    return text[:m.start(2)] + value + text[m.end(2):]


def write_variant(name, edits, out):
    d = os.path.join(out, "configs", name)
    os.makedirs(d, exist_ok=True)
    flight = open(FLIGHT).read()
    sim = open(SIM).read()
    for f, key, value in edits:
        if f == "flight":
            flight = set_key(flight, key, value, after=r"^magnetometer:")
        elif f == "inertia":
            sim = set_key(sim, key, value, after=r"^\s*inertia:")
        else:
            sim = set_key(sim, key, value, after=r"^\s*initial:")
    flight_path = os.path.join(d, "flight.yaml")
    with open(flight_path, "w") as fh:
        fh.write(flight)
    sim = re.sub(r"^flight:\s*\S+", "flight: " + flight_path, sim, count=1, flags=re.M)
    sim_path = os.path.join(d, "sim.yaml")
    with open(sim_path, "w") as fh:
        fh.write(sim)
    return sim_path


def pooled(rows):
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return None
    w = [float(r["epochs"]) for r in ok]
    W = sum(w)
    rms = math.sqrt(sum(wi * float(r["axis_rms_deg"]) ** 2 for wi, r in zip(w, ok)) / W)
    sig = math.sqrt(sum(wi * float(r["sigma_rms_deg"]) ** 2 for wi, r in zip(w, ok)) / W)
    chi2 = sum(wi * float(r["chi2_frac"]) for wi, r in zip(w, ok)) / W
    p95 = max(float(r["axis_p95_deg"]) for r in ok)
    wall = sum(float(r["wall_s"]) for r in ok) / len(ok)
    return rms, p95, rms / sig if sig > 0 else float("nan"), chi2, wall


def fallbacks(out_dir, rows):
    n = 0
    for r in rows:
        p = os.path.join(out_dir, "solutions", "clean", "seed" + r["seed"], "summary.json")
        try:
            with open(p) as f:
                if json.load(f).get("convergence", {}).get("growth_fallback"):
                    n += 1
        except (OSError, ValueError):
            pass
    return n


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3, help="seeds 1..N per variant (3)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel subprocesses (2)")
    ap.add_argument("--out", default="/tmp/spinaxis_geometry", help="output folder")
    ap.add_argument("--spinaxis", default=None, help="the spinaxis executable (build/tools/spinaxis)")
    ap.add_argument("--only", nargs="*", default=None, help="variant names to run (all)")
    a = ap.parse_args()
    names = [v[0] for v in VARIANTS]
    for n in a.only or []:
        if n not in names:
            raise SystemExit(f"geometry.py: unknown variant {n!r}; known: {', '.join(names)}")
    t0 = time.time()
    results = []
    for name, what, edits in VARIANTS:
        if a.only and name not in a.only:
            continue
        sim_path = write_variant(name, edits, a.out)
        out_dir = os.path.join(a.out, name)
        cmd = [sys.executable, os.path.join(REPO, "bench", "accuracy.py"), "--seeds", str(a.seeds), "--variant",
               "clean", "--config", sim_path, "--out", out_dir, "--jobs", str(a.jobs), "--reuse-bundles"]
        if a.spinaxis:
            cmd += ["--spinaxis", a.spinaxis]
        log = os.path.join(a.out, name + ".txt")
        with open(log, "w") as fh:
            rc = subprocess.call(cmd, stdout=fh, stderr=subprocess.STDOUT)
        per_seed = os.path.join(out_dir, "per_seed.csv")
        if not os.path.exists(per_seed):
            print(f"{name:14s} accuracy.py failed (rc {rc}); see {log}", flush=True)
            continue
        with open(per_seed) as f:
            rows = list(csv.DictReader(f))
        p = pooled(rows)
        solved = sum(r["status"] == "ok" for r in rows)
        errors = sorted({r["error"][:160] for r in rows if r["status"] != "ok"})
        results.append((name, what, solved, len(rows), p, fallbacks(out_dir, rows), errors))
        line = f"{name:14s} {solved}/{len(rows)}"
        if p:
            line += "  RMS %.4f  p95 %.4f  err/sigma %.3f  chi2 %.3f  fallback %d  wall %.1f s" % (
                p[0], p[1], p[2], p[3], results[-1][5], p[4])
        print(line + ("  failed: " + " | ".join(errors) if errors else ""), flush=True)

    print("\n| variant | what | solved | axis RMS [deg] | max p95 [deg] | err/sigma | chi2<5.99 | growth fallback | wall [s] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, what, solved, n, p, fb, errors in results:
        if p:
            print(f"| {name} | {what} | {solved}/{n} | {p[0]:.4f} | {p[1]:.4f} | {p[2]:.3f} | {p[3]:.3f} | {fb} | {p[4]:.1f} |")
        else:
            print(f"| {name} | {what} | 0/{n} | - | - | - | - | - | - |")
        for e in errors:
            print(f"|  | failed: {e} |  |  |  |  |  |  |  |")
    print(f"\n{len(results)} variants x {a.seeds} seeds in {time.time() - t0:.0f} s; logs and solutions in {a.out}")


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""Speed of the joint estimator on one core (issue #5: whole flight <= 1 s wall, solve <= 0.4 s),
with the legacy method and the SciPy version of the anchor problem as ratios.

For the bundle of seed 1 (simulated here unless --bundle is given), pinned to one core with
`taskset -c CORE` (0):
  1. `spinaxis reprocess BUNDLE --out SOL` over the whole window (the config's 51-376 s): wall
     time of the process (bundle to written solution) and summary.json's timing_s (solve, total);
  2. `spinaxis reprocess BUNDLE --method legacy`: wall time, or "failed" with its message;
  3. bench/scipy_joint.py on the anchor segment of the joint solution: its solve time;
  then the ratios legacy/joint (wall) and scipy/joint (solve), and the same for a short window
  (--short 120 200). The machine's load is printed: on a shared machine the numbers are upper
  bounds of the unloaded ones.
Usage: /usr/bin/python3 bench/speed.py [--out DIR] [--bundle DIR] [--repeat N] [--core 0]
"""

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "bench"))
from accuracy import default_spinaxis  # noqa: E402

WALL_TARGET_S = 1.0


def fmt(x):
    return "-" if x is None else f"{x:.4f}"

SOLVE_TARGET_S = 0.4


def run(cmd, log=None, timeout=3600):
    print("  $ " + " ".join(shlex.quote(c) for c in cmd), flush=True)
    t0 = time.monotonic()
    p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout)
    wall = time.monotonic() - t0
    if log:
        with open(log, "w") as f:
            f.write(p.stdout + "\n--- stderr\n" + p.stderr)
    return p.returncode, p.stdout, p.stderr, wall


def last_line(text):
    lines = [l for l in text.strip().splitlines() if l.strip()]
    return lines[-1][:240] if lines else ""


def measure(a, bundle, window, tag):
    pin = ["taskset", "-c", str(a.core)]
    win = [] if window is None else ["--t-begin", repr(window[0]), "--t-end", repr(window[1])]
    res = {"window": "config (51-376 s)" if window is None else f"{window[0]:g}-{window[1]:g} s"}
    # Joint.
    best = None
    for k in range(a.repeat):
        sol = os.path.join(a.out, f"joint_{tag}")
        rc, out, err, wall = run(pin + [a.spinaxis, "reprocess", bundle, "--out", sol] + win,
                                 log=sol + ".log")
        if rc != 0:
            res["joint"] = {"status": f"failed rc {rc}: {last_line(err)}"}
            return res
        with open(os.path.join(sol, "summary.json")) as f:
            timing = json.load(f)["timing_s"]
        with open(os.path.join(sol, "summary.json")) as f:
            conv = json.load(f).get("convergence", {})
        r = {"status": "ok", "wall_s": wall, "solve_s": timing["solve"], "total_s": timing["total"],
             "iterations": conv.get("iterations"), "converged": conv.get("converged"),
             "covariance_s": timing.get("covariance"), "solution": sol}
        if best is None or r["wall_s"] < best["wall_s"]:
            best = r
    best["axis_rms_deg"] = axis_rms(a, bundle, best["solution"])
    res["joint"] = best
    # Legacy.
    if not a.no_legacy:
        sol = os.path.join(a.out, f"legacy_{tag}")
        rc, out, err, wall = run(pin + [a.spinaxis, "reprocess", bundle, "--method", "legacy", "--out", sol] + win,
                                 log=sol + ".log", timeout=a.legacy_timeout)
        res["legacy"] = {"status": "ok", "wall_s": wall, "axis_rms_deg": axis_rms(a, bundle, sol)} if rc == 0 else {
            "status": f"failed rc {rc}: {last_line(err) or last_line(out)}", "wall_s": wall}
    # SciPy on the anchor of the joint solution.
    rc, out, err, wall = run(pin + ["/usr/bin/python3", os.path.join(REPO, "bench", "scipy_joint.py"),
                                    "--bundle", bundle, "--solution", best["solution"], "--spinaxis", a.spinaxis,
                                    "--json"], log=os.path.join(a.out, f"scipy_{tag}.log"))
    if rc == 0:
        info = json.loads(out.strip().splitlines()[-1])
        info["status"] = "ok"
        info["wall_s"] = wall
        for line in out.splitlines()[:-1]:
            print("    " + line)
        res["scipy"] = info
    else:
        res["scipy"] = {"status": f"failed rc {rc}: {last_line(err)}"}
    return res


def axis_rms(a, bundle, sol):
    """Window axis RMS [deg] of a solution against the bundle's truth (spinaxis eval --json)."""
    rc, out, err, _ = run([a.spinaxis, "eval", "--truth", bundle, "--solution", sol, "--json"])
    if rc != 0:
        return None
    try:
        return json.loads(out)["window"]["axis_rms_deg"]
    except (ValueError, KeyError):
        return None


def report(res):
    j = res["joint"]
    print(f"\n--- window {res['window']}")
    if j.get("status") != "ok":
        print(f"  joint: {j['status']}")
        return
    print(f"  joint  : wall {j['wall_s']:.3f} s (bundle to written solution; target <= {WALL_TARGET_S} s "
          f"{'ok' if j['wall_s'] <= WALL_TARGET_S else 'MISS'}), estimator total {j['total_s']:.3f} s, "
          f"solve {j['solve_s']:.3f} s (target <= {SOLVE_TARGET_S} s "
          f"{'ok' if j['solve_s'] <= SOLVE_TARGET_S else 'MISS'}), covariance {j['covariance_s']:.3f} s; "
          f"final Ceres solve {j['iterations']} iterations, converged {j['converged']}; axis RMS vs truth "
          f"{fmt(j.get('axis_rms_deg'))} deg")
    l = res.get("legacy")
    if l:
        if l["status"] == "ok":
            print(f"  legacy : wall {l['wall_s']:.3f} s; legacy/joint wall = {l['wall_s'] / j['wall_s']:.2f}; "
                  f"axis RMS vs truth {fmt(l.get('axis_rms_deg'))} deg")
        else:
            print(f"  legacy : {l['status']} (after {l['wall_s']:.1f} s); no ratio")
    s = res.get("scipy")
    if s and s["status"] == "ok":
        print(f"  scipy  : anchor {s['anchor_s'][0]:.1f}-{s['anchor_s'][1]:.1f} s, {s['samples']} samples x 3, "
              f"{s['parameters']} parameters: solve {s['solve_s']:.3f} s, {s['njev']} Jacobians, "
              f"{s['nfev']} evaluations, axis difference to the joint {s['axis_diff_rms_deg']:.2e} deg RMS; "
              f"scipy/joint solve = {s['solve_s'] / j['solve_s']:.2f} "
              f"(SciPy from a warm start on the anchor piece only; the joint solve includes "
              f"hypotheses, the drifting pieces and the noise passes)")
    elif s:
        print(f"  scipy  : {s['status']}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="/tmp/spinaxis_speed")
    ap.add_argument("--bundle", default=None, help="bundle (default: simulate seed 1 into OUT/bundle_seed1)")
    ap.add_argument("--config", default=os.path.join(REPO, "configs", "sim", "a09_209_1.yaml"))
    ap.add_argument("--spinaxis", default=default_spinaxis())
    ap.add_argument("--core", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=1, help="joint runs per window (the fastest is kept)")
    ap.add_argument("--short", type=float, nargs=2, default=[120.0, 200.0], help="short window [s]")
    ap.add_argument("--no-whole", action="store_true", help="only the short window")
    ap.add_argument("--no-legacy", action="store_true")
    ap.add_argument("--legacy-timeout", type=float, default=900.0)
    a = ap.parse_args()
    a.spinaxis = os.path.abspath(a.spinaxis) if os.path.sep in a.spinaxis else a.spinaxis
    a.out = os.path.abspath(a.out)
    os.makedirs(a.out, exist_ok=True)
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    print(f"# bench/speed.py on {os.uname().nodename}: {os.cpu_count()} cores, load average {' '.join(load)} "
          f"(at start); pinned with taskset -c {a.core}; {a.spinaxis}")
    try:
        cpu = re.search(r"model name\s*:\s*(.*)", open("/proc/cpuinfo").read()).group(1)
        print(f"# cpu: {cpu}")
    except (OSError, AttributeError):
        pass
    bundle = a.bundle
    if bundle is None:
        bundle = os.path.join(a.out, "bundle_seed1")
        rc, out, err, wall = run([a.spinaxis, "simulate", a.config, "--out", bundle, "--seed", "1"])
        if rc != 0:
            sys.exit(f"simulate failed: {last_line(err)}")
    results = []
    if not a.no_whole:
        results.append(measure(a, bundle, None, "whole"))
    results.append(measure(a, bundle, tuple(a.short), "short"))
    for r in results:
        report(r)
    with open("/proc/loadavg") as f:
        print(f"\n# load average at the end: {' '.join(f.read().split()[:3])}")
    with open(os.path.join(a.out, "speed.json"), "w") as f:
        json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()

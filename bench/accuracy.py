#!/usr/bin/python3
"""Accuracy and honesty of the joint estimator over seeds (issue #5, "What it must reach").

For seeds 1..N and each variant: `spinaxis simulate` (one bundle per seed and fault set),
`spinaxis reprocess` (joint method), `spinaxis eval --json`; then one table per variant:

  axis RMS / p95 / max over ALL epochs of ALL seeds [deg] (targets: RMS <= 0.15, p95 <= 0.3 on the
  whole window), RMS of the predicted sigma_axis [deg], error/sigma = RMS error / RMS sigma (target
  0.8-1.25), fraction of epochs with e^T P^-1 e < 5.991 (target 0.90-0.98), per segment and for the
  window; calibration parameters within 3 sigma of truth; failures; mean solve and total time; and
  each fault variant's RMS over the clean one (target <= 1.5).

The per-epoch errors are recomputed here from attitude.csv and truth.csv (slerp of the truth, as
estimator/evaluation.cc) so that the p95 can be pooled over seeds; the per-seed RMS is checked
against `spinaxis eval` (column eval_rms_deg of the CSV; the table prints the largest difference).

This script measures; it never tunes: it passes only the flags of the variant to `reprocess`.
Usage: /usr/bin/python3 bench/accuracy.py [--seeds 20] [--variant all] [--jobs 2] [--out DIR]
Smoke (under a minute): bench/accuracy.py --seeds 2 --t-begin 150 --t-end 170
"""

import argparse
import concurrent.futures as futures
import csv
import json
import math
import os
import re
import shlex
import subprocess
import sys
import threading
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CONFIG = os.path.join(REPO, "configs", "sim", "a09_209_1.yaml")

# variant -> (bundle kind, extra reprocess flags)
VARIANTS = {
    "clean": ("clean", []),
    "readouts_only": ("clean", ["--no-lunar-angles", "--no-sensor-angles"]),
    "photometer_only": ("clean", ["--no-readouts", "--no-sensor-angles"]),
    "spikes": ("spikes", []),
    "dropouts": ("dropouts", []),
    "clock3ms": ("clock3ms", []),
}
ALL_ORDER = ["clean", "readouts_only", "photometer_only", "spikes", "dropouts", "clock3ms"]
FAULT_VARIANTS = ["spikes", "dropouts", "clock3ms"]
# bundle kind -> the `faults:` block of the experiment (docs/simulation.md)
FAULT_BLOCKS = {
    "spikes": "faults:\n  spikes: {fraction: 0.01}\n",
    "dropouts": "faults:\n  dropouts: {fraction: 0.02}\n",
    "clock3ms": "faults:\n  lunar_clock_offset_s: 0.003\n",
}
CHI2_95_2DOF = 5.991


def default_spinaxis():
    for d in ("build",):
        p = os.path.join(REPO, d, "tools", "spinaxis")
        if os.path.exists(p):
            return p
    return "spinaxis"


def cmd_text(cmd):
    return " ".join(shlex.quote(c) for c in cmd)


# ---------------------------------------------------------------- experiment variants

def write_fault_experiment(base_path, kind, out_dir):
    """The experiment YAML of a fault variant, written into out_dir with the flight path made
    absolute (so configs/sim/ is not touched). Returns its path."""
    with open(base_path) as f:
        text = f.read()
    base_dir = os.path.dirname(os.path.abspath(base_path))

    def absolute_flight(m):
        path = m.group(2)
        if not os.path.isabs(path):
            path = os.path.normpath(os.path.join(base_dir, path))
        return m.group(1) + path + m.group(3)

    text, n = re.subn(r"^(flight:\s*)(\S+)(.*)$", absolute_flight, text, count=1, flags=re.M)
    if n != 1:
        raise SystemExit(f"{base_path}: no top-level 'flight:' key")
    # Replace the top-level faults block (the key and its indented lines) or append one.
    lines = text.splitlines(keepends=True)
    out, i, replaced = [], 0, False
    while i < len(lines):
        if re.match(r"^faults:", lines[i]):
            i += 1
            while i < len(lines) and (lines[i].startswith((" ", "\t")) or not lines[i].strip()):
                i += 1
            out.append(FAULT_BLOCKS[kind])
            replaced = True
            continue
        out.append(lines[i])
        i += 1
    if not replaced:
        out.append("\n" + FAULT_BLOCKS[kind])
    path = os.path.join(out_dir, f"_bench_{kind}.yaml")
    with open(path, "w") as f:
        f.write("".join(out))
    return path


# ---------------------------------------------------------------- files

def read_csv_columns(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    cols = {h: [] for h in header}
    for r in rows[1:]:
        if not r:
            continue
        for h, v in zip(header, r):
            cols[h].append(float(v) if v != "" else math.nan)
    return {h: np.array(v) for h, v in cols.items()}


def quat_slerp(q0, q1, f):
    """Row-wise slerp of unit quaternions (N x 4, scalar first)."""
    d = np.sum(q0 * q1, axis=1)
    q1 = np.where(d[:, None] < 0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    small = s < 1e-9
    w0 = np.where(small, 1.0 - f, np.sin((1.0 - f) * theta) / np.where(small, 1.0, s))
    w1 = np.where(small, f, np.sin(f * theta) / np.where(small, 1.0, s))
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1)[:, None]


def axis_neu_from_quat(q):
    """Body +x in NEU components from q_NED_B (scalar first): first column of R, z negated."""
    w, x, y, z = q.T
    ax_n = 1 - 2 * (y * y + z * z)
    ax_e = 2 * (x * y + w * z)
    ax_d = 2 * (x * z - w * y)
    return np.stack([ax_n, ax_e, -ax_d], axis=1)


def epoch_errors(bundle_dir, solution_dir):
    """Per-epoch (t, |e| [rad], sigma_axis [rad], chi2) as estimator/evaluation.cc computes them."""
    truth = read_csv_columns(os.path.join(bundle_dir, "truth.csv"))
    sol = read_csv_columns(os.path.join(solution_dir, "attitude.csv"))
    tt = truth["t"]
    order = np.argsort(tt, kind="stable")
    tt = tt[order]
    qt = np.stack([truth[k][order] for k in ("qw", "qx", "qy", "qz")], axis=1)
    t = sol["t"]
    keep = (t >= tt[0]) & (t <= tt[-1])
    t = t[keep]
    j = np.clip(np.searchsorted(tt, t, side="left"), 1, len(tt) - 1)
    f = np.clip((t - tt[j - 1]) / (tt[j] - tt[j - 1]), 0.0, 1.0)
    q_true = quat_slerp(qt[j - 1], qt[j], f)
    a_true = axis_neu_from_quat(q_true)
    el_t = np.arcsin(np.clip(a_true[:, 2], -1, 1))
    az_t = np.arctan2(a_true[:, 1], a_true[:, 0])
    el_e = np.radians(sol["axis_el_deg"][keep])
    az_e = np.radians(sol["axis_az_deg"][keep])
    a_est = np.stack([np.cos(el_e) * np.cos(az_e), np.cos(el_e) * np.sin(az_e), np.sin(el_e)], axis=1)
    ang = np.arccos(np.clip(np.sum(a_true * a_est, axis=1), -1, 1))
    d_el = el_e - el_t
    d_az = (az_e - az_t + math.pi) % (2 * math.pi) - math.pi
    e1, e2 = d_el, np.cos(el_t) * d_az
    d2r2 = math.radians(1.0) ** 2
    p11 = sol["cov_ee_deg2"][keep] * d2r2
    p12 = sol["cov_ea_deg2"][keep] * d2r2
    p22 = sol["cov_aa_deg2"][keep] * d2r2
    det = p11 * p22 - p12 * p12
    with np.errstate(invalid="ignore", divide="ignore"):
        chi2 = np.where(det > 0, (p22 * e1 * e1 - 2 * p12 * e1 * e2 + p11 * e2 * e2) / det, math.nan)
    sigma = np.radians(sol["sigma_axis_deg"][keep])
    return t, ang, sigma, chi2


# ---------------------------------------------------------------- calibration vs truth

def find_key(obj, key):
    """First value of `key` anywhere in a JSON tree (None if absent)."""
    if isinstance(obj, dict):
        if key in obj:
            return obj[key]
        for v in obj.values():
            r = find_key(v, key)
            if r is not None:
                return r
    elif isinstance(obj, list):
        for v in obj:
            r = find_key(v, key)
            if r is not None:
                return r
    return None


def bias_t_ref_of(summary):
    """t_ref [s] of the estimator's bias polynomial. summary.json does not state it (yet): the
    joint estimator takes the middle of the anchor segment as first laid out (before trimming:
    estimator/joint_init.cc, calib.bias_t_ref_s = t_ref = 0.5 (t0 + t1) of the anchor), i.e. the
    anchor piece widened by anchor_trimmed_s. Returns (t_ref, how)."""
    v = find_key(summary, "bias_t_ref_s")
    if isinstance(v, (int, float)):
        return float(v), "summary"
    for p in summary.get("pieces", []):
        if p.get("anchor"):
            trim = summary.get("anchor_trimmed_s", [0.0, 0.0])
            a = p["t_s"][0] - trim[0]
            b = p["t_s"][1] + trim[1]
            return 0.5 * (a + b), "anchor midpoint"
    w = summary.get("window_s", [math.nan, math.nan])
    return 0.5 * (w[0] + w[1]), "window midpoint"


def truth_calibration(truth, t_ref_est, lunar_mu_rad):
    """True values of the estimator's calibration parameters (same names as summary.json).
    c0 (estimator) = permanent + c0 + c1 d + c2 d^2, c1 (estimator) = c1 + 2 c2 d, c2 = c2, with
    d = t_ref_est - t_ref_true; induced b1..b9 = induced_b1_b9_rows row-major; clock_s = the
    lunar clock offset fault (a readout stamped t was at t - clock); lunar_mu_rad = the mounting
    of the bundle's flight.yaml (the simulator mounts the sensor there exactly); the inertia
    asymmetry from the true inertia tensor."""
    mag = truth["magnetometer"]
    perm = mag["permanent_mG"]
    c0 = mag.get("bias_c0_mG", [0, 0, 0])
    c1 = mag.get("bias_c1_mG_per_s", [0, 0, 0])
    c2 = mag.get("bias_c2_mG_per_s2", [0, 0, 0])
    tr = mag.get("bias_t_ref_s", 0.0)
    rows = mag["induced_b1_b9_rows"]
    d = t_ref_est - tr
    out = {}
    for i, a in enumerate("xyz"):
        out[f"bias.c0_{a}"] = perm[i] + c0[i] + c1[i] * d + c2[i] * d * d
        out[f"bias.c1_{a}"] = c1[i] + 2 * c2[i] * d
        out[f"bias.c2_{a}"] = c2[i]
    flat = np.array(rows, dtype=float).reshape(-1)
    for k in range(9):
        out[f"induced.b{k + 1}"] = float(flat[k])
    out["clock_s"] = float(truth.get("lunar_sensor", {}).get("clock_offset_s", 0.0))
    mu_true_deg = truth.get("lunar_sensor", {}).get("mu_true_deg")
    if mu_true_deg is not None:  # the per-flight true mounting azimuth (simulator mu_error_sigma_deg)
        out["lunar_mu_rad"] = math.radians(float(mu_true_deg))
    elif lunar_mu_rad is not None:
        out["lunar_mu_rad"] = lunar_mu_rad
    # The transverse inertia asymmetry c = ((I_yy - I_zz) / 2, I_yz) / I_t, I_t = (I_yy + I_zz) / 2
    # (models/spin_dynamics.h, SpinWobbleBasis; 0 for an axisymmetric body).
    inertia = truth.get("attitude", {}).get("inertia_B_kgm2")
    if inertia is not None:
        I = np.array(inertia, dtype=float)
        I_t = 0.5 * (I[1, 1] + I[2, 2])
        out["inertia.asymmetry_c1"] = 0.5 * (I[1, 1] - I[2, 2]) / I_t
        out["inertia.asymmetry_c2"] = I[1, 2] / I_t
    return out, {"t_ref_true_s": tr, "d_s": d}


def lunar_mu_of(bundle):
    """mu [rad] of the lunar sensor in the bundle's flight.yaml (None if not found)."""
    with open(os.path.join(bundle, "flight.yaml")) as f:
        m = re.search(r"^\s*lunar_sensor:\s*\{[^}]*mu_deg:\s*([-+0-9.eE]+)", f.read(), flags=re.M)
    return math.radians(float(m.group(1))) if m else None


# ---------------------------------------------------------------- one run

class Runner:
    def __init__(self, args):
        self.args = args
        self.lock = threading.Lock()
        self.commands = []

    def run(self, cmd, log_path, timeout=None):
        with self.lock:
            self.commands.append(cmd_text(cmd))
        t0 = time.monotonic()
        try:
            p = subprocess.run(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, timeout=timeout)
            rc, out, err = p.returncode, p.stdout, p.stderr
        except subprocess.TimeoutExpired as e:
            rc, out, err = -9, e.stdout or "", f"timeout after {timeout} s"
            out = out if isinstance(out, str) else out.decode(errors="replace")
        wall = time.monotonic() - t0
        with open(log_path, "w") as f:
            f.write(f"$ {cmd_text(cmd)}\n# rc {rc}, {wall:.3f} s wall\n{out}\n--- stderr\n{err}\n")
        return rc, out, err, wall


def simulate(runner, kind, seed, experiment, out_root):
    bundle = os.path.join(out_root, "bundles", kind, f"seed{seed}")
    os.makedirs(os.path.dirname(bundle), exist_ok=True)
    if runner.args.reuse_bundles and os.path.exists(os.path.join(bundle, "truth_parameters.json")):
        return bundle, 0, "", 0.0
    cmd = [runner.args.spinaxis, "simulate", experiment, "--out", bundle, "--seed", str(seed)]
    rc, out, err, wall = runner.run(cmd, bundle + ".simulate.log", timeout=runner.args.timeout)
    return bundle, rc, (err.strip().splitlines() or [""])[-1], wall


def solve_and_eval(runner, variant, seed, bundle, out_root):
    a = runner.args
    sol = os.path.join(out_root, "solutions", variant, f"seed{seed}")
    os.makedirs(os.path.dirname(sol), exist_ok=True)
    cmd = [a.spinaxis, "reprocess", bundle, "--out", sol]
    if a.t_begin is not None:
        cmd += ["--t-begin", repr(a.t_begin)]
    if a.t_end is not None:
        cmd += ["--t-end", repr(a.t_end)]
    cmd += VARIANTS[variant][1]
    row = {"variant": variant, "seed": seed, "status": "ok", "error": ""}
    rc, out, err, wall = runner.run(cmd, sol + ".reprocess.log", timeout=a.timeout)
    row["wall_s"] = wall
    if rc != 0 or not os.path.exists(os.path.join(sol, "summary.json")):
        row["status"] = "failed"
        row["error"] = f"reprocess rc {rc}: " + ((err.strip().splitlines() or [""])[-1])[:200]
        return row, None
    with open(os.path.join(sol, "summary.json")) as f:
        summary = json.load(f)
    timing = summary.get("timing_s", {})
    row["total_s"] = timing.get("total", math.nan)
    row["solve_s"] = timing.get("solve", math.nan)
    row["covariance_s"] = timing.get("covariance", math.nan)
    conv = summary.get("convergence", {})
    row["converged"] = int(bool(conv.get("converged", False)))
    row["iterations"] = conv.get("iterations", "")
    row["hypothesis"] = conv.get("hypothesis", "")
    obs = summary.get("observability", {})
    row["rank"] = f"{obs.get('rank', '')}/{obs.get('tangent_size', '')}"

    ecmd = [a.spinaxis, "eval", "--truth", bundle, "--solution", sol, "--json"]
    rc, out, err, _ = runner.run(ecmd, sol + ".eval.log", timeout=a.timeout)
    ev = None
    if rc == 0:
        try:
            ev = json.loads(out)
        except json.JSONDecodeError:
            ev = None
    if ev is None:
        row["status"] = "failed"
        row["error"] = f"eval rc {rc}: " + ((err.strip().splitlines() or [""])[-1])[:200]
        return row, None
    w = ev["window"]
    for k in ("axis_rms_deg", "axis_p95_deg", "axis_max_deg", "sigma_rms_deg", "error_over_sigma",
              "chi2_below_95", "roll_rms_deg", "lunar_pitch_rms_deg"):
        row[f"eval_{k}"] = w.get(k) if w.get(k) is not None else math.nan
    row["epochs"] = w.get("epochs", 0)

    t, ang, sigma, chi2 = epoch_errors(bundle, sol)
    segs = [(s["name"], s["t_begin_s"], s["t_end_s"]) for s in ev.get("segments", [])]
    wnd = (ev["window"]["t_begin_s"], ev["window"]["t_end_s"])
    inwin = (t >= wnd[0]) & (t <= wnd[1])
    epochs = {"t": t[inwin], "ang": ang[inwin], "sigma": sigma[inwin], "chi2": chi2[inwin],
              "segments": segs, "window": wnd}
    row["axis_rms_deg"] = math.degrees(math.sqrt(np.mean(ang[inwin] ** 2))) if inwin.any() else math.nan
    row["axis_p95_deg"] = math.degrees(np.percentile(ang[inwin], 95)) if inwin.any() else math.nan
    row["sigma_rms_deg"] = math.degrees(math.sqrt(np.mean(sigma[inwin] ** 2))) if inwin.any() else math.nan
    row["err_over_sigma"] = row["axis_rms_deg"] / row["sigma_rms_deg"] if row["sigma_rms_deg"] > 0 else math.nan
    row["chi2_frac"] = float(np.mean(chi2[inwin] < CHI2_95_2DOF)) if inwin.any() else math.nan
    for i, s in enumerate(ev.get("segments", [])):
        row[f"seg{i + 1}_rms_deg"] = s.get("axis_rms_deg") if s.get("axis_rms_deg") is not None else math.nan

    # Calibration against truth.
    with open(os.path.join(bundle, "truth_parameters.json")) as f:
        truth = json.load(f)
    t_ref, how = bias_t_ref_of(summary)
    true_vals, info = truth_calibration(truth, t_ref, lunar_mu_of(bundle))
    params = []
    n_in = n_cmp = 0
    for p in summary.get("parameters", []):
        name = p.get("name")
        if name not in true_vals:
            continue
        v, s = p.get("value"), p.get("sigma")
        if v is None or s is None or not (s > 0):
            params.append((name, v, s, true_vals[name], math.nan))
            continue
        z = (v - true_vals[name]) / s
        params.append((name, v, s, true_vals[name], z))
        n_cmp += 1
        n_in += abs(z) < 3.0
    row["params_within_3sigma"] = n_in
    row["params_compared"] = n_cmp
    row["bias_t_ref_s"] = t_ref
    row["bias_t_ref_from"] = how
    clock = [p for p in summary.get("parameters", []) if p.get("name") == "clock_s"]
    row["clock_est_ms"] = clock[0]["value"] * 1e3 if clock and clock[0].get("value") is not None else math.nan
    return row, {"epochs": epochs, "params": params}


# ---------------------------------------------------------------- tables

def fmt(x, spec=".4f"):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, spec)


def pooled(ep_list, t0, t1):
    ang = np.concatenate([e["ang"][(e["t"] >= t0) & (e["t"] <= t1)] for e in ep_list]) if ep_list else np.array([])
    sig = np.concatenate([e["sigma"][(e["t"] >= t0) & (e["t"] <= t1)] for e in ep_list]) if ep_list else np.array([])
    chi = np.concatenate([e["chi2"][(e["t"] >= t0) & (e["t"] <= t1)] for e in ep_list]) if ep_list else np.array([])
    if ang.size == 0:
        return None
    rms = math.degrees(math.sqrt(np.mean(ang ** 2)))
    srms = math.degrees(math.sqrt(np.mean(sig ** 2))) if np.all(np.isfinite(sig)) else math.nan
    return {"epochs": ang.size, "rms": rms, "p95": math.degrees(np.percentile(ang, 95)),
            "max": math.degrees(np.max(ang)), "sigma": srms,
            "ratio": rms / srms if srms > 0 else math.nan,
            "chi2": float(np.mean(chi < CHI2_95_2DOF)) if np.all(np.isfinite(chi)) else math.nan}


def mark(ok):
    return "ok" if ok else "MISS"


def print_variant(variant, rows, details, n_seeds):
    ok = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"\n=== variant {variant} ({' '.join(VARIANTS[variant][1]) or 'default flags'}): "
          f"{len(ok)}/{n_seeds} seeds solved, {len(failed)} failed")
    for r in failed:
        print(f"  FAILED seed {r['seed']}: {r['error']}")
    if not ok:
        return None
    eps = [details[(variant, r["seed"])]["epochs"] for r in ok]
    segs = eps[0]["segments"]
    wnd = eps[0]["window"]
    print("  part        t_s            epochs  axis_rms  axis_p95  axis_max  sigma_rms  err/sigma  chi2<5.99")
    result = None
    parts = {}
    for name, a, b in [("window", wnd[0], wnd[1])] + segs:
        st = pooled(eps, a, b)
        parts[name] = st
        if st is None:
            print(f"  {name:<10}  {a:6.1f}-{b:6.1f}  {0:6d}  (no epochs)")
            continue
        line = (f"  {name:<10}  {a:6.1f}-{b:6.1f}  {st['epochs']:6d}  {st['rms']:8.4f}  {st['p95']:8.4f}  "
                f"{st['max']:8.4f}  {fmt(st['sigma']):>9}  {fmt(st['ratio'], '.3f'):>9}  {fmt(st['chi2'], '.3f'):>9}")
        print(line)
        if name == "window":
            result = st
            result["parts"] = parts
    if result:
        print(f"  targets (window): RMS {result['rms']:.4f} <= 0.15 {mark(result['rms'] <= 0.15)}; "
              f"p95 {result['p95']:.4f} <= 0.3 {mark(result['p95'] <= 0.3)}; "
              f"err/sigma {fmt(result['ratio'], '.3f')} in 0.8-1.25 "
              f"{mark(0.8 <= result['ratio'] <= 1.25) if math.isfinite(result['ratio']) else 'MISS'}; "
              f"chi2 fraction {fmt(result['chi2'], '.3f')} in 0.90-0.98 "
              f"{mark(0.90 <= result['chi2'] <= 0.98) if math.isfinite(result['chi2']) else 'MISS'}")
        per_seed = [r["axis_rms_deg"] for r in ok]
        print(f"  per-seed window RMS [deg]: min {min(per_seed):.4f}, median {np.median(per_seed):.4f}, "
              f"max {max(per_seed):.4f} (seed {max(ok, key=lambda r: r['axis_rms_deg'])['seed']})")
        dif = max(abs(r["axis_rms_deg"] - r["eval_axis_rms_deg"]) for r in ok)
        print(f"  check: largest |RMS here - RMS of spinaxis eval| over seeds = {dif:.2e} deg")
    # Calibration.
    names = []
    for r in ok:
        for p in details[(variant, r["seed"])]["params"]:
            if p[0] not in names:
                names.append(p[0])
    n_in = sum(r["params_within_3sigma"] for r in ok)
    n_cmp = sum(r["params_compared"] for r in ok)
    t_refs = sorted({round(r["bias_t_ref_s"], 3) for r in ok})
    froms = sorted({r["bias_t_ref_from"] for r in ok})
    print(f"  calibration within 3 sigma of truth: {n_in}/{n_cmp} parameter estimates "
          f"({n_in / max(n_cmp, 1):.1%}; Gaussian expectation 99.7%); estimator bias t_ref "
          f"{t_refs} s ({', '.join(froms)}), truth t_ref 200 s: truth mapped to it")
    print("    parameter        true(seed1)    mean(est-true)  rms(sigma)   rms(z)  |z|<3")
    for nm in names:
        vals = [p for r in ok for p in details[(variant, r["seed"])]["params"] if p[0] == nm]
        z = np.array([p[4] for p in vals], dtype=float)
        d = np.array([(p[1] - p[3]) if p[1] is not None else math.nan for p in vals], dtype=float)
        s = np.array([p[2] if p[2] is not None else math.nan for p in vals], dtype=float)
        zf = z[np.isfinite(z)]
        print(f"    {nm:<15} {vals[0][3]:13.6g}  {np.nanmean(d):14.4g}  {math.sqrt(np.nanmean(s ** 2)):10.4g}  "
              f"{(math.sqrt(np.mean(zf ** 2)) if zf.size else math.nan):7.2f}  {int(np.sum(np.abs(zf) < 3))}/{len(vals)}")
    tot = [r["total_s"] for r in ok]
    sol = [r["solve_s"] for r in ok]
    wall = [r["wall_s"] for r in ok]
    print(f"  time per seed [s]: solve mean {np.mean(sol):.3f} (max {max(sol):.3f}), estimator total mean "
          f"{np.mean(tot):.3f}, reprocess wall mean {np.mean(wall):.3f}  (targets on one core: "
          f"wall <= 1, solve <= 0.4; these ran with --jobs {ARGS.jobs} on a shared machine)")
    conv = sum(int(r.get("converged", 0)) for r in ok)
    print(f"  Ceres CONVERGENCE reported by {conv}/{len(ok)} solves")
    return result


# ---------------------------------------------------------------- main

ARGS = None


def main():
    global ARGS
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=20, help="seeds 1..N (20)")
    ap.add_argument("--variant", default="all", choices=["all"] + ALL_ORDER)
    ap.add_argument("--t-begin", type=float, default=None, help="fit window start [s] (config's)")
    ap.add_argument("--t-end", type=float, default=None, help="fit window end [s] (config's)")
    ap.add_argument("--jobs", type=int, default=2, help="parallel subprocesses (2)")
    ap.add_argument("--out", default="/tmp/spinaxis_bench", help="output folder")
    ap.add_argument("--config", default=DEFAULT_CONFIG, help="experiment YAML")
    ap.add_argument("--spinaxis", default=default_spinaxis(), help="the spinaxis executable")
    ap.add_argument("--timeout", type=float, default=1800.0, help="per command [s]")
    ap.add_argument("--reuse-bundles", action="store_true",
                    help="keep bundles already in OUT/bundles (same config and simulator assumed)")
    ARGS = a = ap.parse_args()
    a.spinaxis = os.path.abspath(a.spinaxis) if os.path.sep in a.spinaxis else a.spinaxis
    variants = ALL_ORDER if a.variant == "all" else [a.variant]
    seeds = list(range(1, a.seeds + 1))
    out_root = os.path.abspath(a.out)
    os.makedirs(out_root, exist_ok=True)
    runner = Runner(a)

    # Experiments.
    kinds = []
    for v in variants:
        if VARIANTS[v][0] not in kinds:
            kinds.append(VARIANTS[v][0])
    experiments = {}
    for k in kinds:
        experiments[k] = os.path.abspath(a.config) if k == "clean" else write_fault_experiment(a.config, k, out_root)

    # The commands, exactly (seed 1; other seeds differ only in --seed N and seedN folders).
    print(f"# bench/accuracy.py: {len(seeds)} seeds x {len(variants)} variants, --jobs {a.jobs}, out {out_root}")
    print(f"# {os.uname().nodename}: load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"{os.getloadavg()[2]:.2f} on {os.cpu_count()} cores")
    print("# commands (shown for seed 1; seed N: --seed N and seedN folders; all in "
          f"{os.path.join(out_root, 'commands.txt')}), run from {REPO}:")
    for k in kinds:
        if k != "clean":
            print(f"#   (experiment {experiments[k]} = {a.config} with flight made absolute and\n"
                  f"#    {FAULT_BLOCKS[k].strip().replace(chr(10), ' ')})")
        b = os.path.join(out_root, "bundles", k, "seed1")
        print("  " + cmd_text([a.spinaxis, "simulate", experiments[k], "--out", b, "--seed", "1"]))
    for v in variants:
        b = os.path.join(out_root, "bundles", VARIANTS[v][0], "seed1")
        s = os.path.join(out_root, "solutions", v, "seed1")
        cmd = [a.spinaxis, "reprocess", b, "--out", s]
        if a.t_begin is not None:
            cmd += ["--t-begin", repr(a.t_begin)]
        if a.t_end is not None:
            cmd += ["--t-end", repr(a.t_end)]
        print("  " + cmd_text(cmd + VARIANTS[v][1]))
        print("  " + cmd_text([a.spinaxis, "eval", "--truth", b, "--solution", s, "--json"]))
    sys.stdout.flush()

    t_start = time.monotonic()
    bundles, sim_fail = {}, {}
    with futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        jobs = {pool.submit(simulate, runner, k, s, experiments[k], out_root): (k, s) for k in kinds for s in seeds}
        for fut in futures.as_completed(jobs):
            k, s = jobs[fut]
            bundle, rc, err, wall = fut.result()
            bundles[(k, s)] = bundle
            if rc != 0:
                sim_fail[(k, s)] = f"simulate rc {rc}: {err[:200]}"
    t_sim = time.monotonic() - t_start

    rows, details = [], {}
    with futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        jobs = {}
        for v in variants:
            for s in seeds:
                k = VARIANTS[v][0]
                if (k, s) in sim_fail:
                    rows.append({"variant": v, "seed": s, "status": "failed", "error": sim_fail[(k, s)]})
                    continue
                jobs[pool.submit(solve_and_eval, runner, v, s, bundles[(k, s)], out_root)] = (v, s)
        for fut in futures.as_completed(jobs):
            v, s = jobs[fut]
            try:
                row, det = fut.result()
            except Exception as e:  # a bug here must not hide the other seeds
                row, det = {"variant": v, "seed": s, "status": "failed", "error": f"bench: {e!r}"}, None
            rows.append(row)
            if det:
                details[(v, s)] = det
            print(f"  done {v} seed {s}: {row['status']}"
                  + (f", window RMS {row['axis_rms_deg']:.4f} deg, wall {row['wall_s']:.2f} s" if row["status"] == "ok" else f" ({row['error']})"),
                  flush=True)
    t_all = time.monotonic() - t_start

    rows.sort(key=lambda r: (ALL_ORDER.index(r["variant"]), r["seed"]))
    keys = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    csv_path = os.path.join(out_root, "per_seed.csv")
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    par_path = os.path.join(out_root, "parameters.csv")
    with open(par_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["variant", "seed", "name", "estimate", "sigma", "true", "z"])
        for (v, s), det in sorted(details.items(), key=lambda x: (ALL_ORDER.index(x[0][0]), x[0][1])):
            for p in det["params"]:
                w.writerow([v, s] + list(p))
    with open(os.path.join(out_root, "commands.txt"), "w") as f:
        f.write("\n".join(runner.commands) + "\n")

    results = {}
    for v in variants:
        results[v] = print_variant(v, [r for r in rows if r["variant"] == v], details, len(seeds))

    # Robustness ratios against the clean variant (same seeds, same window).
    clean = results.get("clean")
    if clean is None and any(v in FAULT_VARIANTS for v in variants):
        print("\n(clean variant not run in this invocation: no robustness ratio; run --variant all)")
    if clean is not None:
        fv = [v for v in variants if v in FAULT_VARIANTS]
        if fv:
            print("\n=== robustness: axis RMS of each fault variant / clean, same seeds (target <= 1.5 on the "
                  "window; per segment for diagnosis)")
            names = list(clean["parts"].keys())
            print("  variant     " + "  ".join(f"{n:>18}" for n in names))
            for v in fv:
                r = results.get(v)
                if r is None:
                    print(f"  {v:<10} - (no solved seed)")
                    continue
                cells = []
                for n in names:
                    a, b = r["parts"].get(n), clean["parts"].get(n)
                    if a is None or b is None or not b["rms"] > 0:
                        cells.append(f"{'-':>18}")
                    else:
                        cells.append(f"{a['rms'] / b['rms']:8.3f} ({a['rms']:7.3f})")
                ratio = r["rms"] / clean["rms"]
                print(f"  {v:<10}  " + "  ".join(cells) + f"   window {mark(ratio <= 1.5)}")
    print(f"\nwrote {csv_path}, {par_path}; simulate {t_sim:.1f} s, total {t_all:.1f} s wall; "
          f"load average now {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

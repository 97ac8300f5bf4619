#!/usr/bin/python3
"""The joint estimator's anchor segment solved with scipy.optimize.least_squares (issue #5: the
SciPy time of the same parametric problem).

The same model as estimator/joint_estimator.cc for ONE torque-free piece (the anchor) with the
shared calibration (problems/magnetometer_residual.h, problems/lunar_residuals.h, models/coning.h,
models/vendor_curve.h, models/lunar_sensor.h):

  R_NED_B(t) = C_L Rot_x(phi) Rot_z(alpha) Rot_x(psi),  phi = w_p (t - t_ref) + phi0,
               psi = w_r (t - t_ref) + psi0,  C_L = [L, p, q], p = "up" (NED (0,0,-1)) off L, q = L x p
  b = R^T f_NED,  s = A b (A rows: sensor axes from the mounting),
  m = (I + Bmat) s + c0 + c1 tau + c2 tau^2 (tau = t - bias_t_ref),  V = PCHIP_Figure19(m)  [V]
  magnetometer residual (V - V_lowpassed) / sigma_axis, on the low-passed decimated samples
  (Blackman windowed sinc, the run's cutoff, half taps and decimation from summary.json, the
  same despiking and weight-0 rules);
  readout residual g = m_B . n_B / |m_B| at t_stamp - clock, sigma_g; lunar angle residual
  wrap(atan2(m . x, m . up) - (pi/2 - lambda) - measured) / sigma;
  priors as BuildProblem: c0 200 mG, c1 0.05 mG/s, c2 1e-3 mG/s^2, b1..b9 0.05, clock 1 ms,
  mu 0.25 deg about the mounting. The motor block is 0 and constant (the low-pass removes it).

Differences from the Ceres problem (stated, not hidden): no Huber losses (SciPy has one loss for
all rows; on clean data nearly no block is beyond the Huber point); the noise sigmas are the joint
solution's final ones (summary.json residuals: per-axis magnetometer RMS, readout RMS with the
estimator's floor; photometer-angle sigmas with the time sigma folded in through the joint
motion's angle rate, as the estimator does); L is parametrised by two tangent coordinates about
the starting L. Jacobian: calibration columns analytic, the 7 motion columns and clock / mu by
forward differences (what a SciPy user writes in an afternoon; no autodiff).

Started from the joint solution's values (summary.json of --solution) perturbed by --perturb
(1: L and alpha 1e-3 rad, rates x (1 + 1e-5), phases 0.01 rad, c0 1 mG, Bmat 1e-3; 0: the joint
solution itself). Prints the solve time, iterations and the axis difference to the joint solution.

Usage: /usr/bin/python3 bench/scipy_joint.py --bundle BUNDLE --solution SOL [--spinaxis EXE]
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
import scipy
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "bench"))
from accuracy import default_spinaxis  # noqa: E402


def upper_median(v):
    """The estimator's Median: element n/2 of the sorted values (upper median for even n)."""
    v = np.sort(np.asarray(v))
    return v[len(v) // 2]


def lowpass_kernel(cutoff_hz, rate_hz, half):
    """estimator/signal.cc LowpassKernel: Blackman-windowed sinc, normalised to unit sum."""
    k = np.arange(-half, half + 1)
    fc = cutoff_hz / rate_hz
    x = 2.0 * fc * k
    sinc = np.where(k == 0, 1.0, np.sin(np.pi * x) / np.where(k == 0, 1.0, np.pi * x))
    r = (k + half) / (2.0 * half)
    w = 0.42 - 0.5 * np.cos(2 * np.pi * r) + 0.08 * np.cos(4 * np.pi * r)
    h = 2.0 * fc * sinc * w
    return h / h.sum()


def unit_n(el, az):
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)


def instrument_axis(lam, mu):
    return np.array([math.cos(lam), math.sin(lam) * math.cos(mu), math.sin(lam) * math.sin(mu)])


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.genfromtxt(path, delimiter=",", skip_header=1, dtype=float, filling_values=np.nan)
    data = np.atleast_2d(data)
    return {h: data[:, i] for i, h in enumerate(header)}


def coning_frame(L):
    L = L / np.linalg.norm(L)
    h2 = L[0] ** 2 + L[1] ** 2
    p = np.array([L[2] * L[0], L[2] * L[1], -h2]) if h2 >= 1e-18 else np.array(
        [L[1] ** 2 + L[2] ** 2, -L[0] * L[1], -L[0] * L[2]])
    p /= np.linalg.norm(p)
    return np.stack([L, p, np.cross(L, p)], axis=1)


def rotxT(angle, v):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([v[:, 0], c * v[:, 1] + s * v[:, 2], c * v[:, 2] - s * v[:, 1]], axis=1)


def body_from_ned(C, alpha, phi, psi, f_ned):
    """R^T f for R = C Rot_x(phi) Rot_z(alpha) Rot_x(psi), row-wise."""
    u = f_ned @ C
    v = rotxT(phi, u)
    ca, sa = math.cos(alpha), math.sin(alpha)
    w = np.stack([ca * v[:, 0] + sa * v[:, 1], -sa * v[:, 0] + ca * v[:, 1], v[:, 2]], axis=1)
    return rotxT(psi, w)


class Problem:
    def __init__(self, a):
        self.t_prep0 = time.perf_counter()
        with open(os.path.join(a.solution, "summary.json")) as f:
            self.summary = summary = json.load(f)
        with open(os.path.join(a.bundle, "flight.yaml")) as f:
            cfg = yaml.safe_load(f)
        opts = summary.get("options", {})
        self.use_readouts = bool(opts.get("use_readout_times", True))
        self.use_lunar_angles = bool(opts.get("use_lunar_angles", True))
        self.use_sensor_angles = (bool(a.sensor_angles) if a.sensor_angles is not None
                                  else bool(opts.get("use_sensor_angles", True)))
        dec = int(opts.get("decimation", 3))
        cutoff = float(opts.get("lowpass_cutoff_hz", 35.0))
        # The lengths the run used (summary.json options since session 11; before, the defaults).
        half = a.half_taps if a.half_taps is not None else int(opts.get("lowpass_half_taps", 100))
        timing_sigma = float(opts.get("readout_timing_sigma_s", 0.001))

        # Anchor piece and its starting values.
        pieces = summary["pieces"]
        k_anchor = [i for i, p in enumerate(pieces) if p.get("anchor")][0]
        anchor = pieces[k_anchor]
        self.ta, self.tb = anchor["t_s"]
        self.t_ref = 0.5 * (self.ta + self.tb)
        self.last_piece = k_anchor == len(pieces) - 1
        self.t0, self.t1 = summary["window_s"]
        trim = summary.get("anchor_trimmed_s", [0.0, 0.0])
        self.bias_t_ref = 0.5 * ((self.ta - trim[0]) + (self.tb + trim[1]))
        if summary.get("dynamic") and "anchor_segment" in summary:
            # The dynamic model's pieces are its 2 s intervals: the torque-free anchor it started
            # from (L.*, motion.*) is summary["anchor_segment"], its bias t_ref bias_t_ref_s.
            self.ta, self.tb = summary["anchor_segment"]["t_s"]
            self.t_ref = float(summary["anchor_segment"]["t_ref_s"])
            self.last_piece = abs(self.tb - self.t1) < 1e-6
            self.bias_t_ref = float(summary["bias_t_ref_s"])
        par = {p["name"]: p["value"] for p in summary["parameters"]}
        el, az = math.radians(par["L.elevation_deg"]), math.radians(par["L.azimuth_deg"])
        Ln = unit_n(el, az)
        self.L0 = np.array([Ln[0], Ln[1], -Ln[2]])  # NED
        motion = [par[n] for n in ("motion.half_cone_rad", "motion.precession_rate_rad_s",
                                   "motion.relative_spin_rate_rad_s", "motion.precession_phase_rad",
                                   "motion.spin_phase_rad")]
        cal = [par[f"bias.{c}_{x}"] for c in ("c0", "c1", "c2") for x in "xyz"]
        cal += [par[f"induced.b{i}"] for i in range(1, 10)]
        self.has_lunar = "clock_s" in par
        lunar = [par.get("clock_s", 0.0), par.get("lunar_mu_rad", 0.0)]
        self.x_joint = np.array([0.0, 0.0] + motion + cal + lunar)
        # Tangent basis at L0.
        e1 = np.cross(self.L0, [0.0, 0.0, 1.0])
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.cross(self.L0, [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        self.E = np.stack([e1, np.cross(self.L0, e1)], axis=1)

        # Mounting.
        inst = cfg["instruments"]
        self.A = np.stack([instrument_axis(math.radians(inst[k]["lambda_deg"]), math.radians(inst[k]["mu_deg"]))
                           for k in ("magnetometer_x", "magnetometer_y", "magnetometer_z")])
        self.lam = math.radians(inst["lunar_sensor"]["lambda_deg"])
        self.mu_config = math.radians(inst["lunar_sensor"]["mu_deg"])
        vc = cfg["magnetometer"]["vendor_calibration"]
        self.field_nodes = np.array(vc["field_mG"], dtype=float)
        self.volt_nodes = np.array(vc["volts"], dtype=float)
        self.curve = PchipInterpolator(self.field_nodes, self.volt_nodes)
        self.slope = self.curve.derivative()

        # Environment along the bundle's trajectory (spinaxis env report, 0.05 s table).
        env = json.loads(subprocess.run([a.spinaxis, "env", "report", os.path.join(a.bundle, "flight.yaml"),
                                         "--step-s", "0.05", "--json"], check=True, capture_output=True,
                                        text=True).stdout)
        rows = env["rows"]
        self.env_t = np.array([r["t_s"] for r in rows])
        fe = np.radians([[r["field_el_deg"], r["field_az_deg"]] for r in rows])
        ftot = np.array([r["field_total_mG"] for r in rows])
        self.env_field_N = unit_n(fe[:, 0], fe[:, 1]) * ftot[:, None]
        me = np.radians([[r["moon_el_deg"], r["moon_az_deg"]] for r in rows])
        self.env_moon_N = unit_n(me[:, 0], me[:, 1])

        # Magnetometer preprocessing (joint_estimator.cc, step 2).
        mag = read_csv(os.path.join(a.bundle, "magnetometer.csv"))
        t = mag["t"]
        n = len(t)
        dt = upper_median(t[1::97] - t[0:-1:97][: len(t[1::97])])
        kernel = lowpass_kernel(cutoff, 1.0 / dt, half)
        bad = np.zeros(n, dtype=bool)
        clean = []
        for ch in ("x_v", "y_v", "z_v"):
            v = mag[ch]
            d = np.zeros(n)
            nb = np.stack([v[0:n - 4], v[1:n - 3], v[3:n - 1], v[4:n]], axis=1)
            d[2:n - 2] = v[2:n - 2] - np.sort(nb, axis=1)[:, 2]
            scale = 1.4826 * upper_median(np.abs(d[2:n - 2:7]))
            out = (v < self.volt_nodes[0]) | (v > self.volt_nodes[-1]) | ~np.isfinite(v)
            flag = out | (np.abs(d) > max(8.0 * scale, 0.02))
            bad |= flag
            c = v.copy()
            idx = np.nonzero(flag)[0]
            idx = idx[(idx >= 2) & (idx + 2 < n)]
            c[idx] = v[idx] - d[idx]
            clean.append(c)
        hh = max(half, 2)
        first = max(int(np.searchsorted(t, self.t0, side="left")), hh)
        idx = np.arange(first, n - hh, dec)
        idx = idx[t[idx] <= self.t1]
        uniform = np.abs(t[idx + half] - t[idx - half] - 2 * half * dt) < 0.5 * dt
        near_bad = np.zeros(len(idx), dtype=bool)
        for j in range(-2, 3):
            near_bad |= bad[idx + j]
        filtered = np.stack([np.convolve(c, kernel[::-1], mode="valid")[idx - half] for c in clean], axis=1)
        weight = (uniform & ~near_bad).astype(float)
        ts = t[idx]
        # The anchor's samples: [ta, start of the next piece) (the last piece: to the end).
        sel = (ts >= self.ta) & ((ts < self.tb) | self.last_piece)
        sel &= weight > 0
        self.t_mag = ts[sel]
        self.v_meas = filtered[sel]
        self.f_ned = self.interp(self.env_field_N, self.t_mag) * np.array([1.0, 1.0, -1.0])
        self.tau = self.t_mag - self.bias_t_ref
        rms_v = summary.get("residuals", {}).get("magnetometer_rms_v", [0.003] * 3)
        self.sigma_v = np.maximum(np.array(rms_v, dtype=float), 1e-4)

        # Lunar data of the anchor.
        def in_anchor(tt):
            return (tt >= self.t0) & (tt <= self.t1) & (tt >= self.ta) & ((tt < self.tb) | self.last_piece)

        ls = read_csv(os.path.join(a.bundle, "lunar_sensor.csv"))
        m = in_anchor(ls["t"])
        self.r_t = ls["t"][m]
        self.r_angle = np.radians(ls["angle_deg"][m])
        self.r_moon = self.interp(self.env_moon_N, self.r_t) * np.array([1.0, 1.0, -1.0])
        spin = abs(motion[2]) + abs(motion[1])
        sigma_g_prior = math.hypot(spin * timing_sigma, 1e-3)
        rr = summary.get("residuals", {}).get("readout_rms_deg")
        self.sigma_g = max(math.radians(rr), 0.25 * sigma_g_prior) if rr is not None else sigma_g_prior
        self.sigma_sensor_angle = math.radians(1.0)
        self.ang_t = np.array([])
        if self.use_lunar_angles and os.path.exists(os.path.join(a.bundle, "lunar_angles.csv")):
            la = read_csv(os.path.join(a.bundle, "lunar_angles.csv"))
            m = in_anchor(la["t"])
            self.ang_t = la["t"][m]
            self.ang_meas = np.radians(la["angle_deg"][m])
            self.ang_moon = self.interp(self.env_moon_N, self.ang_t) * np.array([1.0, 1.0, -1.0])
            sig = np.radians(la["sigma_deg"][m])
            # The time sigma folded in through the joint motion's angle rate over one spin period.
            period = 2 * math.pi / max(abs(motion[2]), 1e-3)
            a1 = self.lunar_geometry(self.x_joint, self.ang_t + period, self.ang_moon, clock=0.0)[2]
            a0 = self.lunar_geometry(self.x_joint, self.ang_t, self.ang_moon, clock=0.0)[2]
            rate = (a1 - a0) / period
            self.ang_sigma = np.hypot(sig, rate * la["sigma_t"][m])
        self.prior_mean = np.zeros(20)
        self.prior_mean[19] = self.mu_config
        self.prior_sigma = np.array([200.0] * 3 + [0.05] * 3 + [1e-3] * 3 + [0.05] * 9 +
                                    [1e-3, math.radians(0.25)])
        if not self.has_lunar:
            self.prior_sigma = self.prior_sigma[:18]
            self.prior_mean = self.prior_mean[:18]
            self.x_joint = self.x_joint[:25]
        self.t_prep = time.perf_counter() - self.t_prep0

    def interp(self, table, tt):
        return np.stack([np.interp(tt, self.env_t, table[:, i]) for i in range(3)], axis=1)

    # ---- model pieces
    def frame(self, x):
        L = self.L0 + self.E @ x[0:2]
        return coning_frame(L)

    def mag_field_sensor(self, x, t, f_ned):
        C = self.frame(x)
        alpha, wp, wr, phi0, psi0 = x[2:7]
        dt = t - self.t_ref
        b = body_from_ned(C, alpha, wp * dt + phi0, wr * dt + psi0, f_ned)
        return b @ self.A.T

    def mag_model(self, x, s):
        c0, c1, c2 = x[7:10], x[10:13], x[13:16]
        G = np.eye(3) + x[16:25].reshape(3, 3)
        return s @ G.T + c0 + np.outer(self.tau, c1) + np.outer(self.tau ** 2, c2)

    def volts(self, m):
        lo, hi = self.field_nodes[0], self.field_nodes[-1]
        mc = np.clip(m, lo, hi)
        v = self.curve(mc)
        dv = np.where((m < lo) | (m > hi), 0.0, self.slope(mc))
        return v, dv

    def lunar_geometry(self, x, t_stamp, moon_ned, clock=None):
        C = self.frame(x)
        alpha, wp, wr, phi0, psi0 = x[2:7]
        clk = x[25] if clock is None and self.has_lunar else (clock or 0.0)
        mu = x[26] if self.has_lunar else self.mu_config
        dt = t_stamp - clk - self.t_ref
        mb = body_from_ned(C, alpha, wp * dt + phi0, wr * dt + psi0, moon_ned)
        c, s = math.cos(mu), math.sin(mu)
        norm = np.linalg.norm(mb, axis=1)
        g = (-s * mb[:, 1] + c * mb[:, 2]) / norm
        angle = np.arctan2(mb[:, 0], c * mb[:, 1] + s * mb[:, 2]) - (math.pi / 2 - self.lam)
        return g, None, angle

    def lunar_residuals(self, x):
        out = []
        if not self.has_lunar:
            return np.array([])
        if len(self.r_t):
            g, _, ang = self.lunar_geometry(x, self.r_t, self.r_moon)
            if self.use_readouts:
                out.append(g / self.sigma_g)
            if self.use_sensor_angles:
                m = np.isfinite(self.r_angle)
                d = ang[m] - self.r_angle[m]
                out.append((d - 2 * math.pi * np.floor((d + math.pi) / (2 * math.pi))) / self.sigma_sensor_angle)
        if len(self.ang_t):
            _, _, ang = self.lunar_geometry(x, self.ang_t, self.ang_moon)
            d = ang - self.ang_meas
            out.append((d - 2 * math.pi * np.floor((d + math.pi) / (2 * math.pi))) / self.ang_sigma)
        return np.concatenate(out) if out else np.array([])

    def residuals(self, x):
        s = self.mag_field_sensor(x, self.t_mag, self.f_ned)
        v, _ = self.volts(self.mag_model(x, s))
        r_mag = ((v - self.v_meas) / self.sigma_v).reshape(-1)
        prior = (x[7:] - self.prior_mean) / self.prior_sigma
        return np.concatenate([r_mag, self.lunar_residuals(x), prior])

    def jacobian(self, x):
        n = len(self.t_mag)
        s = self.mag_field_sensor(x, self.t_mag, self.f_ned)
        m = self.mag_model(x, s)
        v, dv = self.volts(m)
        w = dv / self.sigma_v  # d r_ij / d m_ij
        r_lun = self.lunar_residuals(x)
        nl = len(r_lun)
        npar = len(x)
        J = np.zeros((3 * n + nl + (npar - 7), npar))
        Jm = J[:3 * n].reshape(n, 3, npar)
        for j in range(3):
            Jm[:, j, 7 + j] = w[:, j]
            Jm[:, j, 10 + j] = w[:, j] * self.tau
            Jm[:, j, 13 + j] = w[:, j] * self.tau ** 2
            for k in range(3):
                Jm[:, j, 16 + 3 * j + k] = w[:, j] * s[:, k]
        # Motion columns by forward differences (magnetometer and lunar rows); clock, mu: lunar rows.
        steps = [1e-7, 1e-7, 1e-7, 1e-8, 1e-8, 1e-7, 1e-7]
        r0_mag = ((v - self.v_meas) / self.sigma_v).reshape(-1)
        for c, h in enumerate(steps):
            xp = x.copy()
            xp[c] += h
            sp = self.mag_field_sensor(xp, self.t_mag, self.f_ned)
            vp, _ = self.volts(self.mag_model(xp, sp))
            J[:3 * n, c] = (((vp - self.v_meas) / self.sigma_v).reshape(-1) - r0_mag) / h
            if nl:
                J[3 * n:3 * n + nl, c] = (self.lunar_residuals(xp) - r_lun) / h
        if self.has_lunar and nl:
            for c, h in ((25, 1e-7), (26, 1e-7)):
                xp = x.copy()
                xp[c] += h
                J[3 * n:3 * n + nl, c] = (self.lunar_residuals(xp) - r_lun) / h
        for i in range(npar - 7):
            J[3 * n + nl + i, 7 + i] = 1.0 / self.prior_sigma[i]
        return J

    def axis_ned(self, x, t):
        C = self.frame(x)
        alpha, wp, _, phi0, _ = x[2:7]
        phi = wp * (t - self.t_ref) + phi0
        return (math.cos(alpha) * C[:, 0][None, :] + math.sin(alpha) *
                (np.cos(phi)[:, None] * C[:, 1][None, :] + np.sin(phi)[:, None] * C[:, 2][None, :]))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bundle", required=True, help="flight bundle (simulated)")
    ap.add_argument("--solution", required=True, help="joint solution folder of the same bundle and window")
    ap.add_argument("--spinaxis", default=default_spinaxis())
    ap.add_argument("--method", default="trf", choices=["trf", "lm"])
    ap.add_argument("--perturb", type=float, default=1.0, help="start = joint solution + this x the steps above (1)")
    ap.add_argument("--half-taps", type=int, default=None,
                    help="low-pass half length (default: the run's, summary.json options.lowpass_half_taps)")
    ap.add_argument("--sensor-angles", type=int, default=None,
                    help="0/1: override the solution's use_sensor_angles (default: as summary.json options)")
    ap.add_argument("--fix-calibration", action="store_true",
                    help="hold the calibration (and clock, mu) at the joint values: only L and the motion free "
                         "(the anchor's conditional problem; with drifting pieces the joint calibration is also "
                         "shaped by their data, so the free problem's optimum differs from the joint's)")
    ap.add_argument("--json", action="store_true", help="print one JSON line at the end")
    a = ap.parse_args()
    p = Problem(a)
    x0 = p.x_joint.copy()
    f = a.perturb
    step = np.zeros_like(x0)
    step[0:3] = 1e-3
    step[5:7] = 0.01
    step[7:10] = 1.0
    step[16:25] = 1e-3
    x0 = x0 + f * step
    x0[3] *= 1 + f * 1e-5
    x0[4] *= 1 + f * 1e-5
    print(f"scipy_joint: SciPy {scipy.__version__}, NumPy {np.__version__}; anchor piece "
          f"{p.ta:.2f}-{p.tb:.2f} s (t_ref {p.t_ref:.2f} s, bias t_ref {p.bias_t_ref:.2f} s), "
          f"{len(p.t_mag)} magnetometer samples x 3, {len(p.r_t)} readouts, {len(p.ang_t)} photometer angles, "
          f"{len(x0)} parameters ({'7 free: calibration held' if a.fix_calibration else 'all free'}); preprocessing {p.t_prep:.3f} s (not timed below)")
    print(f"  start: the joint solution perturbed x{f:g}; method {a.method}, x_scale='jac', "
          f"jac = analytic calibration + forward-difference motion columns")
    free = np.arange(7) if a.fix_calibration else np.arange(len(x0))
    if a.fix_calibration:
        x0[7:] = p.x_joint[7:]
    x_full = x0.copy()

    def fun(z):
        x_full[free] = z
        return p.residuals(x_full)

    def jac(z):
        x_full[free] = z
        return p.jacobian(x_full)[:, free]

    t0 = time.perf_counter()
    res = least_squares(fun, x0[free], jac=jac, method=a.method, x_scale="jac",
                        ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=200)
    t_solve = time.perf_counter() - t0
    x_full[free] = res.x
    res.x = x_full.copy()
    # Axis difference to the joint solution over the anchor (attitude.csv).
    att = read_csv(os.path.join(a.solution, "attitude.csv"))
    m = (att["t"] >= p.ta) & (att["t"] <= p.tb)
    tt = att["t"][m]
    joint_axis_N = unit_n(np.radians(att["axis_el_deg"][m]), np.radians(att["axis_az_deg"][m]))
    ax = p.axis_ned(res.x, tt)
    ax_N = np.stack([ax[:, 0], ax[:, 1], -ax[:, 2]], axis=1)
    ang = np.degrees(np.arccos(np.clip(np.sum(ax_N * joint_axis_N, axis=1), -1, 1)))
    ax0 = p.axis_ned(x0, tt)
    ang0 = np.degrees(np.arccos(np.clip(np.sum(np.stack([ax0[:, 0], ax0[:, 1], -ax0[:, 2]], axis=1)
                                               * joint_axis_N, axis=1), -1, 1)))
    cost_joint = 0.5 * np.sum(p.residuals(p.x_joint) ** 2)
    njev = res.njev if res.njev is not None else res.nfev
    print(f"  solve: {t_solve:.3f} s wall, {res.nfev} residual evaluations, {njev} Jacobians "
          f"(iterations), status {res.status} ({res.message})")
    print(f"  cost: start {0.5 * np.sum(p.residuals(x0) ** 2):.6g}, final {res.cost:.6g}, "
          f"at the joint solution {cost_joint:.6g} (same residuals, this script's weights)")
    print(f"  axis vs the joint solution over the anchor: start RMS {math.sqrt(np.mean(ang0 ** 2)):.4f} deg; "
          f"final RMS {math.sqrt(np.mean(ang ** 2)):.5f} deg, max {ang.max():.5f} deg ({len(tt)} epochs)")
    if a.json:
        print(json.dumps({"solve_s": t_solve, "nfev": res.nfev, "njev": njev, "status": int(res.status),
                          "axis_diff_rms_deg": math.sqrt(np.mean(ang ** 2)), "axis_diff_max_deg": float(ang.max()),
                          "samples": int(len(p.t_mag)), "parameters": int(len(free)),
                          "anchor_s": [p.ta, p.tb], "cost": float(res.cost), "cost_joint": float(cost_joint)}))


if __name__ == "__main__":
    main()

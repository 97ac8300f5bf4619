// \brief The joint estimator, first version (see joint_estimator.h).
#include "estimator/joint_estimator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <ceres/ceres.h>

#include "estimator/environment.h"
#include "estimator/joint_data.h"
#include "estimator/joint_dynamic.h"
#include "estimator/joint_init.h"
#include "estimator/preprocess.h"
#include "estimator/signal.h"
#include "estimator/solution_output.h"
#include "estimator/version.h"
#include "models/coning.h"
#include "models/errors.h"
#include "models/lunar_sensor.h"
#include "problems/continuity_residual.h"
#include "problems/lunar_residuals.h"
#include "problems/magnetometer_residual.h"
#include "problems/prior_residuals.h"

namespace spinaxis {
namespace {

constexpr int kMaxLowpassHalfTaps = 10000;  // 60 s of kernel at 333/s, 10 s at 2000/s

using joint_detail::FitData;
using joint_detail::FitSample;
using joint_detail::Clock;
using joint_detail::Readout;
using joint_detail::Seconds;

constexpr int kBatch = 16;

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// One piece of the piecewise coning model: a torque-free closed form over [t_begin, t_end).
struct Blocks {
  std::vector<SegmentBlocks> pieces;  // in time order, contiguous
  CalibrationBlocks cal;
};

// Index ranges of the data of each piece.
struct PieceData {
  size_t mag_begin = 0, mag_end = 0;  // data.mag
  std::vector<size_t> readouts, angles;
};

std::vector<PieceData> AssignData(const FitData& data, const std::vector<SegmentBlocks>& pieces) {
  std::vector<PieceData> out(pieces.size());
  auto piece_of = [&](double t) {
    size_t k = 0;
    while (k + 1 < pieces.size() && t >= pieces[k + 1].t_begin_s) ++k;
    return k;
  };
  for (size_t k = 0; k < pieces.size(); ++k) {
    auto lo = std::lower_bound(data.mag.begin(), data.mag.end(), pieces[k].t_begin_s,
                               [](const FitSample& f, double t) { return f.s.t_s < t; });
    auto hi = k + 1 < pieces.size()
                  ? std::lower_bound(data.mag.begin(), data.mag.end(), pieces[k + 1].t_begin_s,
                                     [](const FitSample& f, double t) { return f.s.t_s < t; })
                  : data.mag.end();
    out[k].mag_begin = static_cast<size_t>(lo - data.mag.begin());
    out[k].mag_end = static_cast<size_t>(hi - data.mag.begin());
  }
  for (size_t i = 0; i < data.readouts.size(); ++i) out[piece_of(data.readouts[i].t_s)].readouts.push_back(i);
  for (size_t i = 0; i < data.angles.size(); ++i) out[piece_of(data.angles[i].t_s)].angles.push_back(i);
  return out;
}

// Which parts of the model a problem holds.
struct ProblemScope {
  std::vector<char> piece_data;   // add the data residuals of piece k
  std::vector<char> piece_join;   // piece k takes part in the joins (without its data)
  std::vector<char> piece_free;   // piece k's blocks are variables (else constant if present)
  bool calibration_free = true;
  int stride = 1;                 // every stride-th magnetometer batch
};

// Build the Ceres problem (see ProblemScope). Continuity and drift residuals join consecutive
// pieces of which at least one is free and both are in the problem.
void BuildProblem(const FitData& data, const std::vector<PieceData>& assign, const JointOptions& o,
                  const FlightConfig& config, const ProblemScope& scope, Blocks* b,
                  ceres::Problem* problem) {
  const size_t np = b->pieces.size();
  std::vector<char> present(np, 0);
  for (size_t k = 0; k < np; ++k) present[k] = scope.piece_data[k] || scope.piece_join[k];
  for (size_t k = 0; k < np; ++k) {
    if (!scope.piece_data[k]) continue;
    SegmentBlocks& seg = b->pieces[k];
    MagnetometerChainConstants constants = data.constants;
    if (k < data.piece_sigma.size()) constants.sigma = data.piece_sigma[k];
    constants.segment_t_ref_s = seg.t_ref_s;
    constants.bias_t_ref_s = b->cal.bias_t_ref_s;
    constants.motor_t_ref_s = b->cal.motor_t_ref_s;
    const PieceData& pd = assign[k];
    size_t batch_index = 0;
    for (size_t i0 = pd.mag_begin; i0 < pd.mag_end; i0 += kBatch, ++batch_index) {
      if (batch_index % static_cast<size_t>(scope.stride) != 0) continue;
      std::array<MagnetometerResidualSample, kBatch> batch;
      bool any = false;
      for (int i = 0; i < kBatch; ++i) {
        if (i0 + i < pd.mag_end) {
          batch[i] = data.mag[i0 + i].s;
        } else {  // padding inside the piece: a weight-0 copy
          batch[i] = data.mag[pd.mag_end - 1].s;
          batch[i].weight = 0.0;
        }
        any = any || batch[i].weight > 0.0;
      }
      if (!any) continue;
      // Robust per batch (3 kBatch rows): quadratic up to 3 sigma RMS per row, so that a piece
      // the model cannot follow does not drag the shared calibration and its neighbours.
      problem->AddResidualBlock(
          new MagnetometerBatchCost<kBatch>(batch, constants),
          new ceres::HuberLoss(3.0 * std::sqrt(3.0 * kBatch)), seg.L_NED.data(), seg.motion.data(), b->cal.bias.data(), b->cal.induced.data(),
          b->cal.motor.data());
    }
    for (size_t ri : pd.readouts) {
      const Readout& r = data.readouts[ri];
      if (o.use_readout_times) {
        problem->AddResidualBlock(
            LunarReadoutResidual::Create(DiagonalNoise<1>::FromSigma(data.readout_sigma_g), r.t_s,
                                         r.moon_NED, data.lunar_lambda_rad, seg.t_ref_s),
            new ceres::HuberLoss(3.0), seg.L_NED.data(), seg.motion.data(), b->cal.clock.data(),
            b->cal.lunar_mu.data());
      }
      if (o.use_sensor_angles && std::isfinite(r.angle_rad)) {
        problem->AddResidualBlock(
            LunarAngleResidual::Create(DiagonalNoise<1>::FromSigma(r.sigma_angle_rad), r.t_s,
                                       r.angle_rad, r.moon_NED, data.lunar_lambda_rad, seg.t_ref_s),
            new ceres::HuberLoss(3.0), seg.L_NED.data(), seg.motion.data(), b->cal.clock.data(),
            b->cal.lunar_mu.data());
      }
    }
    if (o.use_lunar_angles) {
      for (size_t ai : pd.angles) {
        const Readout& r = data.angles[ai];
        problem->AddResidualBlock(
            LunarAngleResidual::Create(DiagonalNoise<1>::FromSigma(r.sigma_angle_rad), r.t_s,
                                       r.angle_rad, r.moon_NED, data.lunar_lambda_rad, seg.t_ref_s),
            new ceres::HuberLoss(3.0), seg.L_NED.data(), seg.motion.data(), b->cal.clock.data(),
            b->cal.lunar_mu.data());
      }
    }
  }
  // Joins between consecutive pieces: attitude continuity and the drift prior.
  const ConingDriftResidual::Densities densities{o.drift_L_sigma_rad_per_sqrt_s,
                                                 o.drift_half_cone_sigma_rad_per_sqrt_s,
                                                 o.drift_rate_sigma_rad_s_per_sqrt_s};
  for (size_t k = 0; k + 1 < np; ++k) {
    if (!(present[k] && present[k + 1])) continue;
    if (!(scope.piece_free[k] || scope.piece_free[k + 1])) continue;
    SegmentBlocks& a = b->pieces[k];
    SegmentBlocks& c = b->pieces[k + 1];
    problem->AddResidualBlock(
        AttitudeContinuityResidual::Create(a.t_end_s, a.t_ref_s, c.t_ref_s,
                                           DegToRad(o.continuity_sigma_deg)),
        nullptr, a.L_NED.data(), a.motion.data(), c.L_NED.data(), c.motion.data());
    const double dt = 0.5 * ((a.t_end_s - a.t_begin_s) + (c.t_end_s - c.t_begin_s));
    problem->AddResidualBlock(ConingDriftResidual::Create(dt, densities), nullptr, a.L_NED.data(),
                              a.motion.data(), c.L_NED.data(), c.motion.data());
  }
  for (size_t k = 0; k < np; ++k) {
    if (!present[k] || !problem->HasParameterBlock(b->pieces[k].L_NED.data())) continue;
    problem->SetManifold(b->pieces[k].L_NED.data(), new ceres::SphereManifold<3>());
    if (!scope.piece_free[k]) {
      problem->SetParameterBlockConstant(b->pieces[k].L_NED.data());
      problem->SetParameterBlockConstant(b->pieces[k].motion.data());
    }
  }
  if (scope.calibration_free) joint_detail::AddCalibrationPriors(o, config, &b->cal, problem);
  if (!scope.calibration_free) {
    for (double* blk : {b->cal.bias.data(), b->cal.induced.data(), b->cal.clock.data(),
                        b->cal.lunar_mu.data()})
      if (problem->HasParameterBlock(blk)) problem->SetParameterBlockConstant(blk);
  }
  if (problem->HasParameterBlock(b->cal.motor.data())) problem->SetParameterBlockConstant(b->cal.motor.data());
}

ConingParams<double> PieceConing(const SegmentBlocks& s) {
  return ConingFromBlocks(s.L_NED.data(), s.motion.data(), s.t_ref_s);
}

// The piece holding time t (pieces contiguous, in time order).
size_t PieceAt(const std::vector<SegmentBlocks>& pieces, double t) {
  size_t k = 0;
  while (k + 1 < pieces.size() && t >= pieces[k + 1].t_begin_s) ++k;
  return k;
}

// The same motion re-expressed about another reference time (phases advanced).
SegmentBlocks Continued(const SegmentBlocks& from, double t_begin, double t_end) {
  SegmentBlocks s = from;
  s.t_begin_s = t_begin;
  s.t_end_s = t_end;
  s.t_ref_s = 0.5 * (t_begin + t_end);
  const double dt = s.t_ref_s - from.t_ref_s;
  s.motion[3] = WrapPi(from.motion[3] + from.motion[1] * dt);
  s.motion[4] = WrapPi(from.motion[4] + from.motion[2] * dt);
  return s;
}

// Per-axis RMS of the unweighted magnetometer error [V] over the used samples of every piece,
// evaluated through the residual functor itself (one model, one code path).
Eigen::Vector3d MagResidualRms(const FitData& data, const std::vector<PieceData>& assign,
                               const Blocks& b, int only_piece = -1) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  size_t count = 0;
  for (size_t k = 0; k < b.pieces.size(); ++k) {
    if (only_piece >= 0 && static_cast<int>(k) != only_piece) continue;
    MagnetometerChainConstants c = data.constants;
    c.segment_t_ref_s = b.pieces[k].t_ref_s;
    c.bias_t_ref_s = b.cal.bias_t_ref_s;
    c.motor_t_ref_s = b.cal.motor_t_ref_s;
    for (size_t i0 = assign[k].mag_begin; i0 < assign[k].mag_end; i0 += kBatch) {
      std::array<MagnetometerResidualSample, kBatch> batch;
      for (int i = 0; i < kBatch; ++i) {
        batch[i] = data.mag[std::min(i0 + i, assign[k].mag_end - 1)].s;
        if (i0 + i >= assign[k].mag_end) batch[i].weight = 0.0;
      }
      const MagnetometerBatchResidual<kBatch> f(batch, c);
      std::array<double, 3 * kBatch> e;
      f(b.pieces[k].L_NED.data(), b.pieces[k].motion.data(), b.cal.bias.data(),
        b.cal.induced.data(), b.cal.motor.data(), e.data());
      for (int i = 0; i < kBatch; ++i) {
        if (batch[i].weight == 0.0) continue;
        for (int j = 0; j < 3; ++j) sum(j) += e[3 * i + j] * e[3 * i + j];
        ++count;
      }
    }
  }
  return (sum / static_cast<double>(std::max<size_t>(count, 1))).cwiseSqrt();
}


// The pieces of the window cut at `cuts` (t0, boundaries..., t1): [anchor_t0, anchor_t1) one
// piece, every other part of a segment cut into pieces of at most piece_s. *anchor: its index.
std::vector<SegmentBlocks> PieceLayout(const std::vector<double>& cuts, double anchor_t0,
                                       double anchor_t1, double piece_s, size_t* anchor) {
  std::vector<double> edges = cuts;
  edges.push_back(anchor_t0);
  edges.push_back(anchor_t1);
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end(),
                          [](double x, double y) { return std::abs(x - y) < 1e-9; }),
              edges.end());
  std::vector<SegmentBlocks> pieces;
  for (size_t s = 0; s + 1 < edges.size(); ++s) {
    const double len = edges[s + 1] - edges[s];
    const bool is_anchor = std::abs(edges[s] - anchor_t0) < 1e-9;
    const int count = is_anchor ? 1 : std::max(1, static_cast<int>(std::ceil(len / piece_s - 1e-9)));
    for (int k = 0; k < count; ++k) {
      SegmentBlocks p;
      p.t_begin_s = edges[s] + len * k / count;
      p.t_end_s = edges[s] + len * (k + 1) / count;
      p.t_ref_s = 0.5 * (p.t_begin_s + p.t_end_s);
      if (is_anchor) *anchor = pieces.size();
      pieces.push_back(p);
    }
  }
  return pieces;
}

// RMS over axes and samples of the magnetometer error of `piece` in [ta, tb), in units of the
// per-axis sigma of data.constants [-]; NaN when no used sample lies there.
double NormalisedMagRms(const FitData& data, const SegmentBlocks& piece, const CalibrationBlocks& cal,
                        double ta, double tb) {
  MagnetometerChainConstants c = data.constants;
  c.segment_t_ref_s = piece.t_ref_s;
  c.bias_t_ref_s = cal.bias_t_ref_s;
  c.motor_t_ref_s = cal.motor_t_ref_s;
  auto lo = std::lower_bound(data.mag.begin(), data.mag.end(), ta,
                             [](const FitSample& f, double t) { return f.s.t_s < t; });
  auto hi = std::lower_bound(data.mag.begin(), data.mag.end(), tb,
                             [](const FitSample& f, double t) { return f.s.t_s < t; });
  double sum = 0.0;
  size_t count = 0;
  std::array<MagnetometerResidualSample, 1> one;
  for (auto it = lo; it != hi; ++it) {
    if (it->s.weight == 0.0) continue;
    one[0] = it->s;
    const MagnetometerBatchResidual<1> f(one, c);
    std::array<double, 3> e;
    f(piece.L_NED.data(), piece.motion.data(), cal.bias.data(), cal.induced.data(), cal.motor.data(),
      e.data());
    for (int j = 0; j < 3; ++j) sum += std::pow(e[j] / c.sigma(j), 2);
    count += 3;
  }
  return count == 0 ? NAN : std::sqrt(sum / static_cast<double>(count));
}

}  // namespace

void JointOptions::Check() const {
  auto fail = [](const std::string& what) { throw InputError("joint estimator options: " + what); };
  if (!(output_rate_hz > 0.0 && output_rate_hz <= 1000.0)) fail("output_rate_hz must be in (0, 1000]");
  if (decimation < 0 || decimation > 100) fail("decimation must be in [1, 100], or 0 (auto)");
  if (!(lowpass_cutoff_hz > 0.0)) fail("lowpass_cutoff_hz must be > 0");
  if (lowpass_half_taps < 0 || lowpass_half_taps > kMaxLowpassHalfTaps)
    fail("lowpass_half_taps must be in [1, " + std::to_string(kMaxLowpassHalfTaps) + "], or 0 (auto)");
  if (!(readout_timing_sigma_s > 0.0)) fail("readout_timing_sigma_s must be > 0");
  if (!(sensor_angle_sigma_deg > 0.0)) fail("sensor_angle_sigma_deg must be > 0");
  if (hypotheses < 1) fail("hypotheses must be >= 1");
  if (hypotheses_full < 1) fail("hypotheses_full must be >= 1");
  if (!(drift_piece_s >= 0.5)) fail("drift_piece_s must be >= 0.5 s");
  if (!(anchor_block_s >= 0.5)) fail("anchor_block_s must be >= 0.5 s");
  if (!(misfit_limit >= 1.0)) fail("misfit_limit must be >= 1");
  if (!(dynamic_node_s >= 0.2 && dynamic_node_s <= 60.0)) fail("dynamic_node_s must be in [0.2, 60] s");
  if (!(dynamic_step_s >= 1e-3 && dynamic_step_s <= 0.5)) fail("dynamic_step_s must be in [0.001, 0.5] s");
  if (!(dynamic_step_turn_rad >= 0.0 && dynamic_step_turn_rad <= 1.0))
    fail("dynamic_step_turn_rad must be in [0, 1] rad");
  if (dynamic_jacobian_step_factor < 1 || dynamic_jacobian_step_factor > 8)
    fail("dynamic_jacobian_step_factor must be in [1, 8]");
  if (!(interval_loss_factor >= 0.0 && std::isfinite(interval_loss_factor))) fail("interval_loss_factor must be finite and >= 0");
  if (!(covariance_cluster_s >= 0.0 && covariance_cluster_s <= 60.0)) fail("covariance_cluster_s must be in [0, 60] s");
  if (!(dynamic_h_sigma_rad_s_per_sqrt_s > 0.0 && std::isfinite(dynamic_h_sigma_rad_s_per_sqrt_s)))
    fail("dynamic_h_sigma_rad_s_per_sqrt_s must be finite and > 0");
  if (!(dynamic_n_sigma_rad_s_per_sqrt_s > 0.0 && std::isfinite(dynamic_n_sigma_rad_s_per_sqrt_s)))
    fail("dynamic_n_sigma_rad_s_per_sqrt_s must be finite and > 0");
  if (dynamic_grow_window < 1 || dynamic_grow_stride < 1) fail("dynamic_grow_window and _stride must be >= 1");
  if (!(aero_scale_prior_sigma > 0.0) || !(aero_curvature_prior_sigma > 0.0) || !(aero_damping_prior_sigma_s > 0.0))
    fail("the aero prior sigmas must be > 0");
  if (!(inertia_asymmetry_prior_sigma > 0.0 && inertia_asymmetry_prior_sigma <= 0.5))
    fail("inertia_asymmetry_prior_sigma must be in (0, 0.5]");
  if (!(dynamic_log_torque_sigma_per_sqrt_s > 0.0 && std::isfinite(dynamic_log_torque_sigma_per_sqrt_s)) ||
      !(dynamic_log_torque_prior_sigma > 0.0 && std::isfinite(dynamic_log_torque_prior_sigma)))
    fail("dynamic_log_torque_sigma_per_sqrt_s and dynamic_log_torque_prior_sigma must be finite and > 0");
  if (!(anchor_trim_factor == 0.0 || anchor_trim_factor >= 1.0))
    fail("anchor_trim_factor must be 0 (off) or >= 1");
  if (!(drift_L_sigma_rad_per_sqrt_s > 0.0) || !(drift_half_cone_sigma_rad_per_sqrt_s > 0.0) ||
      !(drift_rate_sigma_rad_s_per_sqrt_s > 0.0) || !(continuity_sigma_deg > 0.0))
    fail("drift and continuity sigmas must be > 0");
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (!(clock_prior_sigma_s > 0.0) || !(lunar_mu_prior_sigma_deg > 0.0) ||
      !(induced_prior_sigma > 0.0) || !(bias_rate_prior_sigma_mG_per_s > 0.0) ||
      !(bias_accel_prior_sigma_mG_per_s2 > 0.0))
    fail("prior sigmas must be > 0");
  if (t_begin_s >= 0.0 && t_end_s >= 0.0 && !(t_end_s > t_begin_s)) fail("t_end_s must be > t_begin_s");
}

int EffectiveDecimation(const JointOptions& o, double sample_rate_hz) {
  return o.decimation > 0 ? o.decimation : SamplesAtRate(3, sample_rate_hz, 100000);
}

int EffectiveLowpassHalfTaps(const JointOptions& o, double sample_rate_hz) {
  return o.lowpass_half_taps > 0 ? o.lowpass_half_taps : SamplesAtRate(100, sample_rate_hz, kMaxLowpassHalfTaps);
}

namespace {

// fit_failed also where the lunar readouts misfit: their out-of-plane RMS above 1.5x the nominal
// (readout_timing_sigma_s x the axial rate, the median over the pieces), where the fit used them
// (readouts_used). The flights followed give 0.45-0.5x (0.67-1.40 deg at spin periods of
// 0.25-0.12 s); the 51-90 s window, whose magnetometer residuals the fallback brought to 0.3% of
// the data's spread with the attitude 3.4 deg off (the magnetometer does not see a rotation about
// the field), 1.9x. Without the readout times the clock offset is only the photometer angles' and
// its prior's (~1 ms) and the readouts are a check, not a fit: clean seed 11 with the photometer
// angles alone, 0.003 deg with its clock 2.3 ms off, had been flagged for readouts 5.1 deg out of
// plane.
void FlagReadoutMisfit(const JointOptions& o, JointSolution* sol) {
  if (sol->readouts_used < 10 || sol->pieces.empty() || !std::isfinite(sol->readout_rms_deg)) return;
  std::vector<double> rates;
  for (const SegmentBlocks& p : sol->pieces) rates.push_back(std::abs(p.motion[1] + p.motion[2]));
  std::nth_element(rates.begin(), rates.begin() + rates.size() / 2, rates.end());
  const double nominal_deg = RadToDeg(o.readout_timing_sigma_s * rates[rates.size() / 2]);
  if (sol->readout_rms_deg > 1.5 * nominal_deg) sol->fit_failed = true;
}

}  // namespace

JointSolution SolveJoint(const FlightBundle& bundle, const JointOptions& o) {
  const auto t_start = Clock::now();
  o.Check();
  JointSolution sol;
  joint_detail::StageClock stage(&sol.stage_seconds);
  const FlightConfig& config = bundle.config;
  std::shared_ptr<const Trajectory> trajectory = BundleTrajectory(bundle);
  const Environment env(config, trajectory);
  const MagnetometerSamples& mag = bundle.magnetometer;
  if (mag.size() < 1000) throw InputError("joint estimator: fewer than 1000 magnetometer samples");

  double t0 = o.t_begin_s >= 0.0 ? o.t_begin_s : config.segments.window.start_s;
  double t1 = o.t_end_s >= 0.0 ? o.t_end_s : config.segments.window.end_s;
  t0 = std::max({t0, mag.t_s.front(), trajectory->StartTime()});
  t1 = std::min({t1, mag.t_s.back(), trajectory->EndTime()});
  if (!(t1 - t0 > 5.0))
    throw InputError("joint estimator: the fit window [" + std::to_string(t0) + ", " +
                     std::to_string(t1) + "] s holds less than 5 s of magnetometer data");
  sol.t_begin_s = t0;
  sol.t_end_s = t1;
  const EnvironmentTable env_table(env, std::max(t0 - 1.0, trajectory->StartTime()),
                                   std::min(t1 + 1.0, trajectory->EndTime()), 0.05);

  // ---- Magnetometer preprocessing: validity, despiking, low-pass, decimation. ----
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  std::vector<double> dts;
  for (size_t i = 1; i < mag.size(); i += 97) dts.push_back(mag.t_s[i] - mag.t_s[i - 1]);
  const double dt = Median(dts);
  double f_line_hz = 50.0;  // the motor line: the config's frequency, else the report's ~50 Hz
  if (config.magnetometer.motor_interference && config.magnetometer.motor_interference->frequency_hz > 0.0)
    f_line_hz = config.magnetometer.motor_interference->frequency_hz;
  // Dropped rows (estimator/signal.h: FillGaps) filled from a local fit, so that a dropout no
  // longer costs every sample whose low-pass reaches it (2% dropouts in runs of ~10 rows had
  // rejected a third of the fit samples, now 14%); a fit sample within kNearFilled rows of a
  // filled one is rejected (there the fill's error enters with the kernel's large central
  // weights). Measured fill errors (seed 1 against the same flight without dropouts): 0.003,
  // 0.003, 0.004 V RMS per axis on gaps of 1-4 rows, 0.003-0.007 V on 9-16 rows, up to 0.03 V on
  // 17-40 rows; so gaps beyond kMaxFilledGap rows are only bridged, and every sample whose
  // low-pass reaches one is rejected, as are those over times off one grid.
  // The fit is made on the field through the vendor curve [mG], where the line is a sinusoid of
  // constant amplitude (in volts the curve's slope modulates it at the spin rate); without the
  // spin in the fit's model the lateral channels' fills missed by 0.02-0.03 V RMS.
  constexpr int kMaxFilledGap = 16, kNearFilled = 15;
  std::vector<std::vector<double>> field_mG = {mag.x_v, mag.y_v, mag.z_v};
  for (std::vector<double>& ch : field_mG) {
    VendorCurveInverseMemo memo(curve);  // the telemetry's quantised volts
    for (double& v : ch) v = memo.FieldFromVolts(v);
  }
  GapFilledSeries grid = FillGaps(mag.t_s, field_mG, dt, f_line_hz, kMaxFilledGap, 5.0);
  {
    // The present rows (in order: neither filled nor bridged) keep their volts; the others go
    // back through the curve.
    size_t i = 0;
    const std::vector<const std::vector<double>*> volts = {&mag.x_v, &mag.y_v, &mag.z_v};
    for (size_t j = 0; j < grid.t_s.size(); ++j) {
      const bool present = !grid.filled[j] && !grid.unfilled[j];
      for (int c = 0; c < 3; ++c)
        grid.values[c][j] = present ? (*volts[c])[i] : curve.VoltsFromField(grid.values[c][j]);
      if (present) ++i;
    }
  }
  const std::vector<double>& ts = grid.t_s;
  const std::vector<const std::vector<double>*> channels = {&grid.values[0], &grid.values[1], &grid.values[2]};
  sol.magnetometer_rate_hz = 1.0 / dt;
  sol.decimation = EffectiveDecimation(o, 1.0 / dt);
  sol.lowpass_half_taps = EffectiveLowpassHalfTaps(o, 1.0 / dt);
  const int half = sol.lowpass_half_taps;
  const std::vector<double> kernel = LowpassKernel(o.lowpass_cutoff_hz, 1.0 / dt, half);
  const size_t n = ts.size();
  std::vector<char> bad(n, 0);
  std::vector<std::vector<double>> clean(3);
  // Spikes (estimator/signal.h: DespikeChannel) against the prediction exact for a trend plus
  // the motor line: the line (up to 0.3 V at 6.7 samples per cycle) hides 0.5 V spikes from a
  // median test; the 5.7 Hz spin leaves ~0.01 V in it. Limit: 8 robust sigmas, at least 0.02 V.
  size_t spikes = 0;
  std::vector<char> unexplained = grid.unfilled;
  for (int c = 0; c < 3; ++c) {
    const std::vector<double>& v = *channels[c];
    std::vector<char> invalid(n, 0);
    for (size_t i = 0; i < n; ++i)  // outside the curve's volts (or NaN): FieldFromVolts's out_of_range
      invalid[i] = !(v[i] >= curve.MinVolts() && v[i] <= curve.MaxVolts()) ? 1 : 0;
    DespikedChannel dc = DespikeChannel(v, f_line_hz, dt, invalid, 0.02);
    // A fitted spike leaves an error of about the noise: its neighbours keep their weight
    // (rejecting the fit samples within +-2 of one lost 14% of them to 1% spikes per channel).
    // An invalid value, replaced by its neighbours' median, rejects those within +-2; a cluster
    // the spikes do not explain, left as it is, every sample whose low-pass reaches it.
    for (size_t i = 0; i < n; ++i) {
      bad[i] = bad[i] || invalid[i];
      unexplained[i] = unexplained[i] || (dc.flagged[i] && !invalid[i]);
    }
    spikes += dc.spikes;
    clean[c] = std::move(dc.values);
  }
  std::vector<size_t> unexplained_before(n + 1, 0), filled_before(n + 1, 0);  // counts before each row
  for (size_t i = 0; i < n; ++i) {
    unexplained_before[i + 1] = unexplained_before[i] + (unexplained[i] ? 1 : 0);
    filled_before[i + 1] = filled_before[i] + (grid.filled[i] ? 1 : 0);
  }
  FitData data;
  data.spikes = spikes;
  data.lunar_lambda_rad = config.instruments.lunar_sensor.lambda_rad;
  MagnetometerParams mp;
  mp.lambda_rad = {config.instruments.magnetometer_x.lambda_rad,
                   config.instruments.magnetometer_y.lambda_rad,
                   config.instruments.magnetometer_z.lambda_rad};
  mp.mu_rad = {config.instruments.magnetometer_x.mu_rad, config.instruments.magnetometer_y.mu_rad,
               config.instruments.magnetometer_z.mu_rad};
  data.constants = MagnetometerChainConstants::FromParams(mp, 0.0, Eigen::Vector3d::Constant(0.003));
  auto curves = std::make_shared<std::array<VendorCurve, 3>>(std::array<VendorCurve, 3>{curve, curve, curve});
  data.constants.curves = curves;
  Eigen::Vector3d high_band_sum_mG2 = Eigen::Vector3d::Zero(), high_band_count = Eigen::Vector3d::Zero();
  size_t first = static_cast<size_t>(std::lower_bound(ts.begin(), ts.end(), t0) - ts.begin());
  first = std::max(first, static_cast<size_t>(std::max({half, kNearFilled, 2})));  // the despike window is +-2
  for (size_t i = first; i + std::max({half, kNearFilled, 2}) < n && ts[i] <= t1;
       i += static_cast<size_t>(sol.decimation)) {
    FitSample fs;
    fs.s.t_s = ts[i];
    // Uniform spacing across the kernel support (no unfilled dropout inside it) and no flagged
    // neighbour.
    const bool uniform = std::abs(ts[i + half] - ts[i - half] - 2 * half * dt) < 0.5 * dt;
    bool near_bad = unexplained_before[i + half + 1] != unexplained_before[i - half] ||
                    filled_before[i + kNearFilled + 1] != filled_before[i - kNearFilled];
    for (size_t j = i - 2; j <= i + 2; ++j) near_bad = near_bad || bad[j];
    Eigen::Vector3d filtered = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c)
      for (int k = -half; k <= half; ++k) filtered(c) += kernel[k + half] * clean[c][i + k];
    fs.s.measured = filtered;
    fs.lowpassed_V = filtered;
    fs.s.weight = (uniform && !near_bad) ? 1.0 : 0.0;
    if (fs.s.weight == 0.0) ++data.rejected;
    if (fs.s.weight > 0.0) {  // the band the low-pass removed, in mG through the curve's slope
      for (int c = 0; c < 3; ++c) {
        bool out = false;
        const double m_mG = curve.FieldFromVolts(filtered(c), &out);
        const double slope_V_per_mG =
            (curve.VoltsFromField(m_mG + 1.0) - curve.VoltsFromField(m_mG - 1.0)) / 2.0;
        if (out || !(std::abs(slope_V_per_mG) > 1e-9)) continue;
        const double hp_mG = (clean[c][i] - filtered(c)) / slope_V_per_mG;
        high_band_sum_mG2(c) += hp_mG * hp_mG;
        high_band_count(c) += 1.0;
      }
    }
    const Eigen::Vector3d field_N_mG = env_table.FieldN(fs.s.t_s);
    fs.s.field_NED_mG = NedFromNeu<double>(field_N_mG);
    fs.field_norm_mG = field_N_mG.norm();
    data.mag.push_back(fs);
  }
  if (data.mag.size() < 10 * kBatch) throw InputError("joint estimator: too few magnetometer samples in the window");
  if (o.lowpass_prediction) {
    data.lowpass_kernel = kernel;
    data.raw_dt_s = dt;
  }
  // The fast line (the motor) the low-pass removed after the vendor curve: its amplitude
  // sqrt(2) x RMS of the removed band [mG] (white noise there adds ~0.5 mG in quadrature, a few
  // percent of the report's 27-72 mG); the residual averages the curve over its phase.
  if (o.model_lowpassed_line) {
    for (int c = 0; c < 3; ++c) {
      if (high_band_count(c) > 100.0)
        data.constants.dither_amplitude_mG(c) = std::sqrt(2.0 * high_band_sum_mG2(c) / high_band_count(c));
    }
  }
  sol.lowpassed_line_amplitude_mG = data.constants.dither_amplitude_mG;
  // The averaged curve tabulated once per axis (1 mG rows, PCHIP): the residual then evaluates
  // one curve per axis instead of kDitherPoints (the same prediction to ~1e-6 V).
  if (data.constants.dither_amplitude_mG.maxCoeff() > 0.0) {
    constexpr int kN = MagnetometerChainConstants::kDitherPoints;
    const Eigen::Vector3d a = data.constants.dither_amplitude_mG;
    data.constants.curves = std::make_shared<std::array<VendorCurve, 3>>(std::array<VendorCurve, 3>{
        curve.Dithered(a(0), kN, 1.0), curve.Dithered(a(1), kN, 1.0), curve.Dithered(a(2), kN, 1.0)});
    data.constants.dither_amplitude_mG.setZero();
  }

  // ---- Lunar data in the window. ----
  for (size_t k = 0; k < bundle.lunar_sensor.size(); ++k) {
    const double t = bundle.lunar_sensor.t_s[k];
    if (t < t0 || t > t1) continue;
    Readout r;
    r.t_s = t;
    r.moon_NED = NedFromNeu<double>(env_table.MoonN(t));
    r.angle_rad = bundle.lunar_sensor.angle_rad[k];
    r.sigma_angle_rad = DegToRad(o.sensor_angle_sigma_deg);
    data.readouts.push_back(r);
  }
  if (bundle.lunar_angles) {
    const LunarAngles& la = *bundle.lunar_angles;
    for (size_t k = 0; k < la.size(); ++k) {
      if (la.t_s[k] < t0 || la.t_s[k] > t1) continue;
      Readout r;
      r.t_s = la.t_s[k];
      r.moon_NED = NedFromNeu<double>(env_table.MoonN(r.t_s));
      r.angle_rad = la.angle_rad[k];
      r.sigma_angle_rad = la.sigma_rad[k];  // the time sigma is folded in once the motion is known
      r.sigma_t_s = la.sigma_t_s[k];
      data.angles.push_back(r);
    }
  }

  // ---- Segmentation: the config's boundaries split the window into segments; the longest is
  // the anchor (one torque-free piece); the others drift: pieces of at most drift_piece_s. ----
  std::vector<double> cuts = {t0};
  for (double b : config.segments.boundaries_s)
    if (b > t0 + 1.0 && b < t1 - 1.0) cuts.push_back(b);
  cuts.push_back(t1);
  size_t anchor_segment = 0;
  for (size_t s = 0; s + 1 < cuts.size(); ++s)
    if (cuts[s + 1] - cuts[s] > cuts[anchor_segment + 1] - cuts[anchor_segment]) anchor_segment = s;
  size_t anchor = 0;
  std::vector<SegmentBlocks> pieces =
      PieceLayout(cuts, cuts[anchor_segment], cuts[anchor_segment + 1], o.drift_piece_s, &anchor);
  bool sparse = pieces.size() > 1;
  // The dynamic model where the config says the motion is not torque-free: a window with a
  // drifting segment besides the anchor. A window inside one segment is one torque-free piece
  // (measured, seed 1, 120-200 s: 0.031 deg as one piece, 0.54 deg with the dynamic model, whose
  // torque model no data there constrain).
  const bool dynamics = o.dynamics && pieces.size() > 1;
  std::vector<PieceData> assign = AssignData(data, pieces);

  // ---- Initialisation of the anchor and its hypotheses (coarse solves rank them). ----
  const SegmentBlocks anchor_piece = pieces[anchor];  // a copy: the layout may change
  stage.Mark("preprocess");
  const auto t_solve = Clock::now();
  auto scope_of = [&](size_t n_pieces, size_t an, int stride) {
    ProblemScope sc;
    sc.piece_data.assign(n_pieces, 0);
    sc.piece_join.assign(n_pieces, 0);
    sc.piece_free.assign(n_pieces, 0);
    sc.piece_data[an] = sc.piece_free[an] = 1;
    sc.stride = stride;
    return sc;
  };
  auto anchor_scope = [&](int stride) { return scope_of(pieces.size(), anchor, stride); };
  struct Candidate {
    Blocks b;
    double coarse_cost = INFINITY;
    bool coarse_converged = false;
    double readout_sigma_g = 0.0;  // from its spin rate
    std::string label;
  };
  // The hypotheses' solves end at an accepted step that lowers the cost by less than this (chi^2
  // 0.02): seed 1's best spent its last 2 of 6 iterations on changes of 2e-3 and 6e-6.
  constexpr double kAnchorMinCostChange = 1e-2;
  // The hypotheses' solves on every 16th batch where the dynamic stage refines the anchor (every
  // 8th until session 9: seed 1's anchor 0.59 -> 0.49 s, the benches the same to 3 digits), 8th
  // otherwise.
  const int coarse_stride = dynamics ? 16 : 8;
  // Initialisation on [ta, tb] as the anchor of `lay` (its index an, data as): the ranked
  // hypotheses, each solved on every coarse_stride-th batch; the best hypotheses_full of them on
  // more. The result in *out, its cost returned (INFINITY: nothing usable).
  auto solve_anchor = [&](double ta, double tb, const std::vector<SegmentBlocks>& lay, size_t an,
                          const std::vector<PieceData>& as, Blocks* out) {
    const JointInitResult init = InitialiseSegment(bundle, env, ta, tb);
    std::vector<Candidate> candidates;
    const int tries = std::min<int>(o.hypotheses, static_cast<int>(init.hypotheses.size()));
    for (int h = 0; h < tries; ++h) {
      Candidate c;
      c.b.pieces = lay;
      SegmentBlocks seg = init.hypotheses[h].segment;
      c.b.pieces[an] = Continued(seg, ta, tb);
      c.b.cal = init.hypotheses[h].calibration;
      c.b.cal.motor.fill(0.0);
      c.b.cal.clock[0] = 0.0;
      c.b.cal.lunar_mu[0] = config.instruments.lunar_sensor.mu_rad;
      c.label = init.hypotheses[h].label;
      const SegmentBlocks& a = c.b.pieces[an];
      const double spin = std::abs(a.motion[2]) + std::abs(a.motion[1]);
      c.readout_sigma_g = LunarReadoutResidual::SigmaG(spin, o.readout_timing_sigma_s, 1e-3);
      data.readout_sigma_g = c.readout_sigma_g;
      ceres::Problem coarse;
      BuildProblem(data, as, o, config, scope_of(lay.size(), an, coarse_stride), &c.b, &coarse);
      // At most 15 iterations: the right branch converges in ~6; a wrong one ran to the cap of 60
      // (2 s on the whole window) without ever approaching the right one's cost (measured: 4.5e3
      // against 3.3e5 and 4.1e6 on seed 1). One still above kAbandonFactor x the best coarse cost
      // so far after kAbandonAfter iterations ends there (it keeps that cost for the ranking).
      constexpr int kAbandonAfter = 5;
      constexpr double kAbandonFactor = 10.0;
      double best_coarse = INFINITY;
      for (const Candidate& other : candidates) best_coarse = std::min(best_coarse, other.coarse_cost);
      joint_detail::JointSolverControl control;
      control.min_cost_change = kAnchorMinCostChange;
      if (std::isfinite(best_coarse)) {
        control.abandon_after = kAbandonAfter;
        control.abandon_cost = kAbandonFactor * best_coarse;
      }
      const ceres::Solver::Summary s =
          joint_detail::RunJointSolver(&coarse, std::min(o.max_iterations, 15), false, control);
      if (s.IsSolutionUsable()) c.coarse_cost = s.final_cost;
      c.coarse_converged = s.termination_type == ceres::CONVERGENCE;
      candidates.push_back(std::move(c));
    }
    std::sort(candidates.begin(), candidates.end(),
              [](const Candidate& x, const Candidate& y) { return x.coarse_cost < y.coarse_cost; });
    double best_cost = INFINITY, best_sigma_g = data.readout_sigma_g;
    const int full_tries = std::min<int>(o.hypotheses_full, static_cast<int>(candidates.size()));
    for (int h = 0; h < full_tries; ++h) {
      if (!std::isfinite(candidates[h].coarse_cost)) continue;
      Blocks b = candidates[h].b;
      data.readout_sigma_g = candidates[h].readout_sigma_g;
      ceres::Problem full;
      // The dynamic stage solves all samples again: its anchor is solved on every 8th.
      BuildProblem(data, as, o, config, scope_of(lay.size(), an, dynamics ? 8 : 1), &b, &full);
      double cost = INFINITY;
      if (dynamics && candidates[h].coarse_converged) {
        // The dynamic stage solves the anchor again on its own model, from this one's motion
        // and calibration: a converged coarse solve is taken as it is, its cost evaluated on
        // the full problem (comparable with the others').
        if (!full.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr)) cost = INFINITY;
      } else {
        const ceres::Solver::Summary s = joint_detail::RunJointSolver(&full, o.max_iterations, false);
        if (s.IsSolutionUsable()) cost = s.final_cost;
      }
      if (cost < best_cost) {
        best_cost = cost;
        best_sigma_g = candidates[h].readout_sigma_g;
        *out = b;
        sol.hypothesis = candidates[h].label;
      }
    }
    data.readout_sigma_g = best_sigma_g;  // the chosen hypothesis's
    sol.hypotheses_tried += tries;
    return best_cost;
  };
  Blocks best;
  double best_cost = solve_anchor(anchor_piece.t_begin_s, anchor_piece.t_end_s, pieces, anchor, assign, &best);
  // A gross misfit (any axis above 0.05 V, ~15x the noise: measured on flights with telemetry
  // dropouts where every hypothesis of a 240 s anchor failed, while one of its halves worked):
  // the initialisation again on parts of the anchor, the first that fits continued to all of it.
  constexpr double kGrossMisfitV = 0.05;
  // The anchor's RMS at `best` (also the dynamic stage's noise below, at the same blocks).
  Eigen::Vector3d best_anchor_rms = Eigen::Vector3d::Constant(NAN);
  if (std::isfinite(best_cost)) best_anchor_rms = MagResidualRms(data, assign, best, static_cast<int>(anchor));
  if (!std::isfinite(best_cost) || !(best_anchor_rms.maxCoeff() < kGrossMisfitV)) {
    const double ta = anchor_piece.t_begin_s, tb = anchor_piece.t_end_s, len = tb - ta;
    for (const std::array<double, 2>& part : std::vector<std::array<double, 2>>{
             {ta, ta + 0.5 * len}, {ta + 0.5 * len, tb}, {ta + 0.25 * len, tb - 0.25 * len}}) {
      size_t an2 = 0;
      const std::vector<SegmentBlocks> lay2 = PieceLayout(cuts, part[0], part[1], o.drift_piece_s, &an2);
      const std::vector<PieceData> as2 = AssignData(data, lay2);
      Blocks sub;
      const double c2 = solve_anchor(part[0], part[1], lay2, an2, as2, &sub);
      if (!std::isfinite(c2) || !(MagResidualRms(data, as2, sub, static_cast<int>(an2)).maxCoeff() < kGrossMisfitV))
        continue;
      Blocks grown;
      grown.pieces = pieces;
      grown.pieces[anchor] = Continued(sub.pieces[an2], ta, tb);
      grown.cal = sub.cal;
      ceres::Problem p;
      BuildProblem(data, assign, o, config, anchor_scope(dynamics ? 8 : 1), &grown, &p);
      const ceres::Solver::Summary s = joint_detail::RunJointSolver(&p, o.max_iterations, false);
      if (s.IsSolutionUsable()) {
        best = grown;
        best_cost = s.final_cost;
        best_anchor_rms = MagResidualRms(data, assign, best, static_cast<int>(anchor));
        char buf[80];
        std::snprintf(buf, sizeof buf, " (initialised on %.1f-%.1f s)", part[0], part[1]);
        sol.hypothesis += buf;
        break;
      }
    }
  }
  if (!std::isfinite(best_cost)) throw ComputationError("joint estimator: no usable solve");
  stage.Mark("anchor");

  // ---- The anchor's ends: where its torque-free model misfits (a torque reaching into the
  // anchor segment, e.g. the last of the atmosphere on ascent), the anchor shrinks and its ends
  // drift. Blocks of anchor_block_s; a misfit block has an RMS error above anchor_trim_factor x
  // the median block; at most a quarter of the anchor goes from each end; two passes. ----
  // (Not for the dynamic stage: it starts on the anchor's middle half and integrates the torque.)
  for (int pass = 0; pass < 2 && o.anchor_trim_factor > 0.0 && !dynamics; ++pass) {
    const SegmentBlocks a = best.pieces[anchor];
    std::vector<double> edges, rms;
    for (double ta = a.t_begin_s; ta < a.t_end_s - 1e-9; ta += o.anchor_block_s) {
      edges.push_back(ta);
      rms.push_back(NormalisedMagRms(data, a, best.cal, ta, std::min(ta + o.anchor_block_s, a.t_end_s)));
    }
    edges.push_back(a.t_end_s);
    std::vector<double> finite;
    for (double r : rms)
      if (std::isfinite(r)) finite.push_back(r);
    if (finite.size() < 8) break;
    const double limit = o.anchor_trim_factor * Median(finite);
    const size_t max_trim = rms.size() / 4;
    auto misfit = [&](size_t i) { return !std::isfinite(rms[i]) || rms[i] > limit; };
    size_t lo = 0, hi = rms.size();
    while (lo < max_trim && misfit(lo)) ++lo;
    while (rms.size() - hi < max_trim && misfit(hi - 1)) --hi;
    if (lo == 0 && hi == rms.size()) break;
    const double na0 = edges[lo], na1 = edges[hi];
    sol.anchor_trimmed_s[0] += na0 - a.t_begin_s;
    sol.anchor_trimmed_s[1] += a.t_end_s - na1;
    pieces = PieceLayout(cuts, na0, na1, o.drift_piece_s, &anchor);
    Blocks trimmed;
    trimmed.cal = best.cal;
    trimmed.pieces = pieces;
    trimmed.pieces[anchor] = Continued(a, na0, na1);
    best = trimmed;
    sparse = true;
    assign = AssignData(data, pieces);
    ceres::Problem p;
    BuildProblem(data, assign, o, config, anchor_scope(dynamics ? 8 : 1), &best, &p);
    joint_detail::RunJointSolver(&p, o.max_iterations, false);
  }

  // Readout noise re-estimated on the anchor's readouts and the photometer angles' time sigma
  // folded in (both on the current solution).
  auto estimate_lunar_noise = [&](bool anchor_only) {
    // Readout noise re-estimated on the anchor's readouts: the RMS plane residual g (a timing sigma
    // shows as g ~ spin rate x dt), floored at the prior's value / 4. Not over all readouts: where
    // the pieces misfit, a larger sigma would free them about the field, the direction only the
    // readouts see.
    if (!assign[anchor].readouts.empty()) {
      double g2 = 0.0;
      for (size_t ri : assign[anchor].readouts) {
        const Readout& r = data.readouts[ri];
        const ConingParams<double> cp = PieceConing(best.pieces[anchor]);
        const Eigen::Matrix3d R = RotationNedFromBody(cp, r.t_s - best.cal.clock[0]);
        const double g = LunarSensorGeometry(data.lunar_lambda_rad, best.cal.lunar_mu[0],
                                             Eigen::Vector3d(R.transpose() * r.moon_NED))
                             .plane_residual;
        g2 += g * g;
      }
      data.readout_sigma_g =
          std::max(std::sqrt(g2 / assign[anchor].readouts.size()), 0.25 * data.readout_sigma_g);
    }
    // Photometer-derived angles: fold the time uncertainty in through the angle's slow
    // (precession) rate, differenced over one spin period so that the spin's own modulation of an
    // out-of-plane Moon does not enter.
    for (Readout& r : data.angles) {
      const SegmentBlocks& piece = best.pieces[anchor_only ? anchor : PieceAt(best.pieces, r.t_s)];
      const ConingParams<double> cp = PieceConing(piece);
      const double spin_period = 2 * kPi / std::max(std::abs(piece.motion[2]), 1e-3);
      auto angle_at = [&](double t) {
        const Eigen::Vector3d moon_B = RotationNedFromBody(cp, t).transpose() * r.moon_NED;
        return LunarSensorGeometry(data.lunar_lambda_rad, best.cal.lunar_mu[0], moon_B).angle_rad;
      };
      const double rate = (angle_at(r.t_s + spin_period) - angle_at(r.t_s)) / spin_period;
      r.sigma_angle_rad = std::hypot(r.sigma_angle_rad, rate * r.sigma_t_s);
    }
  };
  if (dynamics) {  // (no trimming above: best, assign and anchor as at the gross-misfit test)
    data.constants.sigma = best_anchor_rms.cwiseMax(Eigen::Vector3d::Constant(1e-4));
    estimate_lunar_noise(true);  // the anchor's motion stands in where the pieces are not solved
    sol.seconds_solve = Seconds(t_solve, Clock::now());
    stage.Mark("lunar_noise");
    joint_detail::SolveDynamicWindow(data, config, *trajectory, o, best.pieces[anchor], best.cal, &sol);
    FlagReadoutMisfit(o, &sol);
    sol.seconds_total = Seconds(t_start, Clock::now());
    return sol;
  }

  // ---- Outward continuation: each drifting piece starts as its neighbour's motion continued,
  // then is solved alone (neighbour and calibration fixed), moving away from the anchor. ----
  auto grow = [&](size_t k, size_t from) {
    best.pieces[k] = Continued(best.pieces[from], best.pieces[k].t_begin_s, best.pieces[k].t_end_s);
    ProblemScope sc;
    sc.piece_data.assign(pieces.size(), 0);
    sc.piece_join.assign(pieces.size(), 0);
    sc.piece_free.assign(pieces.size(), 0);
    sc.piece_data[k] = sc.piece_free[k] = 1;
    sc.piece_join[from] = 1;  // the fixed neighbour: only the join
    sc.calibration_free = false;
    ceres::Problem p;
    BuildProblem(data, assign, o, config, sc, &best, &p);
    joint_detail::RunJointSolver(&p, o.max_iterations, false);
  };
  for (size_t k = anchor; k-- > 0;) grow(k, k + 1);
  for (size_t k = anchor + 1; k < pieces.size(); ++k) grow(k, k - 1);

  // The drifting pieces are solved with the anchor and the calibration held: where the
  // torque-free pieces cannot follow the motion, their model errors must not reach the anchor's
  // attitude or the shared calibration (measured: with everything free, the anchor's error
  // doubles). The covariance below is still that of the whole problem.
  ProblemScope drifting;
  drifting.piece_data.assign(pieces.size(), 1);
  drifting.piece_join.assign(pieces.size(), 1);
  drifting.piece_free.assign(pieces.size(), 1);
  drifting.piece_free[anchor] = 0;
  drifting.calibration_free = false;
  ProblemScope all = drifting;
  all.piece_free.assign(pieces.size(), 1);
  all.calibration_free = true;
  drifting.piece_data[anchor] = 0;  // held: its data would only add a constant cost

  if (pieces.size() > 1) {
    ceres::Problem joint;
    BuildProblem(data, assign, o, config, drifting, &best, &joint);
    joint_detail::RunJointSolver(&joint, o.max_iterations, sparse);
  }

  // ---- Noise re-estimated from the residuals, final solve. ----
  // The noise is measured on the anchor (the torque-free part, where a misfit is noise and not a
  // model error); the pieces that misfit get their own covariance inflation below.
  data.constants.sigma = MagResidualRms(data, assign, best, static_cast<int>(anchor))
                             .cwiseMax(Eigen::Vector3d::Constant(1e-4));
  data.piece_sigma.assign(pieces.size(), data.constants.sigma);
  for (size_t k = 0; k < pieces.size(); ++k) {
    const Eigen::Vector3d rms = MagResidualRms(data, assign, best, static_cast<int>(k));
    if (k != anchor && rms.allFinite()) data.piece_sigma[k] = rms.cwiseMax(data.constants.sigma);
  }
  estimate_lunar_noise(false);
  // Final solves with the re-estimated noise. When the model follows every piece (each one's
  // error RMS within misfit_limit x the anchor's noise), everything is solved together, so that the
  // drifting pieces' readouts and direct lunar angles inform the anchor and the calibration.
  // Otherwise the anchor and the calibration are solved alone, then the drifting pieces with them
  // held: a piece the model cannot follow must not pull the anchor (measured on the whole A09
  // window: solving everything together there doubles the anchor's error, by continuity through
  // the joins and by the shared calibration).
  bool consistent = true;
  for (size_t k = 0; k < pieces.size(); ++k) {
    const double ratio2 = data.piece_sigma[k].cwiseQuotient(data.constants.sigma).squaredNorm() / 3.0;
    if (k != anchor && ratio2 > o.misfit_limit * o.misfit_limit) consistent = false;
  }
  ceres::Solver::Summary best_summary;
  if (consistent) {
    ceres::Problem p;
    BuildProblem(data, assign, o, config, all, &best, &p);
    best_summary = joint_detail::RunJointSolver(&p, o.max_iterations, sparse);
  } else {
    ceres::Problem anchor_problem;
    BuildProblem(data, assign, o, config, anchor_scope(1), &best, &anchor_problem);
    best_summary = joint_detail::RunJointSolver(&anchor_problem, o.max_iterations, false);
    ceres::Problem joint;
    BuildProblem(data, assign, o, config, drifting, &best, &joint);
    const ceres::Solver::Summary s2 = joint_detail::RunJointSolver(&joint, o.max_iterations, sparse);
    if (s2.termination_type != ceres::CONVERGENCE) best_summary = s2;
  }
  sol.pieces_consistent = consistent;
  // The covariance problem holds everything free at the solution.
  ceres::Problem final_problem;
  BuildProblem(data, assign, o, config, all, &best, &final_problem);
  sol.seconds_solve = Seconds(t_solve, Clock::now());
  sol.converged = best_summary.termination_type == ceres::CONVERGENCE;
  sol.termination = best_summary.message;
  sol.iterations = static_cast<int>(best_summary.iterations.size());
  sol.final_cost = best_summary.final_cost;
  sol.segment = best.pieces[anchor];
  sol.pieces = best.pieces;
  sol.anchor_piece = static_cast<int>(anchor);
  sol.calibration = best.cal;
  sol.magnetometer_rms_v = MagResidualRms(data, assign, best);
  sol.fit_failed = joint_detail::LeavesDataUnexplained(sol.magnetometer_rms_v, joint_detail::SignalRmsV(data));
  for (size_t k = 0; k < best.pieces.size(); ++k)
    sol.piece_magnetometer_rms_v.push_back(MagResidualRms(data, assign, best, static_cast<int>(k)));
  sol.magnetometer_rejected = data.rejected;
  sol.magnetometer_spikes = data.spikes;
  sol.magnetometer_used = data.mag.size() - data.rejected;

  // ---- Covariance from J^T J in the tangent space (rank-aware). ----
  stage.Mark("pieces_solve");
  const auto t_cov = Clock::now();
  std::vector<double*> free_blocks;
  for (SegmentBlocks& p : best.pieces) {
    free_blocks.push_back(p.L_NED.data());
    free_blocks.push_back(p.motion.data());
  }
  free_blocks.push_back(best.cal.bias.data());
  free_blocks.push_back(best.cal.induced.data());
  const bool has_lunar = final_problem.HasParameterBlock(best.cal.clock.data());
  if (has_lunar) {
    free_blocks.push_back(best.cal.clock.data());
    free_blocks.push_back(best.cal.lunar_mu.data());
  }
  const int np7 = 7 * static_cast<int>(best.pieces.size());
  std::vector<std::string> names;
  for (size_t k = 0; k < best.pieces.size(); ++k) {
    for (const std::string& nm : joint_detail::PieceNames())
      names.push_back(best.pieces.size() == 1 ? nm : "piece" + std::to_string(k) + "." + nm);
  }
  for (const std::string& nm : joint_detail::CalibrationNames()) names.push_back(nm);
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(&final_problem, free_blocks,
                                                              {best.cal.motor.data()}, names, &sol.observability);
  // Parameters with sigmas: the anchor's motion (L as its elevation/azimuth in NEU), calibration.
  {
    const int a0 = 7 * static_cast<int>(anchor);
    const SegmentBlocks& a = best.pieces[anchor];
    const ElAz L_elaz = ElAzFromN(NeuFromNed<double>(Eigen::Vector3d(a.L_NED.data())));
    const double sigma_L = std::sqrt(std::max(cov(a0, a0) + cov(a0 + 1, a0 + 1), 0.0));
    sol.parameters.push_back({"L.elevation_deg", RadToDeg(L_elaz.el_rad), RadToDeg(sigma_L)});
    sol.parameters.push_back({"L.azimuth_deg", RadToDeg(L_elaz.az_rad), NAN});
    for (int i = 0; i < 5; ++i) {
      sol.parameters.push_back({joint_detail::PieceNames()[2 + i], a.motion[i],
                                std::sqrt(std::max(cov(a0 + 2 + i, a0 + 2 + i), 0.0))});
    }
    joint_detail::AppendCalibrationParameters(best.cal, cov, np7, &sol.parameters);
  }
  sol.seconds_covariance = Seconds(t_cov, Clock::now());
  stage.Mark("covariance");

  // ---- Attitude series with the axis covariance of its piece. ----
  std::vector<double> piece_inflation(best.pieces.size(), 1.0);
  for (size_t k = 0; k < best.pieces.size(); ++k) {
    const Eigen::Vector3d ratio = sol.piece_magnetometer_rms_v[k].cwiseQuotient(data.constants.sigma);
    if (ratio.allFinite()) piece_inflation[k] = std::max(1.0, ratio.squaredNorm() / 3.0);
  }
  sol.piece_covariance_inflation = piece_inflation;
  const ceres::SphereManifold<3> sphere;
  const double step = 1.0 / o.output_rate_hz;
  const int n_out = static_cast<int>(std::floor((t1 - t0) / step + 1e-9)) + 1;
  for (int i = 0; i < n_out; ++i) {
    const double t = t0 + i * step;
    const size_t k = PieceAt(best.pieces, t);
    const SegmentBlocks& p = best.pieces[k];
    // A piece the model does not follow carries its own noise in the fit (data.piece_sigma), and
    // its covariance is scaled once more by its reduced chi-square against the anchor's noise: a
    // misfit is a model error, which the linearised covariance does not see (deliberately
    // conservative: measured, the errors there are still larger than these sigmas).
    const Eigen::MatrixXd P_piece = piece_inflation[k] *
        cov.block(7 * static_cast<int>(k), 7 * static_cast<int>(k), 7, 7);
    auto axis_at = [&](const std::array<double, 3>& L, const std::array<double, 5>& motion) {
      return AxisN(RotationNedFromBody(ConingFromBlocks(L.data(), motion.data(), p.t_ref_s), t));
    };
    const Eigen::Matrix3d R = RotationNedFromBody(PieceConing(p), t);
    const ElAz ref = ElAzFromN(AxisN(R));
    Eigen::Matrix<double, 2, 7> Je;
    for (int c = 0; c < 7; ++c) {
      std::array<double, 3> L = p.L_NED;
      std::array<double, 5> motion = p.motion;
      const double h = 1e-6;
      if (c < 2) {
        double delta[2] = {c == 0 ? h : 0.0, c == 1 ? h : 0.0};
        sphere.Plus(p.L_NED.data(), delta, L.data());
      } else {
        motion[c - 2] += h;
      }
      Je.col(c) = joint_detail::AxisTangentError(axis_at(L, motion), ref) / h;
    }
    sol.attitude.rows.push_back(
        joint_detail::AttitudeRowWithAxisCovariance(t, R, Je * P_piece * Je.transpose()));
  }

  // ---- Lunar residual statistics. ----
  joint_detail::LunarResidualStatistics(
      data, [&](double t) { return RotationNedFromBody(PieceConing(best.pieces[PieceAt(best.pieces, t)]), t); },
      best.cal, o, &sol);
  FlagReadoutMisfit(o, &sol);
  sol.seconds_total = Seconds(t_start, Clock::now());
  return sol;
}

void WriteJointSolution(const FlightBundle& bundle, const JointSolution& sol,
                        const JointOptions& o, std::uint64_t seed, const std::string& out_dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw InputError(out_dir + ": cannot create the solution folder: " + ec.message());
  const FlightConfig& config = bundle.config;
  WriteAttitudeCsv((fs::path(out_dir) / kAttitudeCsvName).string(), sol.attitude);

  WriteSolutionAngles(bundle, sol.attitude, (fs::path(out_dir) / kAnglesCsvName).string());

  // summary.json
  JsonValue summary = SummaryProvenance(config, seed);
  summary.Set("method", "joint")
      .Set("model", sol.dynamic
                        ? "dynamic: nodes every dynamic_node_s, the motion between them integrated under "
                          "the aerodynamic restoring torque and pitch damping (models/spin_dynamics.h), "
                          "aero.a0-a2 its atmosphere, aero.damping_s the damping; pieces[] the osculating coning of each node (phases 0); L.* and "
                          "motion.* the torque-free anchor it started from; shared calibration"
                        : "torque-free coning pieces (models/coning.h): the anchor segment one piece, "
                          "drifting segments pieces tied by continuity and a random-walk prior; shared "
                          "calibration; motor line removed by a low-pass before the fit")
      .Set("dynamic", sol.dynamic)
      .Set("window_s", JsonValue::NumberArray({sol.t_begin_s, sol.t_end_s}));
  JsonValue params = JsonValue::MakeArray();
  for (const EstimatedParameter& p : sol.parameters) {
    params.Push(JsonValue::MakeObject()
                    .Set("name", p.name)
                    .Set("value", JsonValue::NumberOrNull(p.value))
                    .Set("sigma", JsonValue::NumberOrNull(p.sigma)));
  }
  summary.Set("parameters", std::move(params));
  summary.Set("residuals",
              JsonValue::MakeObject()
                  .Set("magnetometer_rms_v", JsonValue::NumberArray({sol.magnetometer_rms_v(0),
                                                                      sol.magnetometer_rms_v(1),
                                                                      sol.magnetometer_rms_v(2)}))
                  .Set("readout_rms_deg", JsonValue::NumberOrNull(sol.readout_rms_deg))
                  .Set("angle_rms_deg", JsonValue::NumberOrNull(sol.angle_rms_deg))
                  .Set("magnetometer_used", static_cast<long long>(sol.magnetometer_used))
                  .Set("magnetometer_rejected", static_cast<long long>(sol.magnetometer_rejected))
                  .Set("magnetometer_spikes_removed", static_cast<long long>(sol.magnetometer_spikes))
                  .Set("readouts_used", static_cast<long long>(sol.readouts_used))
                  .Set("angles_used", static_cast<long long>(sol.angles_used))
                  .Set("photometer_angle_sigma_scale", sol.angle_sigma_scale));
  summary.Set("convergence", JsonValue::MakeObject()
                                 .Set("converged", sol.converged)
                                 .Set("termination", sol.termination)
                                 .Set("iterations", sol.iterations)
                                 .Set("noise_estimation_passes", sol.noise_passes)
                                 .Set("final_cost", sol.final_cost)
                                 .Set("hypothesis", sol.hypothesis)
                                 .Set("hypotheses_tried", sol.hypotheses_tried)
                                 .Set("growth_fallback", sol.growth_fallback)
                                 .Set("anchor_noise_v", JsonValue::NumberArray({sol.anchor_noise_v(0), sol.anchor_noise_v(1),
                                                                                sol.anchor_noise_v(2)}))
                                 .Set("fit_failed", sol.fit_failed));
  JsonValue pieces = JsonValue::MakeArray();
  for (size_t k = 0; k < sol.pieces.size(); ++k) {
    const SegmentBlocks& p = sol.pieces[k];
    const ElAz L = ElAzFromN(NeuFromNed<double>(Eigen::Vector3d(p.L_NED.data())));
    const Eigen::Vector3d rms = k < sol.piece_magnetometer_rms_v.size()
                                    ? sol.piece_magnetometer_rms_v[k]
                                    : Eigen::Vector3d::Constant(NAN);
    JsonValue piece = JsonValue::MakeObject();
    piece.Set("t_s", JsonValue::NumberArray({p.t_begin_s, p.t_end_s}))
                    .Set("anchor", static_cast<int>(k) == sol.anchor_piece)
                    .Set("L_el_deg", RadToDeg(L.el_rad))
                    .Set("L_az_deg", RadToDeg(L.az_rad))
                    .Set("half_cone_deg", RadToDeg(p.motion[0]))
                    .Set("precession_rate_deg_s", RadToDeg(p.motion[1]))
                    .Set("relative_spin_rate_deg_s", RadToDeg(p.motion[2]))
                    .Set("magnetometer_rms_v", JsonValue::NumberArray({rms(0), rms(1), rms(2)}))
                    .Set("covariance_inflation",
                         k < sol.piece_covariance_inflation.size() ? sol.piece_covariance_inflation[k] : 1.0);
    if (k < sol.piece_process_noise_h.size())
      piece.Set("process_noise_h_rad_s_per_sqrt_s", sol.piece_process_noise_h[k]);
    if (k < sol.piece_log_torque.size())
      piece.Set("log_torque", sol.piece_log_torque[k])
          .Set("log_torque_sigma", sol.piece_log_torque_sigma[k])
          .Set("process_noise_log_torque_per_sqrt_s", sol.piece_process_noise_log_torque[k]);
    pieces.Push(std::move(piece));
  }
  summary.Set("pieces", std::move(pieces));
  // The torque-free anchor (the one piece of L.* and motion.*; with the dynamic model the pieces
  // above are its intervals instead): its span and the reference time of its phases.
  summary.Set("anchor_segment", JsonValue::MakeObject()
                                    .Set("t_s", JsonValue::NumberArray({sol.segment.t_begin_s, sol.segment.t_end_s}))
                                    .Set("t_ref_s", sol.segment.t_ref_s));
  summary.Set("lowpassed_line_amplitude_mG",
              JsonValue::NumberArray({sol.lowpassed_line_amplitude_mG(0), sol.lowpassed_line_amplitude_mG(1),
                                      sol.lowpassed_line_amplitude_mG(2)}));
  summary.Set("bias_t_ref_s", sol.calibration.bias_t_ref_s);
  summary.Set("pieces_consistent", sol.pieces_consistent);
  summary.Set("anchor_trimmed_s",
              JsonValue::NumberArray({sol.anchor_trimmed_s[0], sol.anchor_trimmed_s[1]}));
  summary.Set("observability",
              JsonValue::MakeObject()
                  .Set("tangent_size", sol.observability.tangent_size)
                  .Set("rank", sol.observability.rank)
                  .Set("condition", JsonValue::NumberOrNull(sol.observability.condition))
                  .Set("weakest", JsonValue::StringArray(sol.observability.weakest))
                  .Set("note", "a constant lunar clock offset and the lunar sensor azimuth move "
                               "roll alike at constant spin rate: their sum is estimated, priors "
                               "split them"));
  JsonValue stages = JsonValue::MakeObject();
  for (const auto& [name, seconds] : sol.stage_seconds) stages.Set(name, seconds);
  summary.Set("timing_s", JsonValue::MakeObject()
                              .Set("total", sol.seconds_total)
                              .Set("solve", sol.seconds_solve)
                              .Set("covariance", sol.seconds_covariance)
                              .Set("stages", stages));
  summary.Set("options", JsonValue::MakeObject()
                             .Set("magnetometer_rate_hz", sol.magnetometer_rate_hz)
                             .Set("decimation", sol.decimation)
                             .Set("lowpass_cutoff_hz", o.lowpass_cutoff_hz)
                             .Set("lowpass_half_taps", sol.lowpass_half_taps)
                             .Set("use_readout_times", o.use_readout_times)
                             .Set("use_sensor_angles", o.use_sensor_angles)
                             .Set("use_lunar_angles", o.use_lunar_angles)
                             .Set("readout_timing_sigma_s", o.readout_timing_sigma_s)
                             .Set("covariance_cluster_s", o.covariance_cluster_s));
  WriteSummaryJson((fs::path(out_dir) / "summary.json").string(), summary);
}

const EstimatedParameter* FindParameter(const JointSolution& solution, const std::string& name) {
  for (const EstimatedParameter& p : solution.parameters)
    if (p.name == name) return &p;
  return nullptr;
}

std::string JointSolutionText(const JointSolution& s) {
  std::ostringstream out;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "joint solution over %.1f-%.1f s (%s after %d iterations; best of %d initial "
                "hypotheses: %s)\n",
                s.t_begin_s, s.t_end_s, s.converged ? "converged" : "NOT converged", s.iterations,
                s.hypotheses_tried, s.hypothesis.c_str());
  out << buf;
  if (s.fit_failed)
    out << "  FAILED: the magnetometer residuals are more than 3x the torque-free anchor's or 1% of the data's "
           "spread, or the lunar readouts' 1.5x their timing sigma; the model did not follow the data and this "
           "attitude and its sigmas are not to be used\n";
  if (!s.growth_fallback.empty())
    out << "  growth fallback (the torque model held in the local solves), the first try: " << s.growth_fallback << "\n";
  for (const EstimatedParameter& p : s.parameters) {
    if (p.name.rfind("induced", 0) == 0 || p.name.rfind("bias.c1", 0) == 0 ||
        p.name.rfind("bias.c2", 0) == 0)
      continue;
    if (std::isfinite(p.sigma))
      std::snprintf(buf, sizeof buf, "  %-34s %14.6g  +- %.3g\n", p.name.c_str(), p.value, p.sigma);
    else  // the dynamic stage's torque-free anchor: a starting point, not an estimate
      std::snprintf(buf, sizeof buf, "  %-34s %14.6g  (torque-free start, no sigma)\n",
                    p.name.c_str(), p.value);
    out << buf;
  }
  // The inertia asymmetry c = a (cos 2 phi0, sin 2 phi0) in words (c1 and c2 nearly uncorrelated:
  // their sigmas alone).
  const EstimatedParameter* p1 = FindParameter(s, "inertia.asymmetry_c1");
  const EstimatedParameter* p2 = FindParameter(s, "inertia.asymmetry_c2");
  const double c[2] = {p1 ? p1->value : NAN, p2 ? p2->value : NAN};
  const double sc[2] = {p1 ? p1->sigma : NAN, p2 ? p2->sigma : NAN};
  const double a = std::hypot(c[0], c[1]);
  if (std::isfinite(a) && std::isfinite(sc[0]) && std::isfinite(sc[1]) && a > 0.0) {
    const double sa = std::hypot(c[0] * sc[0], c[1] * sc[1]) / a;
    if (a > 3.0 * sa) {
      const double phi_deg = RadToDeg(0.5 * std::atan2(c[1], c[0]));
      const double sphi_deg = RadToDeg(0.5 * std::hypot(c[1] * sc[0], c[0] * sc[1]) / (a * a));
      std::snprintf(buf, sizeof buf,
                    "  inertia asymmetry (I_1 - I_2) / (I_1 + I_2) %.2f%% +- %.2f%%, the larger principal transverse "
                    "axis at %.1f +- %.1f deg from body +y towards +z\n",
                    100.0 * a, 100.0 * sa, phi_deg, sphi_deg);
    } else {
      std::snprintf(buf, sizeof buf, "  inertia asymmetry not seen: %.2f%% +- %.2f%% (below 3 sigma)\n", 100.0 * a,
                    100.0 * sa);
    }
    out << buf;
  }
  char readouts[64] = "";
  if (s.readouts_used == 0) std::snprintf(readouts, sizeof readouts, "not fitted");
  else std::snprintf(readouts, sizeof readouts, "%zu", s.readouts_used);
  char angles[64] = "no lunar angles";
  if (std::isfinite(s.angle_rms_deg)) std::snprintf(angles, sizeof angles, "angles %.2f deg", s.angle_rms_deg);
  std::snprintf(buf, sizeof buf,
                "  residuals: magnetometer %.4f %.4f %.4f V (%zu samples, %zu rejected, %zu raw spikes "
                "removed), readouts %.3f deg out of plane (%s), %s\n",
                s.magnetometer_rms_v(0), s.magnetometer_rms_v(1), s.magnetometer_rms_v(2),
                s.magnetometer_used, s.magnetometer_rejected, s.magnetometer_spikes, s.readout_rms_deg, readouts,
                angles);
  out << buf;
  std::snprintf(buf, sizeof buf, "  observability: rank %d of %d, condition %.3g\n",
                s.observability.rank, s.observability.tangent_size, s.observability.condition);
  out << buf;
  std::snprintf(buf, sizeof buf, "  time: %.3f s total, %.3f s solve, %.3f s covariance\n",
                s.seconds_total, s.seconds_solve, s.seconds_covariance);
  out << buf;
  return out.str();
}

}  // namespace spinaxis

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
#include "estimator/joint_init.h"
#include "estimator/preprocess.h"
#include "estimator/signal.h"
#include "estimator/solution_output.h"
#include "estimator/version.h"
#include "models/coning.h"
#include "models/errors.h"
#include "models/lunar_sensor.h"
#include "problems/lunar_residuals.h"
#include "problems/magnetometer_residual.h"
#include "problems/prior_residuals.h"

namespace spinaxis {
namespace {

constexpr int kBatch = 16;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  return v[m];
}

// One low-passed, decimated magnetometer sample ready for the residual.
struct FitSample {
  MagnetometerResidualSample s;
  double field_norm_mG = 0.0;
};

struct Readout {
  double t_s = 0.0;
  Eigen::Vector3d moon_NED;
  double angle_rad = NAN;  // measured angle, NaN: time only
  double sigma_angle_rad = NAN;
  double sigma_t_s = 0.0;  // time uncertainty of a photometer-derived angle [s]
};

// Everything a solve needs besides the blocks.
struct FitData {
  std::vector<FitSample> mag;
  std::vector<Readout> readouts;  // times (+ optional sensor angle)
  std::vector<Readout> angles;    // lunar_angles.csv
  MagnetometerChainConstants constants;
  double lunar_lambda_rad = kPi / 2;
  double readout_sigma_g = 1e-3;
  size_t rejected = 0;
};

struct Blocks {
  SegmentBlocks seg;
  CalibrationBlocks cal;
};

// Build the Ceres problem over `blocks` using every `stride`-th magnetometer batch.
void BuildProblem(const FitData& data, const JointOptions& o, const FlightConfig& config,
                  int stride, Blocks* b, ceres::Problem* problem) {
  MagnetometerChainConstants constants = data.constants;
  constants.segment_t_ref_s = b->seg.t_ref_s;
  constants.bias_t_ref_s = b->cal.bias_t_ref_s;
  constants.motor_t_ref_s = b->cal.motor_t_ref_s;
  const size_t nbatch = data.mag.size() / kBatch;
  for (size_t k = 0; k < nbatch; k += static_cast<size_t>(stride)) {
    std::array<MagnetometerResidualSample, kBatch> batch;
    bool any = false;
    for (int i = 0; i < kBatch; ++i) {
      batch[i] = data.mag[k * kBatch + i].s;
      any = any || batch[i].weight > 0.0;
    }
    if (!any) continue;
    problem->AddResidualBlock(
        MagnetometerBatchResidual<kBatch>::CreateWeighted(batch, constants), nullptr,
        b->seg.L_NED.data(), b->seg.motion.data(), b->cal.bias.data(), b->cal.induced.data(),
        b->cal.motor.data());
  }
  for (const Readout& r : data.readouts) {
    if (o.use_readout_times) {
      problem->AddResidualBlock(
          LunarReadoutResidual::Create(DiagonalNoise<1>::FromSigma(data.readout_sigma_g), r.t_s,
                                       r.moon_NED, data.lunar_lambda_rad, b->seg.t_ref_s),
          new ceres::HuberLoss(3.0), b->seg.L_NED.data(), b->seg.motion.data(),
          b->cal.clock.data(), b->cal.lunar_mu.data());
    }
    if (o.use_sensor_angles && std::isfinite(r.angle_rad)) {
      problem->AddResidualBlock(
          LunarAngleResidual::Create(DiagonalNoise<1>::FromSigma(r.sigma_angle_rad), r.t_s,
                                     r.angle_rad, r.moon_NED, data.lunar_lambda_rad,
                                     b->seg.t_ref_s),
          new ceres::HuberLoss(3.0), b->seg.L_NED.data(), b->seg.motion.data(),
          b->cal.clock.data(), b->cal.lunar_mu.data());
    }
  }
  if (o.use_lunar_angles) {
    for (const Readout& r : data.angles) {
      problem->AddResidualBlock(
          LunarAngleResidual::Create(DiagonalNoise<1>::FromSigma(r.sigma_angle_rad), r.t_s,
                                     r.angle_rad, r.moon_NED, data.lunar_lambda_rad,
                                     b->seg.t_ref_s),
          new ceres::HuberLoss(3.0), b->seg.L_NED.data(), b->seg.motion.data(),
          b->cal.clock.data(), b->cal.lunar_mu.data());
    }
  }
  // Priors on weakly observable calibration terms (file comment of joint_estimator.h).
  Eigen::Matrix<double, 9, 1> bias_mean = Eigen::Matrix<double, 9, 1>::Zero();
  Eigen::Matrix<double, 9, 1> bias_sigma;
  for (int i = 0; i < 3; ++i) {
    bias_sigma(i) = 200.0;  // c0 [mG]: essentially free
    bias_sigma(3 + i) = o.bias_rate_prior_sigma_mG_per_s;
    bias_sigma(6 + i) = o.bias_accel_prior_sigma_mG_per_s2;
  }
  problem->AddResidualBlock(GaussianPrior<9>::CreateDiagonal(bias_mean, bias_sigma), nullptr,
                            b->cal.bias.data());
  problem->AddResidualBlock(
      GaussianPrior<9>::CreateDiagonal(Eigen::Matrix<double, 9, 1>::Zero(),
                                       Eigen::Matrix<double, 9, 1>::Constant(o.induced_prior_sigma)),
      nullptr, b->cal.induced.data());
  if (problem->HasParameterBlock(b->cal.clock.data())) {
    problem->AddResidualBlock(
        GaussianPrior<1>::CreateDiagonal(Eigen::Matrix<double, 1, 1>::Zero(),
                                         Eigen::Matrix<double, 1, 1>(o.clock_prior_sigma_s)),
        nullptr, b->cal.clock.data());
    problem->AddResidualBlock(
        GaussianPrior<1>::CreateDiagonal(
            Eigen::Matrix<double, 1, 1>(config.instruments.lunar_sensor.mu_rad),
            Eigen::Matrix<double, 1, 1>(DegToRad(o.lunar_mu_prior_sigma_deg))),
        nullptr, b->cal.lunar_mu.data());
  }
  problem->SetManifold(b->seg.L_NED.data(), new ceres::SphereManifold<3>());
  problem->SetParameterBlockConstant(b->cal.motor.data());
}

ceres::Solver::Summary RunSolver(ceres::Problem* problem, int max_iterations) {
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = 1e6;
  so.max_num_iterations = max_iterations;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.num_threads = 1;
  so.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(so, problem, &summary);
  return summary;
}

// Names of the free tangent coordinates in covariance order.
std::vector<std::string> FreeNames() {
  std::vector<std::string> n = {"L.tangent_1", "L.tangent_2", "motion.half_cone_rad",
                                "motion.precession_rate_rad_s", "motion.relative_spin_rate_rad_s",
                                "motion.precession_phase_rad", "motion.spin_phase_rad"};
  const char* ax = "xyz";
  for (const char* k : {"c0", "c1", "c2"})
    for (int i = 0; i < 3; ++i) n.push_back(std::string("bias.") + k + "_" + ax[i]);
  for (int i = 0; i < 9; ++i) n.push_back("induced.b" + std::to_string(i + 1));
  n.push_back("clock_s");
  n.push_back("lunar_mu_rad");
  return n;
}

// Axis tangent error e = (d_el, cos(el) d_az) [rad] of `axis` relative to `ref` (NEU).
Eigen::Vector2d AxisTangentError(const Eigen::Vector3d& axis_N, const ElAz& ref) {
  const ElAz a = ElAzFromN(axis_N);
  return {a.el_rad - ref.el_rad, std::cos(ref.el_rad) * WrapPi(a.az_rad - ref.az_rad)};
}

}  // namespace

void JointOptions::Check() const {
  auto fail = [](const std::string& what) { throw InputError("joint estimator options: " + what); };
  if (!(output_rate_hz > 0.0 && output_rate_hz <= 1000.0)) fail("output_rate_hz must be in (0, 1000]");
  if (decimation < 1 || decimation > 100) fail("decimation must be in [1, 100]");
  if (!(lowpass_cutoff_hz > 0.0)) fail("lowpass_cutoff_hz must be > 0");
  if (lowpass_half_taps < 1 || lowpass_half_taps > 1000) fail("lowpass_half_taps must be in [1, 1000]");
  if (!(readout_timing_sigma_s > 0.0)) fail("readout_timing_sigma_s must be > 0");
  if (!(sensor_angle_sigma_deg > 0.0)) fail("sensor_angle_sigma_deg must be > 0");
  if (hypotheses < 1) fail("hypotheses must be >= 1");
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (!(clock_prior_sigma_s > 0.0) || !(lunar_mu_prior_sigma_deg > 0.0) ||
      !(induced_prior_sigma > 0.0) || !(bias_rate_prior_sigma_mG_per_s > 0.0) ||
      !(bias_accel_prior_sigma_mG_per_s2 > 0.0))
    fail("prior sigmas must be > 0");
  if (t_begin_s >= 0.0 && t_end_s >= 0.0 && !(t_end_s > t_begin_s)) fail("t_end_s must be > t_begin_s");
}

JointSolution SolveJoint(const FlightBundle& bundle, const JointOptions& o) {
  const auto t_start = Clock::now();
  o.Check();
  const FlightConfig& config = bundle.config;
  std::shared_ptr<const Trajectory> trajectory =
      bundle.trajectory ? std::make_shared<TabulatedTrajectory>(config.site, *bundle.trajectory)
                        : MakeTrajectory(config);
  const Environment env(config, trajectory);
  const MagnetometerSamples& mag = bundle.magnetometer;
  if (mag.size() < 1000) throw InputError("joint estimator: fewer than 1000 magnetometer samples");

  JointSolution sol;
  double t0 = o.t_begin_s >= 0.0 ? o.t_begin_s : config.segments.window.start_s;
  double t1 = o.t_end_s >= 0.0 ? o.t_end_s : config.segments.window.end_s;
  t0 = std::max({t0, mag.t_s.front(), trajectory->StartTime()});
  t1 = std::min({t1, mag.t_s.back(), trajectory->EndTime()});
  if (!(t1 - t0 > 5.0))
    throw InputError("joint estimator: the fit window [" + std::to_string(t0) + ", " +
                     std::to_string(t1) + "] s holds less than 5 s of magnetometer data");
  sol.t_begin_s = t0;
  sol.t_end_s = t1;

  // ---- Magnetometer preprocessing: validity, despiking, low-pass, decimation. ----
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  const std::vector<const std::vector<double>*> channels = {&mag.x_v, &mag.y_v, &mag.z_v};
  std::vector<double> dts;
  for (size_t i = 1; i < mag.size(); i += 97) dts.push_back(mag.t_s[i] - mag.t_s[i - 1]);
  const double dt = Median(dts);
  const int half = o.lowpass_half_taps;
  const std::vector<double> kernel = LowpassKernel(o.lowpass_cutoff_hz, 1.0 / dt, half);
  const size_t n = mag.size();
  std::vector<char> bad(n, 0);
  std::vector<std::vector<double>> clean(3);
  for (int c = 0; c < 3; ++c) {
    const std::vector<double>& v = *channels[c];
    clean[c] = v;
    std::vector<double> d(n, 0.0);
    for (size_t i = 2; i + 2 < n; ++i) {
      d[i] = v[i] - Median({v[i - 2], v[i - 1], v[i + 1], v[i + 2]});
    }
    std::vector<double> absd;
    for (size_t i = 2; i + 2 < n; i += 7) absd.push_back(std::abs(d[i]));
    const double scale = 1.4826 * Median(absd);
    for (size_t i = 0; i < n; ++i) {
      bool out = false;
      curve.FieldFromVolts(v[i], &out);
      if (out || std::abs(d[i]) > std::max(8.0 * scale, 0.02)) {
        bad[i] = 1;
        if (i >= 2 && i + 2 < n) clean[c][i] = v[i] - d[i];
      }
    }
  }
  FitData data;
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
  size_t first = static_cast<size_t>(std::lower_bound(mag.t_s.begin(), mag.t_s.end(), t0) - mag.t_s.begin());
  first = std::max(first, static_cast<size_t>(std::max(half, 2)));  // the despike window is +-2
  for (size_t i = first; i + std::max(half, 2) < n && mag.t_s[i] <= t1;
       i += static_cast<size_t>(o.decimation)) {
    FitSample fs;
    fs.s.t_s = mag.t_s[i];
    // Uniform spacing across the kernel support (no dropout inside it) and no flagged neighbour.
    const bool uniform = std::abs(mag.t_s[i + half] - mag.t_s[i - half] - 2 * half * dt) < 0.5 * dt;
    bool near_bad = false;
    for (size_t j = i - 2; j <= i + 2; ++j) near_bad = near_bad || bad[j];
    Eigen::Vector3d filtered = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c)
      for (int k = -half; k <= half; ++k) filtered(c) += kernel[k + half] * clean[c][i + k];
    fs.s.measured = filtered;
    fs.s.weight = (uniform && !near_bad) ? 1.0 : 0.0;
    if (fs.s.weight == 0.0) ++data.rejected;
    const EnvironmentSample e = env.At(fs.s.t_s);
    fs.s.field_NED_mG = NedFromNeu<double>(e.field_N_mG);
    fs.field_norm_mG = e.field_N_mG.norm();
    data.mag.push_back(fs);
  }
  if (data.mag.size() < 10 * kBatch) throw InputError("joint estimator: too few magnetometer samples in the window");

  // ---- Lunar data in the window. ----
  for (size_t k = 0; k < bundle.lunar_sensor.size(); ++k) {
    const double t = bundle.lunar_sensor.t_s[k];
    if (t < t0 || t > t1) continue;
    Readout r;
    r.t_s = t;
    r.moon_NED = NedFromNeu<double>(env.At(t).moon_N);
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
      r.moon_NED = NedFromNeu<double>(env.At(r.t_s).moon_N);
      r.angle_rad = la.angle_rad[k];
      r.sigma_angle_rad = la.sigma_rad[k];  // the time sigma is folded in once the motion is known
      r.sigma_t_s = la.sigma_t_s[k];
      data.angles.push_back(r);
    }
  }

  // ---- Initialisation and solves. ----
  const JointInitResult init = InitialiseSegment(bundle, env, t0, t1);
  if (init.hypotheses.empty()) throw ComputationError("joint estimator: no initial hypothesis");
  const auto t_solve = Clock::now();
  double best_cost = INFINITY;
  Blocks best;
  ceres::Solver::Summary best_summary;
  const int tries = std::min<int>(o.hypotheses, static_cast<int>(init.hypotheses.size()));
  for (int h = 0; h < tries; ++h) {
    Blocks b;
    b.seg = init.hypotheses[h].segment;
    b.cal = init.hypotheses[h].calibration;
    b.cal.motor.fill(0.0);
    b.cal.clock[0] = 0.0;
    b.cal.lunar_mu[0] = config.instruments.lunar_sensor.mu_rad;
    const double spin = std::abs(b.seg.motion[2]) + std::abs(b.seg.motion[1]);
    data.readout_sigma_g = LunarReadoutResidual::SigmaG(spin, o.readout_timing_sigma_s, 1e-3);
    {  // coarse: every 8th batch
      ceres::Problem coarse;
      BuildProblem(data, o, config, 8, &b, &coarse);
      RunSolver(&coarse, o.max_iterations);
    }
    ceres::Problem full;
    BuildProblem(data, o, config, 1, &b, &full);
    const ceres::Solver::Summary s = RunSolver(&full, o.max_iterations);
    if (s.IsSolutionUsable() && s.final_cost < best_cost) {
      best_cost = s.final_cost;
      best = b;
      best_summary = s;
      sol.hypothesis = init.hypotheses[h].label;
    }
  }
  sol.hypotheses_tried = tries;
  if (!std::isfinite(best_cost)) throw ComputationError("joint estimator: no usable solve");

  // ---- Noise re-estimated from the residuals, final solve. ----
  auto MagResidualRms = [&](const Blocks& b) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    size_t count = 0;
    const ConingParams<double> cp = ConingFromBlocks(b.seg.L_NED.data(), b.seg.motion.data(), b.seg.t_ref_s);
    MagnetometerChainConstants c = data.constants;
    for (const FitSample& f : data.mag) {
      if (f.s.weight == 0.0) continue;
      const Eigen::Matrix3d R = RotationNedFromBody(cp, f.s.t_s);
      const Eigen::Vector3d s_mG = c.axes_B * (R.transpose() * f.s.field_NED_mG);
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> B(b.cal.induced.data());
      const double tau = f.s.t_s - b.cal.bias_t_ref_s;
      for (int j = 0; j < 3; ++j) {
        const double m = ((Eigen::Matrix3d::Identity() + B) * s_mG)(j) + b.cal.bias[j] +
                         b.cal.bias[3 + j] * tau + b.cal.bias[6 + j] * tau * tau;
        const double v = (*c.curves)[j].VoltsFromField(m);
        sum(j) += (v - f.s.measured(j)) * (v - f.s.measured(j));
      }
      ++count;
    }
    return Eigen::Vector3d((sum / std::max<size_t>(count, 1)).cwiseSqrt());
  };
  data.constants.sigma = MagResidualRms(best).cwiseMax(Eigen::Vector3d::Constant(1e-4));
  // Readout noise re-estimated the same way: the RMS plane residual g at the readouts (a timing
  // sigma shows as g ~ spin rate x dt), floored at the prior's value / 4.
  if (!data.readouts.empty()) {
    const ConingParams<double> cp =
        ConingFromBlocks(best.seg.L_NED.data(), best.seg.motion.data(), best.seg.t_ref_s);
    double g2 = 0.0;
    for (const Readout& r : data.readouts) {
      const Eigen::Matrix3d R = RotationNedFromBody(cp, r.t_s - best.cal.clock[0]);
      const double g = LunarSensorGeometry(data.lunar_lambda_rad, best.cal.lunar_mu[0],
                                           Eigen::Vector3d(R.transpose() * r.moon_NED))
                           .plane_residual;
      g2 += g * g;
    }
    data.readout_sigma_g =
        std::max(std::sqrt(g2 / data.readouts.size()), 0.25 * data.readout_sigma_g);
  }
  // Photometer-derived angles: fold the time uncertainty in through the angle's slow
  // (precession) rate, differenced over one spin period so that the spin's own modulation of an
  // out-of-plane Moon does not enter.
  {
    const ConingParams<double> cp =
        ConingFromBlocks(best.seg.L_NED.data(), best.seg.motion.data(), best.seg.t_ref_s);
    const double spin_period = 2 * kPi / std::max(std::abs(best.seg.motion[2]), 1e-3);
    for (Readout& r : data.angles) {
      auto angle_at = [&](double t) {
        const Eigen::Vector3d moon_B = RotationNedFromBody(cp, t).transpose() * r.moon_NED;
        return LunarSensorGeometry(data.lunar_lambda_rad, best.cal.lunar_mu[0], moon_B).angle_rad;
      };
      const double rate = (angle_at(r.t_s + spin_period) - angle_at(r.t_s)) / spin_period;
      r.sigma_angle_rad = std::hypot(r.sigma_angle_rad, rate * r.sigma_t_s);
    }
  }
  ceres::Problem final_problem;
  BuildProblem(data, o, config, 1, &best, &final_problem);
  best_summary = RunSolver(&final_problem, o.max_iterations);
  sol.seconds_solve = Seconds(t_solve, Clock::now());
  sol.converged = best_summary.termination_type == ceres::CONVERGENCE;
  sol.termination = best_summary.message;
  sol.iterations = static_cast<int>(best_summary.iterations.size());
  sol.final_cost = best_summary.final_cost;
  sol.segment = best.seg;
  sol.calibration = best.cal;
  sol.magnetometer_rms_v = MagResidualRms(best);
  sol.magnetometer_rejected = data.rejected;
  sol.magnetometer_used = data.mag.size() - data.rejected;

  // ---- Covariance from J^T J in the tangent space (rank-aware). ----
  const auto t_cov = Clock::now();
  ceres::Problem::EvaluateOptions eo;
  std::vector<double*> free_blocks = {best.seg.L_NED.data(), best.seg.motion.data(),
                                      best.cal.bias.data(), best.cal.induced.data()};
  const bool has_lunar = final_problem.HasParameterBlock(best.cal.clock.data());
  if (has_lunar) {
    free_blocks.push_back(best.cal.clock.data());
    free_blocks.push_back(best.cal.lunar_mu.data());
  }
  eo.parameter_blocks = free_blocks;
  eo.parameter_blocks.push_back(best.cal.motor.data());
  eo.apply_loss_function = true;
  ceres::CRSMatrix crs;
  final_problem.Evaluate(eo, nullptr, nullptr, nullptr, &crs);
  const int free_cols = 2 + 5 + 9 + 9 + (has_lunar ? 2 : 0);
  Eigen::MatrixXd JtJ = Eigen::MatrixXd::Zero(free_cols, free_cols);
  for (int r = 0; r < crs.num_rows; ++r) {
    for (int a = crs.rows[r]; a < crs.rows[r + 1]; ++a) {
      const int ca = crs.cols[a];
      if (ca >= free_cols) continue;
      for (int bb = crs.rows[r]; bb < crs.rows[r + 1]; ++bb) {
        const int cb = crs.cols[bb];
        if (cb >= free_cols) continue;
        JtJ(ca, cb) += crs.values[a] * crs.values[bb];
      }
    }
  }
  const Eigen::VectorXd scale = JtJ.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd S = scale.asDiagonal() * JtJ * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double lmax = lambda.maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(free_cols);
  int rank = 0;
  for (int i = 0; i < free_cols; ++i) {
    if (lambda(i) > 1e-12 * lmax) {
      inv(i) = 1.0 / lambda(i);
      ++rank;
    }
  }
  const Eigen::MatrixXd cov =
      scale.asDiagonal() * eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() *
      scale.asDiagonal();
  std::vector<std::string> names = FreeNames();
  if (!has_lunar) names.resize(free_cols);
  sol.observability.tangent_size = free_cols;
  sol.observability.rank = rank;
  sol.observability.condition = lmax / std::max(lambda.minCoeff(), 1e-300);
  for (int i = 0; i < std::min(3, free_cols); ++i) {  // eigenvalues ascend: weakest first
    const Eigen::VectorXd v = eig.eigenvectors().col(i);
    int i1 = 0, i2 = 0;
    v.cwiseAbs().maxCoeff(&i1);
    Eigen::VectorXd w = v.cwiseAbs();
    w(i1) = 0.0;
    w.maxCoeff(&i2);
    char buf[200];
    std::snprintf(buf, sizeof buf, "eigenvalue %.3g: %s (%.2f), %s (%.2f)", lambda(i),
                  names[i1].c_str(), v(i1), names[i2].c_str(), v(i2));
    sol.observability.weakest.push_back(buf);
  }
  // Parameters with sigmas (L reported as its elevation/azimuth in NEU).
  const ElAz L_elaz = ElAzFromN(NeuFromNed<double>(Eigen::Vector3d(best.seg.L_NED.data())));
  const double sigma_L = std::sqrt(std::max(cov(0, 0) + cov(1, 1), 0.0));
  sol.parameters.push_back({"L.elevation_deg", RadToDeg(L_elaz.el_rad), RadToDeg(sigma_L)});
  sol.parameters.push_back({"L.azimuth_deg", RadToDeg(L_elaz.az_rad), NAN});
  const std::vector<double*> values = {best.seg.motion.data(), best.cal.bias.data(),
                                       best.cal.induced.data(), best.cal.clock.data(),
                                       best.cal.lunar_mu.data()};
  const std::vector<int> sizes = {5, 9, 9, 1, 1};
  int col = 2;
  for (size_t blk = 0; blk < values.size() && col < free_cols; ++blk) {
    for (int i = 0; i < sizes[blk]; ++i, ++col) {
      sol.parameters.push_back({names[col], values[blk][i], std::sqrt(std::max(cov(col, col), 0.0))});
    }
  }
  sol.seconds_covariance = Seconds(t_cov, Clock::now());

  // ---- Attitude series with the axis covariance. ----
  const Eigen::MatrixXd P_seg = cov.topLeftCorner(7, 7);
  const ceres::SphereManifold<3> sphere;
  auto axis_at = [&](const std::array<double, 3>& L, const std::array<double, 5>& motion, double t) {
    return AxisN(RotationNedFromBody(ConingFromBlocks(L.data(), motion.data(), best.seg.t_ref_s), t));
  };
  const double step = 1.0 / o.output_rate_hz;
  for (double t = t0; t <= t1 + 1e-9; t += step) {
    const ConingParams<double> cp =
        ConingFromBlocks(best.seg.L_NED.data(), best.seg.motion.data(), best.seg.t_ref_s);
    const Eigen::Matrix3d R = RotationNedFromBody(cp, t);
    const ElAz ref = ElAzFromN(AxisN(R));
    Eigen::Matrix<double, 2, 7> Je;
    for (int k = 0; k < 7; ++k) {
      std::array<double, 3> L = best.seg.L_NED;
      std::array<double, 5> motion = best.seg.motion;
      const double h = 1e-6;
      if (k < 2) {
        double delta[2] = {k == 0 ? h : 0.0, k == 1 ? h : 0.0};
        sphere.Plus(best.seg.L_NED.data(), delta, L.data());
      } else {
        motion[k - 2] += h;
      }
      Je.col(k) = AxisTangentError(axis_at(L, motion, t), ref) / h;
    }
    const Eigen::Matrix2d Pe = Je * P_seg * Je.transpose();
    SolutionAttitudeRow row;
    row.attitude = AttitudeSampleFromRotation(t, R);
    row.cov_ee_rad2 = Pe(0, 0);
    row.cov_ea_rad2 = Pe(0, 1);
    row.cov_aa_rad2 = Pe(1, 1);
    row.sigma_axis_rad = std::sqrt(std::max(Pe(0, 0) + Pe(1, 1), 0.0));
    sol.attitude.rows.push_back(row);
  }

  // ---- Lunar residual statistics. ----
  {
    const ConingParams<double> cp =
        ConingFromBlocks(best.seg.L_NED.data(), best.seg.motion.data(), best.seg.t_ref_s);
    double s2 = 0.0, a2 = 0.0;
    size_t na = 0;
    for (const Readout& r : data.readouts) {
      const Eigen::Matrix3d R = RotationNedFromBody(cp, r.t_s - best.cal.clock[0]);
      const LunarGeometryT<double> g = LunarSensorGeometry(
          data.lunar_lambda_rad, best.cal.lunar_mu[0], Eigen::Vector3d(R.transpose() * r.moon_NED));
      s2 += std::pow(std::asin(std::clamp(g.plane_residual, -1.0, 1.0)), 2);
      if (std::isfinite(r.angle_rad)) {
        a2 += std::pow(WrapPi(g.angle_rad - r.angle_rad), 2);
        ++na;
      }
    }
    sol.readouts_used = data.readouts.size();
    sol.angles_used = na + (o.use_lunar_angles ? data.angles.size() : 0);
    sol.readout_rms_deg = data.readouts.empty() ? NAN : RadToDeg(std::sqrt(s2 / data.readouts.size()));
    sol.angle_rms_deg = na == 0 ? NAN : RadToDeg(std::sqrt(a2 / na));
  }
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
      .Set("model", "one torque-free coning segment (models/coning.h) + shared calibration; motor "
                    "line removed by a low-pass before the fit")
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
                  .Set("readouts_used", static_cast<long long>(sol.readouts_used))
                  .Set("angles_used", static_cast<long long>(sol.angles_used)));
  summary.Set("convergence", JsonValue::MakeObject()
                                 .Set("converged", sol.converged)
                                 .Set("termination", sol.termination)
                                 .Set("iterations", sol.iterations)
                                 .Set("final_cost", sol.final_cost)
                                 .Set("hypothesis", sol.hypothesis)
                                 .Set("hypotheses_tried", sol.hypotheses_tried));
  summary.Set("observability",
              JsonValue::MakeObject()
                  .Set("tangent_size", sol.observability.tangent_size)
                  .Set("rank", sol.observability.rank)
                  .Set("condition", JsonValue::NumberOrNull(sol.observability.condition))
                  .Set("weakest", JsonValue::StringArray(sol.observability.weakest))
                  .Set("note", "a constant lunar clock offset and the lunar sensor azimuth move "
                               "roll alike at constant spin rate: their sum is estimated, priors "
                               "split them"));
  summary.Set("timing_s", JsonValue::MakeObject()
                              .Set("total", sol.seconds_total)
                              .Set("solve", sol.seconds_solve)
                              .Set("covariance", sol.seconds_covariance));
  summary.Set("options", JsonValue::MakeObject()
                             .Set("decimation", o.decimation)
                             .Set("lowpass_cutoff_hz", o.lowpass_cutoff_hz)
                             .Set("use_readout_times", o.use_readout_times)
                             .Set("use_sensor_angles", o.use_sensor_angles)
                             .Set("use_lunar_angles", o.use_lunar_angles)
                             .Set("readout_timing_sigma_s", o.readout_timing_sigma_s));
  WriteSummaryJson((fs::path(out_dir) / "summary.json").string(), summary);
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
  for (const EstimatedParameter& p : s.parameters) {
    if (p.name.rfind("induced", 0) == 0 || p.name.rfind("bias.c1", 0) == 0 ||
        p.name.rfind("bias.c2", 0) == 0)
      continue;
    std::snprintf(buf, sizeof buf, "  %-34s %14.6g  +- %.3g\n", p.name.c_str(), p.value, p.sigma);
    out << buf;
  }
  std::snprintf(buf, sizeof buf,
                "  residuals: magnetometer %.4f %.4f %.4f V (%zu samples, %zu rejected), readouts "
                "%.3f deg out of plane (%zu), angles %.2f deg\n",
                s.magnetometer_rms_v(0), s.magnetometer_rms_v(1), s.magnetometer_rms_v(2),
                s.magnetometer_used, s.magnetometer_rejected, s.readout_rms_deg, s.readouts_used,
                s.angle_rms_deg);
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

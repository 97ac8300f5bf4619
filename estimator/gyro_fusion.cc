// \brief Gyro + magnetometer fusion (see gyro_fusion.h).
#include "estimator/gyro_fusion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>

#include <Eigen/Geometry>
#include <ceres/ceres.h>

#include "estimator/environment.h"
#include "estimator/preprocess.h"
#include "estimator/signal.h"
#include "models/errors.h"
#include "models/frames.h"
#include "problems/prior_residuals.h"

namespace spinaxis {
namespace {

using Clock = std::chrono::steady_clock;

double MedianOf(std::vector<double> v) {
  if (v.empty()) return NAN;
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(m), v.end());
  return v[m];
}

struct MagSample {
  MagnetometerResidualSample s;
  Eigen::Matrix3d R_gyro;
  int knot = 0;
  std::array<double, 4> w{};
};

struct GyroSample {
  double t_s = 0.0;
  Eigen::Vector3d angles;
  int knot = 0;
  std::array<double, 4> w{};
};

Eigen::Vector3d SplineAt(const std::vector<std::array<double, 3>>& c, int i, const std::array<double, 4>& w) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (int j = 0; j < 4; ++j) v += w[j] * Eigen::Vector3d(c[i + j][0], c[i + j][1], c[i + j][2]);
  return v;
}

Eigen::Matrix3d ExpNed(const Eigen::Vector3d& c) {
  const double a = c.norm();
  return a > 0.0 ? Eigen::AngleAxisd(a, c / a).toRotationMatrix() : Eigen::Matrix3d::Identity();
}

}  // namespace

void GyroFusionOptions::Check() const {
  auto fail = [](const std::string& w) { throw InputError("gyro fusion options: " + w); };
  if (!(knot_spacing_s >= 0.05 && knot_spacing_s <= 1000.0)) fail("knot_spacing_s must be in [0.05, 1000] s");
  if (gyro_decimation < 1) fail("gyro_decimation must be >= 1");
  if (!(gyro_angle_sigma_deg > 0.0)) fail("gyro_angle_sigma_deg must be > 0");
  if (!(drift_bias_prior_sigma_deg > 0.0) || !(drift_rate_prior_sigma_deg_s > 0.0)) fail("drift prior sigmas must be > 0");
  if (!(lowpass_cutoff_hz > 0.0)) fail("lowpass_cutoff_hz must be > 0");
  if (lowpass_half_taps < 0 || lowpass_half_taps > 10000) fail("lowpass_half_taps must be in [1, 10000], or 0 (auto)");
  if (magnetometer_decimation < 0) fail("magnetometer_decimation must be >= 1, or 0 (auto)");
  if (!(magnetometer_sigma_v > 0.0)) fail("magnetometer_sigma_v must be > 0");
  if (!(induced_prior_sigma > 0.0) || !(bias_rate_prior_sigma_mG_per_s > 0.0) ||
      !(bias_accel_prior_sigma_mG_per_s2 > 0.0))
    fail("calibration prior sigmas must be > 0");
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (!std::isfinite(drift_t_ref_s)) fail("drift_t_ref_s must be finite");
}

GyroFusionResult FuseGyroMagnetometer(const FlightBundle& bundle, const GyroPipelineResult& gyro,
                                      const GyroFusionOptions& o) {
  const auto start = Clock::now();
  o.Check();
  const FlightConfig& config = bundle.config;
  const MagnetometerSamples& mag = bundle.magnetometer;
  if (mag.size() < 1000) throw InputError("gyro fusion: fewer than 1000 magnetometer samples");
  if (gyro.attitude_full.size() < 10) throw InputError("gyro fusion: fewer than 10 gyro samples in the window");
  const double t0 = gyro.t_begin_s, t1 = gyro.t_end_s;
  GyroFusionResult res;
  res.spline = UniformCubicSpline3::Covering(t0, t1, o.knot_spacing_s);
  res.control_points.assign(static_cast<size_t>(res.spline.num_control), {0.0, 0.0, 0.0});
  const GimbalModel model = GimbalModel::FromReference(gyro.reference);

  // ---- Gyro samples. ----
  std::vector<GyroSample> gs;
  for (size_t k = gyro.first_index; k <= gyro.last_index; k += static_cast<size_t>(o.gyro_decimation)) {
    const GyroAngles g = gyro.series.At(k);
    if (std::abs(g.yaw_rad) > DegToRad(80.0)) continue;  // near gimbal lock
    if (gyro.series.roll.status[k] == GyroSampleStatus::kSpike || gyro.series.pitch.status[k] == GyroSampleStatus::kSpike ||
        gyro.series.yaw.status[k] == GyroSampleStatus::kSpike || gyro.series.roll.status[k] == GyroSampleStatus::kOutOfRange ||
        gyro.series.pitch.status[k] == GyroSampleStatus::kOutOfRange || gyro.series.yaw.status[k] == GyroSampleStatus::kOutOfRange)
      continue;  // interpolated values are not measurements
    GyroSample s;
    s.t_s = gyro.series.t_s[k];
    s.angles = Eigen::Vector3d(g.roll_rad, g.pitch_rad, g.yaw_rad);
    s.knot = res.spline.Locate(s.t_s, &s.w);
    gs.push_back(s);
  }
  if (gs.size() < 10) throw InputError("gyro fusion: fewer than 10 usable gyro samples");

  // ---- Magnetometer: despike, low-pass, decimate (as the joint estimator). ----
  std::shared_ptr<const Trajectory> trajectory = BundleTrajectory(bundle);
  const Environment env(config, trajectory);
  const EnvironmentTable table(env, std::max(t0 - 1.0, trajectory->StartTime()),
                               std::min(t1 + 1.0, trajectory->EndTime()), 0.05);
  const VendorCurve curve = VendorCurveFromConfig(config.magnetometer.vendor_calibration);
  std::vector<double> dts;
  for (size_t i = 1; i < mag.size(); i += 97) dts.push_back(mag.t_s[i] - mag.t_s[i - 1]);
  const double dt = MedianOf(dts);
  const int half = o.lowpass_half_taps > 0 ? o.lowpass_half_taps : SamplesAtRate(40, 1.0 / dt, 10000);
  const size_t decimation = static_cast<size_t>(
      o.magnetometer_decimation > 0 ? o.magnetometer_decimation : SamplesAtRate(8, 1.0 / dt, 100000));
  const std::vector<double> kernel = LowpassKernel(o.lowpass_cutoff_hz, 1.0 / dt, half);
  const size_t n = mag.size();
  const std::vector<const std::vector<double>*> channels = {&mag.x_v, &mag.y_v, &mag.z_v};
  std::vector<char> bad(n, 0);
  std::vector<std::vector<double>> clean(3);
  for (int c = 0; c < 3; ++c) {
    const std::vector<double>& v = *channels[static_cast<size_t>(c)];
    clean[static_cast<size_t>(c)] = v;
    std::vector<double> d(n, 0.0);
    for (size_t i = 2; i + 2 < n; ++i) d[i] = v[i] - MedianOf({v[i - 2], v[i - 1], v[i + 1], v[i + 2]});
    std::vector<double> absd;
    for (size_t i = 2; i + 2 < n; i += 7) absd.push_back(std::abs(d[i]));
    const double scale = 1.4826 * MedianOf(absd);
    for (size_t i = 0; i < n; ++i) {
      bool out = false;
      curve.FieldFromVolts(v[i], &out);
      if (out || std::abs(d[i]) > std::max(8.0 * scale, 0.02)) {
        bad[i] = 1;
        if (i >= 2 && i + 2 < n) clean[static_cast<size_t>(c)][i] = v[i] - d[i];
      }
    }
  }
  MagnetometerParams mp;
  mp.lambda_rad = {config.instruments.magnetometer_x.lambda_rad, config.instruments.magnetometer_y.lambda_rad,
                   config.instruments.magnetometer_z.lambda_rad};
  mp.mu_rad = {config.instruments.magnetometer_x.mu_rad, config.instruments.magnetometer_y.mu_rad,
               config.instruments.magnetometer_z.mu_rad};
  MagnetometerChainConstants constants =
      MagnetometerChainConstants::FromParams(mp, 0.0, Eigen::Vector3d::Constant(o.magnetometer_sigma_v));
  constants.curves = std::make_shared<std::array<VendorCurve, 3>>(std::array<VendorCurve, 3>{curve, curve, curve});
  constants.bias_t_ref_s = 0.5 * (t0 + t1);
  res.calibration.bias_t_ref_s = constants.bias_t_ref_s;
  std::vector<MagSample> ms;
  const size_t h = static_cast<size_t>(std::max(half, 2));
  size_t i = static_cast<size_t>(std::lower_bound(mag.t_s.begin(), mag.t_s.end(), t0) - mag.t_s.begin());
  for (i = std::max(i, h); i + h < n && mag.t_s[i] <= t1; i += decimation) {
    const bool uniform = std::abs(mag.t_s[i + half] - mag.t_s[i - half] - 2 * half * dt) < 0.5 * dt;
    bool near_bad = false;
    for (size_t j = i - 2; j <= i + 2; ++j) near_bad = near_bad || bad[j];
    if (!uniform || near_bad) {
      ++res.magnetometer_rejected;
      continue;
    }
    MagSample m;
    m.s.t_s = mag.t_s[i];
    for (int c = 0; c < 3; ++c) {
      double v = 0.0;
      for (int k = -half; k <= half; ++k) v += kernel[static_cast<size_t>(k + half)] * clean[static_cast<size_t>(c)][i + k];
      m.s.measured(c) = v;
    }
    m.s.field_NED_mG = NedFromNeu<double>(table.FieldN(m.s.t_s));
    m.R_gyro = InterpolateAttitude(gyro.attitude_full, m.s.t_s);
    m.knot = res.spline.Locate(m.s.t_s, &m.w);
    ms.push_back(m);
  }
  if (ms.size() < 100) throw InputError("gyro fusion: fewer than 100 usable magnetometer samples in the window");

  // ---- Initial calibration: c0 from the mean residual at zero correction. ----
  {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const MagSample& m : ms) {
      const Eigen::Vector3d pred = constants.axes_B * (m.R_gyro.transpose() * m.s.field_NED_mG);
      Eigen::Vector3d meas;
      for (int c = 0; c < 3; ++c) meas(c) = curve.FieldFromVolts(m.s.measured(c));
      sum += meas - pred;
    }
    sum /= static_cast<double>(ms.size());
    for (int c = 0; c < 3; ++c) res.calibration.bias[static_cast<size_t>(c)] = sum(c);
  }

  std::array<double, 6>& drift = res.drift;
  drift.fill(0.0);
  ceres::Solver::Summary summary;
  for (int pass = 0; pass < 2; ++pass) {
    ceres::Problem::Options po;
    ceres::Problem problem(po);
    auto knot = [&](int k) { return res.control_points[static_cast<size_t>(k)].data(); };
    const double sg = DegToRad(o.gyro_angle_sigma_deg);
    for (const GyroSample& s : gs) {
      problem.AddResidualBlock(
          GyroAngleResidual::Create(DiagonalNoise<3>::FromSigma(sg), model, s.t_s, s.angles, s.w, o.drift_t_ref_s),
          new ceres::HuberLoss(3.0), knot(s.knot), knot(s.knot + 1), knot(s.knot + 2), knot(s.knot + 3), drift.data());
    }
    for (const MagSample& m : ms) {
      DiagonalNoise<3> noise;
      for (int c = 0; c < 3; ++c) noise.weights(c) = 1.0 / constants.sigma(c);
      problem.AddResidualBlock(GyroMagnetometerResidual<>::Create(noise, m.s, m.R_gyro, m.w, constants),
                               new ceres::HuberLoss(3.0), knot(m.knot), knot(m.knot + 1), knot(m.knot + 2),
                               knot(m.knot + 3), res.calibration.bias.data(), res.calibration.induced.data());
    }
    Eigen::Matrix<double, 6, 1> dsig;
    dsig << Eigen::Vector3d::Constant(DegToRad(o.drift_bias_prior_sigma_deg)),
        Eigen::Vector3d::Constant(DegToRad(o.drift_rate_prior_sigma_deg_s));
    problem.AddResidualBlock(GaussianPrior<6>::CreateDiagonal(Eigen::Matrix<double, 6, 1>::Zero(), dsig), nullptr,
                             drift.data());
    Eigen::Matrix<double, 9, 1> bsig;
    for (int c = 0; c < 3; ++c) {
      bsig(c) = 200.0;
      bsig(3 + c) = o.bias_rate_prior_sigma_mG_per_s;
      bsig(6 + c) = o.bias_accel_prior_sigma_mG_per_s2;
    }
    problem.AddResidualBlock(GaussianPrior<9>::CreateDiagonal(Eigen::Matrix<double, 9, 1>::Zero(), bsig), nullptr,
                             res.calibration.bias.data());
    problem.AddResidualBlock(
        GaussianPrior<9>::CreateDiagonal(Eigen::Matrix<double, 9, 1>::Zero(),
                                         Eigen::Matrix<double, 9, 1>::Constant(o.induced_prior_sigma)),
        nullptr, res.calibration.induced.data());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.max_num_iterations = o.max_iterations;
    so.function_tolerance = 1e-10;
    so.parameter_tolerance = 1e-10;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) throw ComputationError("gyro fusion: no usable solve: " + summary.message);

    // Residual statistics (unweighted), and the magnetometer sigma for the next pass.
    Eigen::Vector3d s2 = Eigen::Vector3d::Zero();
    for (const MagSample& m : ms) {
      const GyroMagnetometerResidual<> f(m.s, m.R_gyro, m.w, constants);
      double e[3];
      f(knot(m.knot), knot(m.knot + 1), knot(m.knot + 2), knot(m.knot + 3), res.calibration.bias.data(),
        res.calibration.induced.data(), e);
      for (int c = 0; c < 3; ++c) s2(c) += e[c] * e[c];
    }
    res.magnetometer_rms_v = (s2 / static_cast<double>(ms.size())).cwiseSqrt();
    double g2 = 0.0;
    for (const GyroSample& s : gs) {
      const GyroAngleResidual f(model, s.t_s, s.angles, s.w, o.drift_t_ref_s);
      double e[3];
      f(knot(s.knot), knot(s.knot + 1), knot(s.knot + 2), knot(s.knot + 3), drift.data(), e);
      g2 += e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    }
    res.gyro_rms_deg = RadToDeg(std::sqrt(g2 / (3.0 * static_cast<double>(gs.size()))));
    constants.sigma = res.magnetometer_rms_v.cwiseMax(Eigen::Vector3d::Constant(1e-4));
  }
  res.converged = summary.termination_type == ceres::CONVERGENCE;
  res.termination = summary.message;
  res.iterations = static_cast<int>(summary.iterations.size());
  res.magnetometer_used = ms.size();
  res.gyro_used = gs.size();
  res.drift_sigma.fill(NAN);

  // ---- Output attitude at the pipeline's rows. ----
  res.attitude = gyro.attitude;
  for (SolutionAttitudeRow& row : res.attitude.rows) {
    std::array<double, 4> w;
    const int k = res.spline.Locate(row.attitude.t_s, &w);
    const Eigen::Vector3d c = SplineAt(res.control_points, k, w);
    res.max_correction_deg = std::max(res.max_correction_deg, RadToDeg(c.norm()));
    const Eigen::Matrix3d R = ExpNed(c) * row.attitude.q_NED_B.toRotationMatrix();
    row.attitude = AttitudeSampleFromRotation(row.attitude.t_s, R);
    row.sigma_axis_rad = row.cov_ee_rad2 = row.cov_ea_rad2 = row.cov_aa_rad2 = NAN;
  }
  res.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return res;
}

JsonValue GyroFusionJson(const GyroFusionResult& r, const GyroFusionOptions& o) {
  const double d = kRadToDeg;
  return JsonValue::MakeObject()
      .Set("model", "R_NED_B(t) = Exp(c(t)) R_gyro(t), c a cubic B-spline of a NED rotation vector; gyro angle "
                    "residuals with drift b + w (t - t_ref); magnetometer volts through the vendor curve; "
                    "sigma columns not computed")
      .Set("knot_spacing_s", o.knot_spacing_s)
      .Set("control_points", static_cast<long long>(r.control_points.size()))
      .Set("drift_t_ref_s", o.drift_t_ref_s)
      .Set("drift_bias_deg", JsonValue::NumberArray({r.drift[0] * d, r.drift[1] * d, r.drift[2] * d}))
      .Set("drift_rate_deg_s", JsonValue::NumberArray({r.drift[3] * d, r.drift[4] * d, r.drift[5] * d}))
      .Set("calibration_bias_c0_mG",
           JsonValue::NumberArray({r.calibration.bias[0], r.calibration.bias[1], r.calibration.bias[2]}))
      .Set("max_correction_deg", r.max_correction_deg)
      .Set("magnetometer_rms_v",
           JsonValue::NumberArray({r.magnetometer_rms_v(0), r.magnetometer_rms_v(1), r.magnetometer_rms_v(2)}))
      .Set("gyro_rms_deg", r.gyro_rms_deg)
      .Set("magnetometer_used", r.magnetometer_used)
      .Set("magnetometer_rejected", r.magnetometer_rejected)
      .Set("gyro_used", r.gyro_used)
      .Set("converged", r.converged)
      .Set("termination", r.termination)
      .Set("iterations", r.iterations)
      .Set("seconds", r.seconds);
}

std::string GyroFusionText(const GyroFusionResult& r) {
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "  fusion (%s, %d iterations): drift rate %.4f %.4f %.4f deg/s, bias %.3f %.3f %.3f deg; "
                "residuals magnetometer %.4f %.4f %.4f V, gyro %.3f deg; largest correction %.3f deg; "
                "%zu magnetometer + %zu gyro samples, %.2f s\n",
                r.converged ? "converged" : "NOT converged", r.iterations, RadToDeg(r.drift[3]), RadToDeg(r.drift[4]),
                RadToDeg(r.drift[5]), RadToDeg(r.drift[0]), RadToDeg(r.drift[1]), RadToDeg(r.drift[2]),
                r.magnetometer_rms_v(0), r.magnetometer_rms_v(1), r.magnetometer_rms_v(2), r.gyro_rms_deg,
                r.max_correction_deg, r.magnetometer_used, r.gyro_used, r.seconds);
  return buf;
}

}  // namespace spinaxis

// \brief Errors of a solution against truth (see evaluation.h).
#include "estimator/evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "estimator/bundle.h"
#include "estimator/environment.h"
#include "estimator/flight_config.h"
#include "estimator/signal.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/trajectory.h"

namespace spinaxis {
namespace {

struct EpochError {
  double t_s = 0.0;
  double axis_rad = 0.0;        // |e|
  double roll_rad = 0.0;        // wrapped
  double lunar_pitch_rad = 0.0; // predicted - true angle(axis, Moon)
  double sigma_rad = NAN;       // predicted sigma_axis
  double chi2 = NAN;            // e^T P^-1 e
};

ErrorStats Summarise(const std::string& name, double t0, double t1,
                     const std::vector<EpochError>& all) {
  ErrorStats s;
  s.name = name;
  s.t_begin_s = t0;
  s.t_end_s = t1;
  std::vector<double> axis;
  double sum_axis2 = 0, sum_roll2 = 0, sum_lp2 = 0, sum_sigma2 = 0, lp_max = 0;
  double sum_sigma = 0;
  size_t n_sigma = 0, n_chi = 0, n_chi_below = 0, n_chi_below_68 = 0;
  for (const EpochError& e : all) {
    if (e.t_s < t0 || e.t_s > t1) continue;
    axis.push_back(RadToDeg(e.axis_rad));
    sum_axis2 += e.axis_rad * e.axis_rad;
    sum_roll2 += e.roll_rad * e.roll_rad;
    sum_lp2 += e.lunar_pitch_rad * e.lunar_pitch_rad;
    lp_max = std::max(lp_max, std::abs(e.lunar_pitch_rad));
    if (std::isfinite(e.sigma_rad)) {
      sum_sigma2 += e.sigma_rad * e.sigma_rad;
      sum_sigma += e.sigma_rad;
      ++n_sigma;
    }
    if (std::isfinite(e.chi2)) {
      ++n_chi;
      if (e.chi2 < 5.991) ++n_chi_below;
      if (e.chi2 < 2.279) ++n_chi_below_68;
    }
  }
  s.epochs = axis.size();
  if (s.epochs == 0) {
    s.axis_rms_deg = s.axis_p95_deg = s.axis_max_deg = s.roll_rms_deg = NAN;
    s.lunar_pitch_rms_deg = s.lunar_pitch_max_deg = s.sigma_rms_deg = s.error_over_sigma = NAN;
    s.chi2_below_95 = s.sigma_mean_deg = s.chi2_below_68 = NAN;
    return s;
  }
  const double n = static_cast<double>(s.epochs);
  s.axis_rms_deg = RadToDeg(std::sqrt(sum_axis2 / n));
  s.axis_p95_deg = Percentile(axis, 0.95);
  s.axis_max_deg = *std::max_element(axis.begin(), axis.end());
  s.roll_rms_deg = RadToDeg(std::sqrt(sum_roll2 / n));
  s.lunar_pitch_rms_deg = RadToDeg(std::sqrt(sum_lp2 / n));
  s.lunar_pitch_max_deg = RadToDeg(lp_max);
  s.sigma_rms_deg = n_sigma == s.epochs ? RadToDeg(std::sqrt(sum_sigma2 / n)) : NAN;
  s.error_over_sigma = n_sigma == s.epochs ? s.axis_rms_deg / s.sigma_rms_deg : NAN;
  s.chi2_below_95 = n_chi == s.epochs ? static_cast<double>(n_chi_below) / n : NAN;
  s.sigma_mean_deg = n_sigma == s.epochs ? RadToDeg(sum_sigma / n) : NAN;
  s.chi2_below_68 = n_chi == s.epochs ? static_cast<double>(n_chi_below_68) / n : NAN;
  return s;
}

// Truth q_NED_B at t by slerp between the bracketing truth samples (samples sorted by time).
Eigen::Quaterniond TruthAt(const std::vector<AttitudeSample>& truth, double t) {
  auto it = std::lower_bound(truth.begin(), truth.end(), t,
                             [](const AttitudeSample& a, double x) { return a.t_s < x; });
  if (it == truth.begin()) return it->q_NED_B;
  if (it == truth.end()) return truth.back().q_NED_B;
  const AttitudeSample& b = *it;
  const AttitudeSample& a = *(it - 1);
  const double f = (t - a.t_s) / (b.t_s - a.t_s);
  return a.q_NED_B.slerp(f, b.q_NED_B).normalized();
}

// The one comparison behind both entry points. `truth_name` / `solution_name` name the inputs in
// messages (a folder, or "(memory)").
Evaluation EvaluateCore(const FlightConfig& config, const std::vector<AttitudeSample>& truth,
                        const AttitudeSolution& solution, const Environment& env,
                        const std::string& truth_name, const std::string& solution_name) {
  if (truth.size() < 2) throw InputError(truth_name + "/truth.csv: fewer than 2 rows");
  std::vector<EpochError> errors;
  errors.reserve(solution.rows.size());
  for (const SolutionAttitudeRow& row : solution.rows) {
    const double t = row.attitude.t_s;
    if (t < truth.front().t_s || t > truth.back().t_s) continue;
    if (t < env.trajectory().StartTime() || t > env.trajectory().EndTime()) continue;
    const Eigen::Matrix3d R_true = TruthAt(truth, t).toRotationMatrix();
    const AxisRoll true_ar = AxisRollFromRotation(R_true);
    const Eigen::Vector3d axis_true_N = AxisN(R_true);
    const Eigen::Vector3d axis_est_N =
        UnitNFromElAz(row.attitude.axis_el_rad, row.attitude.axis_az_rad);
    EpochError e;
    e.t_s = t;
    // Tangent-plane error (d_el, cos(el) d_az) at the true axis.
    const double d_el = row.attitude.axis_el_rad - true_ar.el_rad;
    const double d_az = WrapPi(row.attitude.axis_az_rad - true_ar.az_rad);
    const Eigen::Vector2d err(d_el, std::cos(true_ar.el_rad) * d_az);
    e.axis_rad = std::acos(std::clamp(axis_true_N.dot(axis_est_N), -1.0, 1.0));
    e.roll_rad = WrapPi(row.attitude.roll_rad - true_ar.roll_rad);
    const Eigen::Vector3d moon_N = env.At(t).moon_N;
    e.lunar_pitch_rad = std::acos(std::clamp(axis_est_N.dot(moon_N), -1.0, 1.0)) -
                        std::acos(std::clamp(axis_true_N.dot(moon_N), -1.0, 1.0));
    if (std::isfinite(row.sigma_axis_rad)) {
      e.sigma_rad = row.sigma_axis_rad;
      Eigen::Matrix2d P;
      P << row.cov_ee_rad2, row.cov_ea_rad2, row.cov_ea_rad2, row.cov_aa_rad2;
      if (P.allFinite() && P.determinant() > 0.0) e.chi2 = err.dot(P.ldlt().solve(err));
    }
    errors.push_back(e);
  }
  if (errors.empty()) {
    throw InputError(solution_name + "/attitude.csv: no epoch inside the truth's span [" +
                     std::to_string(truth.front().t_s) + ", " + std::to_string(truth.back().t_s) +
                     "] s");
  }
  Evaluation ev;
  ev.truth_dir = truth_name;
  ev.solution_dir = solution_name;
  const TimeInterval w = config.segments.window;
  ev.window = Summarise("window", w.start_s, w.end_s, errors);
  std::vector<double> edges{w.start_s};
  for (double b : config.segments.boundaries_s) edges.push_back(b);
  edges.push_back(w.end_s);
  for (size_t k = 0; k + 1 < edges.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "segment %zu", k + 1);
    ev.segments.push_back(Summarise(name, edges[k], edges[k + 1], errors));
  }
  return ev;
}

}  // namespace

Evaluation EvaluateSolution(const std::string& truth_dir, const std::string& solution_dir) {
  namespace fs = std::filesystem;
  const std::string flight_path = (fs::path(truth_dir) / kFlightYamlName).string();
  const FlightConfig config = LoadFlightConfig(flight_path);
  const std::vector<AttitudeSample> truth =
      ReadTruthCsv((fs::path(truth_dir) / kTruthCsvName).string());
  const AttitudeSolution solution =
      ReadAttitudeCsv((fs::path(solution_dir) / kAttitudeCsvName).string());
  if (truth.size() < 2) throw InputError(truth_dir + "/truth.csv: fewer than 2 rows");
  const Environment env(config);
  return EvaluateCore(config, truth, solution, env, truth_dir, solution_dir);
}

Evaluation EvaluateAttitude(const FlightBundle& truth_bundle, const AttitudeSolution& solution) {
  if (!truth_bundle.truth || truth_bundle.truth->size() < 2) {
    throw InputError("evaluation: the bundle has no truth (fewer than 2 truth rows): only a "
                     "simulated bundle can be evaluated");
  }
  const FlightConfig& config = truth_bundle.config;
  std::shared_ptr<const Trajectory> trajectory =
      truth_bundle.trajectory
          ? std::make_shared<TabulatedTrajectory>(config.site, *truth_bundle.trajectory)
          : MakeTrajectory(config);
  const Environment env(config, trajectory);
  return EvaluateCore(config, *truth_bundle.truth, solution, env, "(memory)", "(memory)");
}

std::string EvaluationText(const Evaluation& ev) {
  std::string out = "evaluation of " + ev.solution_dir + " against " + ev.truth_dir + "\n";
  out +=
      "  part          t_s            epochs  axis_rms  axis_p95  axis_max  roll_rms  "
      "lunar_pitch_rms  sigma_rms  err/sigma  chi2<5.99\n";
  auto line = [&out](const ErrorStats& s) {
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "  %-12s  %6.1f-%6.1f  %6zu  %8.4f  %8.4f  %8.4f  %8.3f  %15.4f  %9.4f  %9.3f  "
                  "%9.3f\n",
                  s.name.c_str(), s.t_begin_s, s.t_end_s, s.epochs, s.axis_rms_deg,
                  s.axis_p95_deg, s.axis_max_deg, s.roll_rms_deg, s.lunar_pitch_rms_deg,
                  s.sigma_rms_deg, s.error_over_sigma, s.chi2_below_95);
    out += buf;
  };
  line(ev.window);
  for (const ErrorStats& s : ev.segments) line(s);
  out += "  (angles in deg; chi2<5.99: fraction of epochs with e^T P^-1 e below the 95% point)\n";
  return out;
}

JsonValue EvaluationJson(const Evaluation& ev) {
  auto stats = [](const ErrorStats& s) {
    JsonValue o = JsonValue::MakeObject();
    o.Set("name", s.name)
        .Set("t_begin_s", s.t_begin_s)
        .Set("t_end_s", s.t_end_s)
        .Set("epochs", static_cast<long long>(s.epochs))
        .Set("axis_rms_deg", JsonValue::NumberOrNull(s.axis_rms_deg))
        .Set("axis_p95_deg", JsonValue::NumberOrNull(s.axis_p95_deg))
        .Set("axis_max_deg", JsonValue::NumberOrNull(s.axis_max_deg))
        .Set("roll_rms_deg", JsonValue::NumberOrNull(s.roll_rms_deg))
        .Set("lunar_pitch_rms_deg", JsonValue::NumberOrNull(s.lunar_pitch_rms_deg))
        .Set("lunar_pitch_max_deg", JsonValue::NumberOrNull(s.lunar_pitch_max_deg))
        .Set("sigma_rms_deg", JsonValue::NumberOrNull(s.sigma_rms_deg))
        .Set("error_over_sigma", JsonValue::NumberOrNull(s.error_over_sigma))
        .Set("chi2_below_95", JsonValue::NumberOrNull(s.chi2_below_95))
        .Set("sigma_mean_deg", JsonValue::NumberOrNull(s.sigma_mean_deg))
        .Set("chi2_below_68", JsonValue::NumberOrNull(s.chi2_below_68));
    return o;
  };
  JsonValue out = JsonValue::MakeObject();
  out.Set("truth", ev.truth_dir).Set("solution", ev.solution_dir).Set("window", stats(ev.window));
  JsonValue segs = JsonValue::MakeArray();
  for (const ErrorStats& s : ev.segments) segs.Push(stats(s));
  out.Set("segments", std::move(segs));
  return out;
}

}  // namespace spinaxis

// \brief The joint estimator's dynamic stage (see joint_dynamic.h).
#include "estimator/joint_dynamic.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>

#include <ceres/ceres.h>

#include "estimator/solution_output.h"
#include "models/errors.h"
#include "models/frames.h"
#include "models/lunar_sensor.h"
#include "models/spin_dynamics.h"
#include "problems/dynamic_residuals.h"
#include "problems/prior_residuals.h"

namespace spinaxis::joint_detail {
namespace {

constexpr double kAltRef_m = 50000.0;          // x = 0 of the torque model [m]
constexpr double kScaleHeightPrior_m = 7200.0;  // a1 prior mean = log(10 km / this) (ASSUMED)


struct Node {
  std::array<double, kSpinNodeQSize> q{0.0, 0.0, 0.0, 1.0};
  std::array<double, kSpinNodeRateSize> rate{};
};

struct Interval {
  double t0 = 0.0, t1 = 0.0;
  size_t mag_begin = 0, mag_end = 0;
  std::vector<size_t> readouts, angles;
  std::shared_ptr<const SpinGrid> grid;
};

// Which part of the chain a problem holds: the data of intervals [lo, hi), the joins (i, i+1)
// for i in [join_lo, join_hi), nodes [free_lo, free_hi) variable (the others present held).
struct Scope {
  size_t lo = 0, hi = 0, join_lo = 0, join_hi = 0, free_lo = 0, free_hi = 0;
  bool aero_free = true, cal_free = false;
  int stride = 1;
};

class Stage {
 public:
  Stage(FitData& data, const FlightConfig& config, const Trajectory& trajectory, const JointOptions& o)
      : data_(data), config_(config), trajectory_(trajectory), o_(o) {}

  SpinAeroSample Flow(double t) const {
    const double tc = std::clamp(t, trajectory_.StartTime(), trajectory_.EndTime());
    const TrajectoryState st = trajectory_.At(tc);
    const Eigen::Vector3d v_NED = NedFromNeu<double>(st.velocity_N_mps);
    const double speed = v_NED.norm();
    SpinAeroSample s;
    if (speed > 1e-6) s.v_hat_NED = v_NED / speed;
    s.speed_factor = std::pow(speed / 1000.0, 2);
    s.x = (st.position.alt_m - kAltRef_m) / 10000.0;
    return s;
  }

  void Layout(double t0, double t1) {
    const int n = std::max(1, static_cast<int>(std::ceil((t1 - t0) / o_.dynamic_node_s - 1e-9)));
    const auto flow = [this](double t) { return Flow(t); };
    iv_.assign(static_cast<size_t>(n), Interval{});
    nodes_.assign(static_cast<size_t>(n), Node{});
    for (int i = 0; i < n; ++i) {
      Interval& v = iv_[static_cast<size_t>(i)];
      v.t0 = t0 + (t1 - t0) * i / n;
      v.t1 = t0 + (t1 - t0) * (i + 1) / n;
      v.grid = std::make_shared<const SpinGrid>(SpinGrid::Make(v.t0, v.t1, o_.dynamic_step_s, flow));
      auto lo = std::lower_bound(data_.mag.begin(), data_.mag.end(), v.t0,
                                 [](const FitSample& f, double t) { return f.s.t_s < t; });
      auto hi = i + 1 < n ? std::lower_bound(data_.mag.begin(), data_.mag.end(), v.t1,
                                             [](const FitSample& f, double t) { return f.s.t_s < t; })
                          : data_.mag.end();
      v.mag_begin = static_cast<size_t>(lo - data_.mag.begin());
      v.mag_end = static_cast<size_t>(hi - data_.mag.begin());
    }
    for (size_t k = 0; k < data_.readouts.size(); ++k) iv_[IntervalAt(data_.readouts[k].t_s)].readouts.push_back(k);
    for (size_t k = 0; k < data_.angles.size(); ++k) iv_[IntervalAt(data_.angles[k].t_s)].angles.push_back(k);
  }

  size_t IntervalAt(double t) const {
    size_t k = 0;
    while (k + 1 < iv_.size() && t >= iv_[k + 1].t0) ++k;
    return k;
  }

  // The double-valued track of interval i at the current blocks.
  SpinTrack<double> Track(size_t i) const {
    const Node& nd = nodes_[i];
    return SpinTrack<double>(*iv_[i].grid, SpinStateFromNode(nd.q.data(), nd.rate.data()), nd.rate[3],
                             aero_.data());
  }

  std::vector<DynamicLunarItem> LunarItems(const Interval& v) const {
    std::vector<DynamicLunarItem> items;
    for (size_t k : v.readouts) {
      const Readout& r = data_.readouts[k];
      if (o_.use_readout_times) items.push_back({r.t_s, r.moon_NED, false, 0.0, data_.readout_sigma_g});
      if (o_.use_sensor_angles && std::isfinite(r.angle_rad))
        items.push_back({r.t_s, r.moon_NED, true, r.angle_rad, r.sigma_angle_rad});
    }
    if (o_.use_lunar_angles) {
      for (size_t k : v.angles) {
        const Readout& r = data_.angles[k];
        items.push_back({r.t_s, r.moon_NED, true, r.angle_rad, r.sigma_angle_rad});
      }
    }
    return items;
  }

  void Build(const Scope& sc, ceres::Problem* p) {
    const size_t n = nodes_.size();
    std::vector<char> present(n, 0);
    // One track cache per interval, shared by its magnetometer, lunar and defect costs.
    std::vector<std::shared_ptr<SpinTrackCache>> caches(n);
    auto cache = [&](size_t i) {
      if (!caches[i]) caches[i] = std::make_shared<SpinTrackCache>(iv_[i].grid);
      return caches[i];
    };
    for (size_t i = sc.lo; i < sc.hi; ++i) {
      const Interval& v = iv_[i];
      MagnetometerChainConstants c = data_.constants;
      if (i < data_.piece_sigma.size()) c.sigma = data_.piece_sigma[i];
      c.bias_t_ref_s = cal_.bias_t_ref_s;
      c.motor_t_ref_s = cal_.motor_t_ref_s;
      std::vector<MagnetometerResidualSample> samples;
      for (size_t j = v.mag_begin; j < v.mag_end; j += static_cast<size_t>(sc.stride))
        if (data_.mag[j].s.weight > 0.0) samples.push_back(data_.mag[j].s);
      Node& nd = nodes_[i];
      if (!samples.empty()) {
        p->AddResidualBlock(new DynamicMagnetometerCost(cache(i), std::move(samples), c, cal_.motor), nullptr, nd.q.data(), nd.rate.data(), aero_.data(), cal_.bias.data(),
                            cal_.induced.data());
        present[i] = 1;
      }
      std::vector<DynamicLunarItem> items = LunarItems(v);
      if (!items.empty()) {
        p->AddResidualBlock(new DynamicLunarCost(cache(i), std::move(items), data_.lunar_lambda_rad),
                            nullptr, nd.q.data(), nd.rate.data(), aero_.data(), cal_.clock.data(),
                            cal_.lunar_mu.data());
        present[i] = 1;
      }
    }
    for (size_t i = sc.join_lo; i < sc.join_hi && i + 1 < n; ++i) {
      const double dt = iv_[i].t1 - iv_[i].t0;
      p->AddResidualBlock(
          new SpinNodeDefectCost(cache(i), 1e-5, o_.dynamic_h_sigma_rad_s_per_sqrt_s * std::sqrt(dt) * HScale(i),
                                 o_.dynamic_n_sigma_rad_s_per_sqrt_s * std::sqrt(dt)),
          nullptr, nodes_[i].q.data(), nodes_[i].rate.data(), aero_.data(), nodes_[i + 1].q.data(),
          nodes_[i + 1].rate.data());
      present[i] = present[i + 1] = 1;
    }
    for (size_t i = 0; i < n; ++i) {
      if (!present[i]) continue;
      p->SetManifold(nodes_[i].q.data(), new ceres::EigenQuaternionManifold());
      if (i < sc.free_lo || i >= sc.free_hi) {
        p->SetParameterBlockConstant(nodes_[i].q.data());
        p->SetParameterBlockConstant(nodes_[i].rate.data());
      }
    }
    if (sc.aero_free) {
      const Eigen::Vector3d mean(0.0, std::log(10000.0 / kScaleHeightPrior_m), 0.0);
      // a0: kappa at 50 km and 1 km/s within ~e^+-3 of 1 1/s^2 (ASSUMED order of magnitude).
      const Eigen::Vector3d sigma(3.0, o_.aero_scale_prior_sigma, o_.aero_curvature_prior_sigma);
      p->AddResidualBlock(GaussianPrior<3>::CreateDiagonal(mean, sigma), nullptr, aero_.data());
    } else {
      p->SetParameterBlockConstant(aero_.data());
    }
    if (sc.cal_free) {
      AddCalibrationPriors(o_, config_, &cal_, p);
    } else {
      for (double* b : {cal_.bias.data(), cal_.induced.data(), cal_.clock.data(), cal_.lunar_mu.data()})
        if (p->HasParameterBlock(b)) p->SetParameterBlockConstant(b);
    }
  }

  // One solve; when Ceres reports no usable solution the blocks are put back as they were.
  ceres::Solver::Summary Solve(const Scope& sc, int max_iterations) {
    const std::vector<Node> nodes = nodes_;
    const std::array<double, kSpinAeroSize> aero = aero_;
    const CalibrationBlocks cal = cal_;
    ceres::Problem p;
    Build(sc, &p);
    ceres::Solver::Summary r = RunJointSolver(&p, max_iterations, sc.hi - sc.lo > 2);
    if (!r.IsSolutionUsable() || !Finite()) {
      nodes_ = nodes;
      aero_ = aero;
      cal_ = cal;
    }
    return r;
  }

  bool Finite() const {
    for (const Node& nd : nodes_)
      for (int k = 0; k < 4; ++k)
        if (!std::isfinite(nd.q[static_cast<size_t>(k)]) || !std::isfinite(nd.rate[static_cast<size_t>(k)])) return false;
    for (double a : aero_)
      if (!std::isfinite(a)) return false;
    return true;
  }

  double HScale(size_t i) const { return i < h_scale_.size() ? h_scale_[i] : 1.0; }

  // The process noise of h adapted to the joins' misfit: per join the squared normalised h
  // defect (3 components, expected 1 each where the random walk is right), averaged over the
  // joins within +-5; where that mean exceeds 1 the join's sigma grows by its square root (never
  // shrinks). A torque the model lacks (e.g. a layered atmosphere) then widens the freedom and the
  // covariance where it acts instead of leaving overconfident sigmas. Returns the largest factor.
  double AdaptProcessNoise() {
    const size_t n = nodes_.size();
    if (n < 2) return 1.0;
    std::vector<double> d(n - 1, 0.0);
    for (size_t i = 0; i + 1 < n; ++i) {
      const double dt = iv_[i].t1 - iv_[i].t0;
      const SpinNodeDefectResidual f(iv_[i].grid, 1e-5, o_.dynamic_h_sigma_rad_s_per_sqrt_s * std::sqrt(dt) * HScale(i),
                                     o_.dynamic_n_sigma_rad_s_per_sqrt_s * std::sqrt(dt));
      double r[7];
      f(nodes_[i].q.data(), nodes_[i].rate.data(), aero_.data(), nodes_[i + 1].q.data(), nodes_[i + 1].rate.data(), r);
      d[i] = (r[3] * r[3] + r[4] * r[4] + r[5] * r[5]) / 3.0;
    }
    h_scale_.resize(n, 1.0);
    double worst = 1.0;
    for (size_t i = 0; i + 1 < n; ++i) {
      const size_t a = i >= 5 ? i - 5 : 0, b = std::min(i + 6, n - 1);
      double m = 0.0;
      for (size_t k = a; k < b; ++k) m += d[k];
      m /= static_cast<double>(b - a);
      if (std::isfinite(m) && m > 1.0) h_scale_[i] *= std::sqrt(m);
      worst = std::max(worst, h_scale_[i]);
    }
    return worst;
  }

  // Per-axis RMS of the unweighted magnetometer error [V] over the used samples of intervals
  // [lo, hi), through the residual functor.
  Eigen::Vector3d MagRms(size_t lo, size_t hi, size_t stride = 1) const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    size_t count = 0;
    for (size_t i = lo; i < hi; ++i) {
      const Interval& v = iv_[i];
      MagnetometerChainConstants c = data_.constants;
      c.sigma.setOnes();
      c.bias_t_ref_s = cal_.bias_t_ref_s;
      c.motor_t_ref_s = cal_.motor_t_ref_s;
      std::vector<MagnetometerResidualSample> samples;
      for (size_t j = v.mag_begin; j < v.mag_end; j += stride)
        if (data_.mag[j].s.weight > 0.0) {
          samples.push_back(data_.mag[j].s);
          samples.back().weight = 1.0;
        }
      if (samples.empty()) continue;
      const DynamicMagnetometerResidual f(v.grid, samples, c, cal_.motor);
      std::vector<double> e(static_cast<size_t>(f.NumResiduals()));
      const Node& nd = nodes_[i];
      f(nd.q.data(), nd.rate.data(), aero_.data(), cal_.bias.data(), cal_.induced.data(), e.data());
      for (size_t k = 0; k < samples.size(); ++k)
        for (int j = 0; j < 3; ++j) sum(j) += e[3 * k + j] * e[3 * k + j];
      count += samples.size();
    }
    return (sum / static_cast<double>(std::max<size_t>(count, 1))).cwiseSqrt();
  }

  // Node i+1 from node i integrated over interval i (forward), or node i-1 from node i
  // integrated backward over interval i-1.
  void ExtendForward(size_t i) {
    const SpinTrack<double> track = Track(i);
    NodeFromTrack(track, iv_[i].t1, nodes_[i + 1].q.data(), nodes_[i + 1].rate.data());
    CheckNode(i + 1);
  }
  void CheckNode(size_t i) const {
    for (int k = 0; k < 4; ++k)
      if (!std::isfinite(nodes_[i].q[static_cast<size_t>(k)]) || !std::isfinite(nodes_[i].rate[static_cast<size_t>(k)]))
        throw ComputationError("joint estimator (dynamic): the motion integrated to " + std::to_string(iv_[i].t0) +
                               " s is not finite (the torque model diverged)");
  }
  void ExtendBackward(size_t i) {
    const auto flow = [this](double t) { return Flow(t); };
    const SpinGrid back = SpinGrid::Make(iv_[i].t0, iv_[i - 1].t0, o_.dynamic_step_s, flow);
    const Node& nd = nodes_[i];
    const SpinTrack<double> track(back, SpinStateFromNode(nd.q.data(), nd.rate.data()), nd.rate[3], aero_.data());
    NodeFromTrack(track, iv_[i - 1].t0, nodes_[i - 1].q.data(), nodes_[i - 1].rate.data());
    CheckNode(i - 1);
  }

  FitData& data_;
  const FlightConfig& config_;
  const Trajectory& trajectory_;
  const JointOptions& o_;
  std::vector<Interval> iv_;
  std::vector<Node> nodes_;
  std::array<double, kSpinAeroSize> aero_{0.0, std::log(10000.0 / kScaleHeightPrior_m), 0.0};
  CalibrationBlocks cal_;
  std::vector<double> h_scale_;  // per join, the factor on the h process noise (AdaptProcessNoise)
};

}  // namespace

void SolveDynamicWindow(FitData data, const FlightConfig& config, const Trajectory& trajectory,
                        const JointOptions& o, const SegmentBlocks& anchor, const CalibrationBlocks& cal,
                        JointSolution* sol) {
  const auto t_solve = Clock::now();
  StageClock stage(&sol->stage_seconds);
  Stage st(data, config, trajectory, o);
  st.cal_ = cal;
  st.Layout(sol->t_begin_s, sol->t_end_s);
  const size_t n = st.nodes_.size();
  // ---- The anchor's intervals on its closed form. ----
  const ConingParams<double> cone = ConingFromBlocks(anchor.L_NED.data(), anchor.motion.data(), anchor.t_ref_s);
  // The growth starts on the middle half of the anchor, where its closed form is surely good (a
  // torque reaching into the anchor's ends, untrimmed, made the first solve diverge: measured on a
  // flight with dropouts).
  const double quarter = 0.25 * (anchor.t_end_s - anchor.t_begin_s);
  size_t alo = n, ahi = 0;
  for (size_t i = 0; i < n; ++i) {
    if (st.iv_[i].t0 >= anchor.t_begin_s + quarter - 1e-6 && st.iv_[i].t1 <= anchor.t_end_s - quarter + 1e-6) {
      alo = std::min(alo, i);
      ahi = std::max(ahi, i + 1);
    }
  }
  if (alo >= ahi) {  // an anchor shorter than one interval: the interval of its middle
    alo = st.IntervalAt(anchor.t_ref_s);
    ahi = alo + 1;
  }
  for (size_t i = alo; i < ahi; ++i) NodeFromConing(cone, st.iv_[i].t0, st.nodes_[i].q.data(), st.nodes_[i].rate.data());
  const int stride = std::max(1, o.dynamic_grow_stride);
  auto window = [&](size_t lo, size_t hi, size_t free_lo, size_t free_hi, int s) {
    Scope sc;
    sc.lo = lo;
    sc.hi = hi;
    sc.join_lo = lo > 0 ? lo - 1 : 0;
    sc.join_hi = hi;  // joins (i, i + 1) up to the first held node after the window
    sc.free_lo = free_lo;
    sc.free_hi = free_hi;
    sc.stride = s;
    return sc;
  };
  auto active = [&](int s) {
    Scope sc = window(alo, ahi, alo, ahi, s);
    sc.join_lo = alo;
    sc.join_hi = ahi - 1;
    return sc;
  };
  st.Solve(active(stride), o.max_iterations);
  stage.Mark("dynamic_anchor");
  // ---- Outward growth. ----
  const size_t w = static_cast<size_t>(std::max(1, o.dynamic_grow_window));
  int steps = 0;
  while (alo > 0 || ahi < n) {
    if (alo > 0) {
      st.ExtendBackward(alo);
      --alo;
      const size_t hi = std::min(alo + w, ahi);
      Scope sc = window(alo, hi, alo, hi, stride);
      sc.join_lo = alo;
      sc.join_hi = std::min(hi, ahi - 1);
      st.Solve(sc, 20);
    }
    if (ahi < n) {
      st.ExtendForward(ahi - 1);
      ++ahi;
      const size_t lo = ahi > alo + w ? ahi - w : alo;
      Scope sc = window(lo, ahi, lo, ahi, stride);
      sc.join_lo = lo > alo ? lo - 1 : alo;
      sc.join_hi = ahi - 1;
      st.Solve(sc, 20);
    }
    // All active nodes together every 20 steps (measured on seeds 1-4: every 10 gave the same
    // errors to 1e-4 deg in twice the time).
    if (++steps % 20 == 0) st.Solve(active(stride), 20);
  }
  // ---- Everything free, first on the growth's subset of the samples, then on all of them; the
  // noise from the anchor's intervals; once more. ----
  stage.Mark("growth");
  Scope coarse = active(stride);
  coarse.cal_free = true;
  st.Solve(coarse, o.max_iterations);
  stage.Mark("coarse_solve");
  for (int pass = 0; pass < 2; ++pass) {  // measured: 4 passes were no better than 2
    if (!(st.AdaptProcessNoise() > 1.05)) break;
    st.Solve(coarse, o.max_iterations);
  }
  stage.Mark("process_noise");
  Scope all = active(1);
  all.cal_free = true;
  ceres::Solver::Summary summary = st.Solve(all, o.max_iterations);
  stage.Mark("all_samples_solve");
  size_t an_lo = st.IntervalAt(anchor.t_begin_s), an_hi = st.IntervalAt(anchor.t_end_s - 1e-6) + 1;
  data.constants.sigma = st.MagRms(an_lo, an_hi).cwiseMax(Eigen::Vector3d::Constant(1e-4));
  data.piece_sigma.assign(n, data.constants.sigma);
  std::vector<Eigen::Vector3d> rms(n);
  for (size_t i = 0; i < n; ++i) {
    rms[i] = st.MagRms(i, i + 1);
    if (rms[i].allFinite() && rms[i].minCoeff() > 0.0) data.piece_sigma[i] = rms[i].cwiseMax(data.constants.sigma);
  }
  summary = st.Solve(all, o.max_iterations);
  stage.Mark("final_solve");
  sol->seconds_solve += Seconds(t_solve, Clock::now());
  sol->converged = summary.termination_type == ceres::CONVERGENCE;
  sol->termination = summary.message;
  sol->iterations = static_cast<int>(summary.iterations.size());
  sol->final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable()) throw ComputationError("joint estimator (dynamic): no usable solve: " + summary.message);

  // ---- Covariance. ----
  const auto t_cov = Clock::now();
  ceres::Problem final_problem;
  st.Build(all, &final_problem);
  std::vector<double*> blocks;
  std::vector<std::string> names;
  std::vector<int> node_col(n, 0);
  int col = 0;
  for (size_t i = 0; i < n; ++i) {
    node_col[i] = col;
    blocks.push_back(st.nodes_[i].q.data());
    blocks.push_back(st.nodes_[i].rate.data());
    const std::string p = "node" + std::to_string(i) + ".";
    for (const char* nm : {"q.tangent_1", "q.tangent_2", "q.tangent_3", "h_N_rad_s", "h_E_rad_s", "h_D_rad_s",
                           "spin_rate_rad_s"})
      names.push_back(p + nm);
    col += 7;
  }
  const int aero_col = col;
  blocks.push_back(st.aero_.data());
  for (const char* nm : {"aero.a0", "aero.a1", "aero.a2"}) names.push_back(nm);
  col += 3;
  const int cal_col = col;
  blocks.push_back(st.cal_.bias.data());
  blocks.push_back(st.cal_.induced.data());
  const bool has_lunar = final_problem.HasParameterBlock(st.cal_.clock.data());
  if (has_lunar) {
    blocks.push_back(st.cal_.clock.data());
    blocks.push_back(st.cal_.lunar_mu.data());
  }
  for (const std::string& nm : CalibrationNames()) names.push_back(nm);
  const Eigen::MatrixXd cov = TangentCovariance(&final_problem, blocks, {}, names,
                                                &sol->observability);
  // The torque-free anchor the stage started from, under the names of the pieces' model (sigma
  // NaN: not re-estimated here), so that tools reading the anchor (bench/scipy_joint.py) work.
  sol->parameters.clear();
  {
    const ElAz L_elaz = ElAzFromN(NeuFromNed<double>(Eigen::Vector3d(anchor.L_NED.data())));
    sol->parameters.push_back({"L.elevation_deg", RadToDeg(L_elaz.el_rad), NAN});
    sol->parameters.push_back({"L.azimuth_deg", RadToDeg(L_elaz.az_rad), NAN});
    for (int i = 0; i < 5; ++i)
      sol->parameters.push_back({PieceNames()[static_cast<size_t>(2 + i)], anchor.motion[static_cast<size_t>(i)], NAN});
  }
  for (int i = 0; i < 3; ++i)
    sol->parameters.push_back({names[aero_col + i], st.aero_[i], std::sqrt(std::max(cov(aero_col + i, aero_col + i), 0.0))});
  AppendCalibrationParameters(st.cal_, cov, cal_col, &sol->parameters);
  sol->seconds_covariance = Seconds(t_cov, Clock::now());
  stage.Mark("covariance");

  // ---- Per interval: residual RMS, inflation, the osculating coning of its node. ----
  sol->pieces.clear();
  sol->piece_magnetometer_rms_v.clear();
  sol->piece_covariance_inflation.clear();
  sol->node_times_s.clear();
  std::vector<double> inflation(n, 1.0);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d r = st.MagRms(i, i + 1);
    const Eigen::Vector3d ratio = r.cwiseQuotient(data.constants.sigma);
    if (ratio.allFinite() && r.minCoeff() > 0.0) inflation[i] = std::max(1.0, ratio.squaredNorm() / 3.0);
    sol->piece_magnetometer_rms_v.push_back(r);
    sol->piece_covariance_inflation.push_back(inflation[i]);
    sol->node_times_s.push_back(st.iv_[i].t0);
    const SpinState<double> s = SpinStateFromNode(st.nodes_[i].q.data(), st.nodes_[i].rate.data());
    SegmentBlocks p;
    p.t_begin_s = st.iv_[i].t0;
    p.t_end_s = st.iv_[i].t1;
    p.t_ref_s = st.iv_[i].t0;
    const double wp = s.h.norm();
    const Eigen::Vector3d L = wp > 0.0 ? Eigen::Vector3d(s.h / wp) : s.e;
    for (int k = 0; k < 3; ++k) p.L_NED[static_cast<size_t>(k)] = L(k);
    p.motion[0] = std::acos(std::clamp(L.dot(s.e), -1.0, 1.0));
    p.motion[1] = wp;
    p.motion[2] = st.nodes_[i].rate[3] - wp * std::cos(p.motion[0]);
    sol->pieces.push_back(p);
  }
  sol->anchor_piece = static_cast<int>(st.IntervalAt(anchor.t_ref_s));
  sol->segment = anchor;
  sol->calibration = st.cal_;
  sol->aero = st.aero_;
  sol->dynamic = true;
  sol->pieces_consistent = true;
  for (double f : inflation) sol->pieces_consistent = sol->pieces_consistent && f <= o.misfit_limit * o.misfit_limit;
  sol->magnetometer_rms_v = st.MagRms(0, n);
  sol->magnetometer_rejected = data.rejected;
  sol->magnetometer_used = data.mag.size() - data.rejected;

  // ---- Attitude with the axis covariance through the integration from its node (node tangent
  // 7 + torque model 3, finite differences), scaled by its interval's inflation. ----
  const double step = 1.0 / o.output_rate_hz;
  const int n_out = static_cast<int>(std::floor((sol->t_end_s - sol->t_begin_s) / step + 1e-9)) + 1;
  sol->attitude.rows.clear();
  const ceres::EigenQuaternionManifold qm;
  size_t current = n;
  std::vector<SpinTrack<double>> tracks;
  std::vector<Node> perturbed_nodes;
  std::vector<std::array<double, kSpinAeroSize>> perturbed_aero;
  Eigen::MatrixXd P(10, 10);
  const double hstep = 1e-6;
  for (int k = 0; k < n_out; ++k) {
    const double t = sol->t_begin_s + k * step;
    const size_t i = st.IntervalAt(t);
    if (i != current) {
      current = i;
      tracks.clear();
      perturbed_nodes.assign(11, st.nodes_[i]);
      perturbed_aero.assign(11, st.aero_);
      for (int c = 0; c < 10; ++c) {
        Node& nd = perturbed_nodes[static_cast<size_t>(c + 1)];
        if (c < 3) {
          double delta[3] = {c == 0 ? hstep : 0.0, c == 1 ? hstep : 0.0, c == 2 ? hstep : 0.0};
          qm.Plus(st.nodes_[i].q.data(), delta, nd.q.data());
        } else if (c < 7) {
          nd.rate[static_cast<size_t>(c - 3)] += hstep;
        } else {
          perturbed_aero[static_cast<size_t>(c + 1)][static_cast<size_t>(c - 7)] += hstep;
        }
      }
      tracks.reserve(11);
      for (int c = 0; c < 11; ++c) {
        const Node& nd = perturbed_nodes[static_cast<size_t>(c)];
        tracks.emplace_back(*st.iv_[i].grid, SpinStateFromNode(nd.q.data(), nd.rate.data()), nd.rate[3],
                            perturbed_aero[static_cast<size_t>(c)].data());
      }
      std::vector<int> idx;
      for (int c = 0; c < 7; ++c) idx.push_back(node_col[i] + c);
      for (int c = 0; c < 3; ++c) idx.push_back(aero_col + c);
      for (int a = 0; a < 10; ++a)
        for (int b = 0; b < 10; ++b) P(a, b) = cov(idx[static_cast<size_t>(a)], idx[static_cast<size_t>(b)]);
      P *= inflation[i];
    }
    const Eigen::Matrix3d R = tracks[0].RotationAt(t);
    const ElAz ref = ElAzFromN(AxisN(R));
    Eigen::Matrix<double, 2, 10> J;
    for (int c = 0; c < 10; ++c)
      J.col(c) = AxisTangentError(AxisN(tracks[static_cast<size_t>(c + 1)].RotationAt(t)), ref) / hstep;
    sol->attitude.rows.push_back(AttitudeRowWithAxisCovariance(t, R, J * P * J.transpose()));
  }

  stage.Mark("attitude");
  // ---- Lunar residual statistics. ----
  LunarResidualStatistics(
      data, [&](double t) { return st.Track(st.IntervalAt(t)).RotationAt(t); }, st.cal_, o.use_lunar_angles, sol);
  stage.Mark("lunar_statistics");
}

}  // namespace spinaxis::joint_detail

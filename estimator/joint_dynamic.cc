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
// |h| = |H| / I_t above this is no rocket's motion (A09.209-1: 0.72 rad/s; 50 rad/s would be 8
// turns of coning per second) [rad/s]: a node beyond it comes from a diverged solve or extension.
constexpr double kMaxH_rad_s = 50.0;
// The h process noise estimated from the data narrows to no less than this [rad/s/sqrt(s)].
// Measured on 6 clean preset flights with the passes run to convergence: 2e-6 left the axis
// sigma 1.33x its error (the joins of the torque-free middle sat at the floor), 5e-7 1.25x with
// 0.0017 deg RMS instead of 0.0020 in 15% more time; 2e-7 gave the same errors in 10% more
// again (a stiffer solve).
constexpr double kMinHSigma = 5e-7;
// Passes of the noise estimation, each solved again, at most: from the option's 1e-4 the
// estimate narrows about 6x per pass, so that 3 passes stopped short of the floor (axis sigma
// 1.5x its error on the preset). 20 clean preset flights used 7-10; seed 3 settles (no join
// changing by 20%) after 13, with the axis errors and sigmas of the 10th pass to 4 digits.
constexpr int kMaxNoisePasses = 10;
// The exponent on a strongly narrowing variance factor (below kRelaxedBelow) in the noise
// estimation's update (1: the plain variance-component step). On every factor below 1, clean seed
// 1 took 8 passes at 1, 6 at 1.5, 5 at 2 with the same errors to 4 digits, but over 5 mismatch
// seeds err/sigma went 1.19 -> 1.36 (joins narrowed past their value within the 10 passes). Below
// 0.1 only: clean seed 1 7 passes; the 20 clean seeds the same bench to 3 digits, mismatch 1.17,
// damping 1.08 (chi2 0.80 -> 0.95). Below 0.4 (the ascent's h joins narrowed by factors of
// 0.16-0.36 per pass for 5 passes): the 20 clean seeds 9.1 -> 6.8 passes on average, the same
// bench to 3 digits; mismatch 0.0307 -> 0.0297 deg, err/sigma 1.10 -> 1.09; damping 0.0147 ->
// 0.0107 deg, err/sigma 1.14 -> 0.82 (its 10 passes now reach further).
constexpr double kNarrowingRelaxation = 2.0;
constexpr double kRelaxedBelow = 0.4;
// A join's walk below these multiples of its floor no longer holds the noise estimation's
// passes up (EstimateProcessNoise). With 10 and 100 against 0 and 10 before, on the 20 clean
// seeds: 6.8 -> 3.2 passes on average, err/sigma 0.882 -> 0.856 (the offsets' walks stop a
// little wider), chi2 fraction 0.977 both, the errors the same; mismatch and damping the same to
// 3 digits (they run the 10 passes on joins above these).
constexpr double kSettledH = 10.0;
constexpr double kSettledD = 100.0;
// The log torque random walk estimated from the data narrows to no less than this [1/sqrt(s)].
// On a clean flight every join narrows to it, so that it sets what the offsets cost there
// (measured on clean seed 1: 1e-4 0.0019 deg, err/sigma 0.70; 1e-5 0.0017, 0.73; 1e-6 0.0016,
// 0.73; the offsets held at 0 0.0016, 0.74; 20 seeds 0.70 at 1e-4, 0.83 at 1e-6); the mismatch
// flight's walks are the data's (5 seeds the same at 1e-4 and 1e-6). The narrowing to 1e-6 had
// taken the noise estimation's 10 passes on seed 1 (8 at 1e-4) until joins below 10x the floor
// stopped holding the passes up (EstimateProcessNoise): 8 again, the same solution to 3 digits.
constexpr double kMinLogTorqueSigma = 1e-6;
// kappa_max T^2 of an interval below which its torque counts as negligible for the prior of its
// log torque offset (0.01 rad of turn per unit offset) [-].
constexpr double kLogTorqueFreeTurn = 1e-2;
// A node's tangent columns in the covariance: q (3), rate (kSpinNodeRateSize).
constexpr int kNodeTangentSize = 3 + kSpinNodeRateSize;
// The log torque offsets are bounded at this (a factor 20 either way) [-]: a solve must not take
// the torque where the integration diverges. (Bounds +-1 with a prior sigma 0.3 cost the
// mismatch flight's seed 1 0.071 deg against 0.030 with +-3 and 3.)
constexpr double kMaxLogTorque = 3.0;
// The largest and smallest integration steps of an adapted grid (Stage::StepFor) [s]: the
// smallest bounds the work (2000 steps per 2-s interval) where a solve took the torque model far
// from the data, as JointOptions bounds dynamic_step_s.
constexpr double kMaxStep_s = 0.5;
constexpr double kMinStep_s = 1e-3;
// The solves' control (JointSolverControl, measured on seed 1, then the benches unchanged to 3
// digits): the global ones from a trust region of this radius ...
constexpr double kWarmStartRadius = 1e10;
// ... stopped at a step below this cost change (chi^2 2e-3; JointSolverControl): seed 1's
// all-sample solves had gone on for 2-6 steps at changes of 1e-5 to 8e-4, the same solution ...
constexpr double kGlobalMinCostChange = 1e-3;
// ... and the growth's local ones stopped at accepted steps below this cost change: the global
// ones refine them (0.1 until session 9; 1: seed 1's growth 0.85 -> 0.60 s, the benches the same
// to 3 digits; 3 intervals per local solve instead of 4 (dynamic_grow_window) were as fast on
// seed 1, not benched; 2 lost the phase).
constexpr double kGrowthMinCostChange = 1.0;
// Both also stopped at an accepted step after which the next one is extrapolated to lower the
// cost by less than these (JointSolverControl::min_extrapolated_change): seed 1's second
// noise-pass solve took steps of 1443, 2.02, 0.0036 and 1.8e-5, and now stops after the third.
// Seed 1 pinned: 1.27-1.49 -> 1.10-1.12 s wall (0.97-1.09 -> 0.80-0.82 s solve); the benches
// session 13's to 3 digits but the mismatch RMS 0.0290 -> 0.0291 and the photometer-only
// err/sigma 0.793 -> 0.789. The global one at 1e-2 (stopping after 2.02) was as fast, but the
// fixed and adapted steps of JointEstimator.AdaptiveStepsGiveTheFixedStepsAttitude came 0.011
// deg apart (0.0036 at full convergence, 0.0058 at 1e-3).
constexpr double kGlobalExtrapolatedChange = 1e-3;
constexpr double kGrowthExtrapolatedChange = 1.0;
// The noise passes' re-solves only start the next variance-component estimate, and the
// all-sample solve after them converges at kGlobalExtrapolatedChange: they stop at 1e-2 (session
// 15: seed 1's noise passes 0.177 -> 0.158 s, the all-sample solve as long; mismatch 0.0290 ->
// 0.0291 deg, chi2 0.923 -> 0.922, the other benches and the adaptive-steps test the same).
constexpr double kNoisePassExtrapolatedChange = 1e-2;
// The global solves also end at a rejected Gauss-Newton step that predicted less than this
// (JointSolverControl::settled_prediction).
constexpr double kGlobalSettledPrediction = 1e-2;
// A dynamic solution whose magnetometer RMS on some axis is above this factor x the torque-free
// anchor's has not followed the motion (SolveDynamicWindow): the clean, mismatch and damping
// flights' are 0.9-1.1x.
constexpr double kFailedFitFactor = 3.0;
// ... and one whose growth ends above this factor x the anchor's RMS is abandoned there (the
// flights with a 12 and a 6 deg cone that did not follow: 100x).
constexpr double kHopelessGrowthFactor = 20.0;

// A node's log torque offset / sigma.
struct LogTorquePrior {
  double sigma;
  template <typename T>
  bool operator()(const T* rate, T* r) const {
    r[0] = rate[kSpinNodeRateLogTorque] / sigma;
    return true;
  }
  static ceres::CostFunction* Create(double sigma) {
    return new ceres::AutoDiffCostFunction<LogTorquePrior, 1, kSpinNodeRateSize>(new LogTorquePrior{sigma});
  }
};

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
    if (speed > 1e-6) {
      s.v_hat_NED = v_NED / speed;
      s.damping_factor = 1000.0 / speed;
    }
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
      v.grid = std::make_shared<const SpinGrid>(
          SpinGrid::Make(v.t0, v.t1, o_.dynamic_step_s, flow, o_.dynamic_jacobian_step_factor));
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

  // The integration step for a motion whose fastest rate in the non-rolling frame is omega
  // [rad/s]: at most o_.dynamic_step_turn_rad of turn per step, within [kMinStep_s, kMaxStep_s];
  // the option's fixed dynamic_step_s when the turn is 0 or omega is not finite.
  double StepFor(double omega_rad_s) const {
    if (!(o_.dynamic_step_turn_rad > 0.0) || !(omega_rad_s > 0.0) || !std::isfinite(omega_rad_s))
      return o_.dynamic_step_s;
    return std::clamp(o_.dynamic_step_turn_rad / omega_rad_s, kMinStep_s, kMaxStep_s);
  }

  // The largest kappa [1/s^2] and |kappa delta| [1/s] over an interval's flow samples for aero.
  struct PeakTorque {
    double kappa = 0.0, damping = 0.0;
  };
  static PeakTorque PeakTorqueOver(const Interval& v, const double* aero) {
    PeakTorque peak;
    for (const SpinAeroSample& a : v.grid->aero) {
      const SpinTorque<double> t(aero, a);
      peak.kappa = std::max(peak.kappa, t.kappa);
      peak.damping = std::max(peak.damping, std::abs(t.damping));
    }
    return peak;
  }

  // The fastest rate of node i's motion over its interval [rad/s]: the coning |h|, the restoring
  // torque's sqrt(kappa) and the damping's kappa delta, at the current torque model and the node's
  // log torque offset (the modes of the linearised motion lie below |h| + sqrt(kappa)).
  double FastestRate(size_t i) const {
    const Node& nd = nodes_[i];
    std::array<double, kSpinAeroSize> aero = aero_;
    aero[0] += nd.rate[kSpinNodeRateLogTorque];
    const PeakTorque peak = PeakTorqueOver(iv_[i], aero.data());
    return Eigen::Vector3d(nd.rate[0], nd.rate[1], nd.rate[2]).norm() + std::sqrt(peak.kappa) + peak.damping;
  }

  // Interval i's grid remade with the step its node's motion asks for (StepFor).
  void Regrid(size_t i) {
    const double step = StepFor(FastestRate(i));
    Interval& v = iv_[i];
    if (v.grid->steps == SpinGrid::StepsFor(v.t0, v.t1, step, o_.dynamic_jacobian_step_factor)) return;
    const auto flow = [this](double t) { return Flow(t); };
    v.grid = std::make_shared<const SpinGrid>(SpinGrid::Make(v.t0, v.t1, step, flow, o_.dynamic_jacobian_step_factor));
  }
  void RegridAll() {
    for (size_t i = 0; i < iv_.size(); ++i) Regrid(i);
  }

  size_t IntervalAt(double t) const {
    size_t k = 0;
    while (k + 1 < iv_.size() && t >= iv_[k + 1].t0) ++k;
    return k;
  }

  // The double-valued track of interval i at the current blocks.
  SpinTrack<double> Track(size_t i) const {
    const Node& nd = nodes_[i];
    return SpinTrack<double>(*iv_[i].grid, nd.q.data(), nd.rate.data(), aero_.data());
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

  // joins (optional): each join's index and residual block; mags (optional): each interval's
  // magnetometer block and its index. The magnetometer blocks are the samples' normal equations
  // (DynamicMagnetometerCost::Rows::kCompressed, which keeps a group of few samples' own rows):
  // with mags (the covariance), one group per cluster of covariance_cluster_s
  // (DynamicMagnetometerCost::GroupRows gives each cluster's rows), else one per interval.
  void Build(const Scope& sc, ceres::Problem* p,
             std::vector<std::pair<size_t, ceres::ResidualBlockId>>* joins = nullptr,
             std::vector<std::pair<size_t, ceres::ResidualBlockId>>* mags = nullptr) {
    using Rows = DynamicMagnetometerCost::Rows;
    const size_t n = nodes_.size();
    std::vector<char> present(n, 0);
    // One track cache per interval, shared by its magnetometer, lunar and defect costs. Their
    // Jacobians from a coarser integration (dynamic_jacobian_step_factor) in every solve, exact
    // in the covariance. (Exact in the all-sample solve until session 15, when it had taken 5
    // iterations with the coarse ones instead of 4; since the compressed rows and the extrapolated
    // stop it takes 3 either way, 0.11 -> 0.09 s on seed 1, the mismatch and damping benches
    // 0.0292 -> 0.0290 and 0.0109 -> 0.0107 deg, the others the same to 3 digits.)
    // The caches outlive the problem (track_caches_): the next problem's first evaluation, at the
    // point the last one ended (a solve, then the noise estimation's covariance, the next solve,
    // the final covariance), finds its tracks integrated.
    const int jacobian_factor = mags ? 1 : o_.dynamic_jacobian_step_factor;
    if (track_caches_.size() != n) track_caches_.assign(n, {});
    auto cache = [&](size_t i) {
      std::shared_ptr<SpinTrackCache>& c = track_caches_[i][jacobian_factor == 1 ? 0 : 1];
      if (!c || c->grid() != iv_[i].grid) c = std::make_shared<SpinTrackCache>(iv_[i].grid, jacobian_factor);
      return c;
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
        // A Cauchy loss on the interval's whole block, scale^2 = factor x its rows: an interval
        // that fits at its noise keeps 1 / (1 + 1 / factor) of its weight (0.96 at 25); one whose
        // residuals are several times their sigma (a motion the model lacks) pulls with a bounded
        // force instead of dragging the calibration and the other intervals after it. Measured
        // on configs/sim/a09_209_1_damping.yaml seed 1: without it the solve diverged (30 deg,
        // residuals 0.12 V), with it 0.28 deg; clean seed 1 0.0017 deg either way.
        ceres::LossFunction* loss =
            o_.interval_loss_factor > 0.0
                ? new ceres::CauchyLoss(std::sqrt(o_.interval_loss_factor * 3.0 * static_cast<double>(samples.size())))
                : nullptr;
        std::vector<size_t> groups;
        if (mags && o_.covariance_cluster_s > 0.0) {
          for (size_t k = 1; k <= samples.size(); ++k)
            if (k == samples.size() || ClusterOf(v, samples[k].t_s) != ClusterOf(v, samples[k - 1].t_s))
              groups.push_back(k);
        }
        const ceres::ResidualBlockId id = p->AddResidualBlock(
            new DynamicMagnetometerCost(cache(i), std::move(samples), c, cal_.motor, Rows::kCompressed, std::move(groups)),
            loss,
                                nd.q.data(), nd.rate.data(), aero_.data(), cal_.bias.data(), cal_.induced.data(),
                                wobble_.data());
        if (mags) mags->emplace_back(i, id);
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
      const ceres::ResidualBlockId id = p->AddResidualBlock(
          new SpinNodeDefectCost(cache(i), 1e-5, h_sigma_ * std::sqrt(dt) * HScale(i),
                                 o_.dynamic_n_sigma_rad_s_per_sqrt_s * std::sqrt(dt),
                                 o_.dynamic_log_torque_sigma_per_sqrt_s * std::sqrt(dt) * DScale(i)),
          nullptr, nodes_[i].q.data(), nodes_[i].rate.data(), aero_.data(), nodes_[i + 1].q.data(),
          nodes_[i + 1].rate.data());
      if (joins) joins->emplace_back(i, id);
      present[i] = present[i + 1] = 1;
    }
    for (size_t i = 0; i < n; ++i) {
      if (!present[i]) continue;
      p->SetManifold(nodes_[i].q.data(), new ceres::EigenQuaternionManifold());
      if (i < sc.free_lo || i >= sc.free_hi) {
        p->SetParameterBlockConstant(nodes_[i].q.data());
        p->SetParameterBlockConstant(nodes_[i].rate.data());
      } else {
        // The log torque offset about 0, bounded; the random walk of the joins ties neighbours.
        p->AddResidualBlock(LogTorquePrior::Create(LogTorquePriorSigma(i)), nullptr, nodes_[i].rate.data());
        p->SetParameterLowerBound(nodes_[i].rate.data(), kSpinNodeRateLogTorque, -kMaxLogTorque);
        p->SetParameterUpperBound(nodes_[i].rate.data(), kSpinNodeRateLogTorque, kMaxLogTorque);
      }
    }
    if (sc.aero_free) {
      p->AddResidualBlock(GaussianPrior<kSpinAeroSize>::CreateDiagonal(AeroPriorMean(), AeroPriorSigma()), nullptr,
                          aero_.data());
      // Bounds at 5 prior sigmas: a local solve with few data once took a1 to +6 sigma and a2 to
      // -16 sigma, and the torque so extrapolated to a denser altitude sent h to 1e115 rad/s.
      // (Rolling back a solve that ended beyond them instead was 1.5x faster but lost 1 flight of
      // 10 with dropouts: 12.7 deg against 0.0057 deg with the bounds, measured.)
      for (int k = 0; k < kSpinAeroSize; ++k) {
        p->SetParameterLowerBound(aero_.data(), k, AeroPriorMean()(k) - 5.0 * AeroPriorSigma()(k));
        p->SetParameterUpperBound(aero_.data(), k, AeroPriorMean()(k) + 5.0 * AeroPriorSigma()(k));
      }
    } else {
      p->SetParameterBlockConstant(aero_.data());
    }
    if (sc.cal_free) {
      AddCalibrationPriors(o_, config_, &cal_, p);
      if (p->HasParameterBlock(wobble_.data()))
        p->AddResidualBlock(GaussianPrior<kSpinWobbleSize>::CreateDiagonal(
                                Eigen::Vector2d::Zero(), Eigen::Vector2d::Constant(o_.inertia_asymmetry_prior_sigma)),
                            nullptr, wobble_.data());
    } else {
      for (double* b :
           {cal_.bias.data(), cal_.induced.data(), cal_.clock.data(), cal_.lunar_mu.data(), wobble_.data()})
        if (p->HasParameterBlock(b)) p->SetParameterBlockConstant(b);
    }
  }

  // The covariance's cluster of a sample at t [s] within interval v.
  long ClusterOf(const Interval& v, double t) const {
    return static_cast<long>(std::floor((t - v.t0) / o_.covariance_cluster_s));
  }

  using AeroVector = Eigen::Matrix<double, kSpinAeroSize, 1>;
  AeroVector AeroPriorMean() const { return AeroVector(0.0, std::log(10000.0 / kScaleHeightPrior_m), 0.0, 0.0); }
  // a0: kappa at 50 km and 1 km/s within ~e^+-3 of 1 1/s^2 (ASSUMED order of magnitude); a3:
  // undamped within the prior sigma (JointOptions::aero_damping_prior_sigma_s).
  AeroVector AeroPriorSigma() const {
    return AeroVector(3.0, o_.aero_scale_prior_sigma, o_.aero_curvature_prior_sigma, o_.aero_damping_prior_sigma_s);
  }

  // One solve; when Ceres reports no usable solution, or one with an implausible node, the
  // blocks are put back as they were.
  // extrapolated: the global solves' min_extrapolated_change (< 0: kGlobalExtrapolatedChange).
  ceres::Solver::Summary Solve(const Scope& sc, int max_iterations, double extrapolated = -1.0) {
    const std::vector<Node> nodes = nodes_;
    const std::array<double, kSpinAeroSize> aero = aero_;
    const CalibrationBlocks cal = cal_;
    const std::array<double, kSpinWobbleSize> wobble = wobble_;
    ceres::Problem p;
    Build(sc, &p);
    // The global solves start near their optimum, the growth's local ones are refined later
    // (JointSolverControl).
    JointSolverControl control;
    if (sc.cal_free) {
      control.initial_radius = kWarmStartRadius;
      control.min_cost_change = kGlobalMinCostChange;
      control.min_extrapolated_change = extrapolated >= 0.0 ? extrapolated : kGlobalExtrapolatedChange;
      control.settled_prediction = kGlobalSettledPrediction;
    } else {
      control.min_cost_change = kGrowthMinCostChange;
      control.min_extrapolated_change = kGrowthExtrapolatedChange;
    }
    ceres::Solver::Summary r = RunJointSolver(&p, max_iterations, sc.hi - sc.lo > 2, control);
    if (!r.IsSolutionUsable() || !Plausible()) {
      nodes_ = nodes;
      aero_ = aero;
      cal_ = cal;
      wobble_ = wobble;
    }
    return r;
  }

  // Every node plausible (NodePlausible) and the torque model finite.
  bool Plausible() const {
    for (size_t i = 0; i < nodes_.size(); ++i)
      if (!NodePlausible(i)) return false;
    for (double a : aero_)
      if (!std::isfinite(a)) return false;
    return true;
  }

  // The prior sigma of node i's log torque offset: the option's where the torque turns the motion
  // over the interval (kappa_max T^2 >= kLogTorqueFreeTurn, kappa at the current torque model),
  // narrower in proportion below, to 1e-3 of it: where the torque is negligible the offset has no
  // effect, and held there it fixes the level that a0 and the offsets otherwise share (which had
  // made J^T J rank-deficient in the covariance's eyes: 4.6 s on the eigen path instead of 0.3 s).
  double LogTorquePriorSigma(size_t i) const {
    if (!log_torque_free_) return 1e-6 * o_.dynamic_log_torque_prior_sigma;
    const Interval& v = iv_[i];
    const double turn = PeakTorqueOver(v, aero_.data()).kappa * (v.t1 - v.t0) * (v.t1 - v.t0);
    return o_.dynamic_log_torque_prior_sigma * std::clamp(turn / kLogTorqueFreeTurn, 1e-3, 1.0);
  }

  double HScale(size_t i) const { return i < h_scale_.size() ? h_scale_[i] : 1.0; }
  double DScale(size_t i) const { return i < d_scale_.size() ? d_scale_[i] : 1.0; }

  // The free blocks of a built problem in covariance column order: every present node (q, rate),
  // the torque model, the calibration, the inertia asymmetry. node_col: each node's first column
  // (-1: absent).
  std::vector<double*> FreeBlocks(const ceres::Problem& p, std::vector<int>* node_col) {
    std::vector<double*> blocks;
    node_col->assign(nodes_.size(), -1);
    int col = 0;
    for (size_t i = 0; i < nodes_.size(); ++i) {
      double* q = nodes_[i].q.data();
      if (!p.HasParameterBlock(q) || p.IsParameterBlockConstant(q)) continue;
      (*node_col)[i] = col;
      blocks.push_back(q);
      blocks.push_back(nodes_[i].rate.data());
      col += kNodeTangentSize;
    }
    for (double* b : {aero_.data(), cal_.bias.data(), cal_.induced.data(), cal_.clock.data(), cal_.lunar_mu.data(),
                      wobble_.data()})
      if (p.HasParameterBlock(b) && !p.IsParameterBlockConstant(b)) blocks.push_back(b);
    return blocks;
  }

  // The h process noise per join by variance components (Foerstner): on the solved problem of
  // scope sc, each join's three whitened h rows have residuals e_k and redundancies
  // r_k = 1 - j_k P j_k^T (P the covariance of all free blocks); over the joins within +-5 the
  // variance factor sum e^2 / sum r scales the join's variance (by at most 100 either way per
  // pass, 1e4 in a strong narrowing: kNarrowingRelaxation). Where the random walk is wider than
  // the motion needs (a flight the model describes, whose true process noise is ~0) it narrows,
  // to at least kMinHSigma; where the model lacks a
  // torque (a layered atmosphere) it widens, and the covariance with it. The log torque offset's
  // random walk likewise from each join's row 7, to at least kMinLogTorqueSigma. Returns the
  // largest |log| change of a join's sigma.
  double EstimateProcessNoise(const Scope& sc) {
    const size_t n = nodes_.size();
    if (n < 2) return 0.0;
    ceres::Problem p;
    std::vector<std::pair<size_t, ceres::ResidualBlockId>> joins;
    Build(sc, &p, &joins);
    if (joins.empty()) return 0.0;
    std::vector<int> node_col;
    const std::vector<double*> blocks = FreeBlocks(p, &node_col);
    // The redundancies read P only where two columns share a row: the selected inverse, or the
    // full one where the sparse factor does not apply (TangentCovariance's pseudo-inverse).
    const SelectedCovariance selected = SelectedTangentCovariance(&p, blocks);
    Eigen::MatrixXd P_full;
    if (!selected.ok()) {
      try {
        P_full = TangentCovariance(&p, blocks, {}, {}, nullptr);  // no observability analysis
      } catch (const ComputationError&) {
        return 0.0;  // non-finite rows at this point: the noise is kept as it is
      }
    }
    const int cols = selected.ok() ? selected.size() : static_cast<int>(P_full.rows());
    const auto P = [&](int a, int b) { return selected.ok() ? selected(a, b) : P_full(a, b); };
    ceres::Problem::EvaluateOptions eo;
    eo.parameter_blocks = blocks;
    for (const auto& j : joins) eo.residual_blocks.push_back(j.second);
    std::vector<double> e;
    ceres::CRSMatrix J;
    // A failed evaluation (a track that diverged at this point: non-finite rows) leaves e and J
    // empty: the noise is kept as it is.
    if (!p.Evaluate(eo, nullptr, &e, nullptr, &J) || e.size() != static_cast<size_t>(J.num_rows) ||
        e.size() != kSpinDefectRows * joins.size())
      return 0.0;
    // Per join, the h rows (3-5) and the log torque row (7).
    std::vector<double> e2(n - 1, 0.0), red(n - 1, 0.0), e2_d(n - 1, 0.0), red_d(n - 1, 0.0);
    std::vector<char> has(n - 1, 0);
    const auto redundancy = [&](int row) {
      double jpj = 0.0;
      for (int a = J.rows[row]; a < J.rows[row + 1]; ++a)
        for (int b = J.rows[row]; b < J.rows[row + 1]; ++b)
          if (J.cols[a] < cols && J.cols[b] < cols) jpj += J.values[a] * P(J.cols[a], J.cols[b]) * J.values[b];
      return std::clamp(1.0 - jpj, 0.0, 1.0);
    };
    for (size_t k = 0; k < joins.size(); ++k) {
      const size_t i = joins[k].first;
      has[i] = 1;
      const int first = kSpinDefectRows * static_cast<int>(k);
      for (int row = first + 3; row < first + 6; ++row) {
        e2[i] += e[static_cast<size_t>(row)] * e[static_cast<size_t>(row)];
        red[i] += redundancy(row);
      }
      const int row_d = first + 7;
      e2_d[i] = e[static_cast<size_t>(row_d)] * e[static_cast<size_t>(row_d)];
      red_d[i] = redundancy(row_d);
    }
    // Each join's scale from the variance factor pooled over the joins within +-5; returns the
    // largest |log| change among the joins that end above `settled` (a join narrowing below it
    // no longer holds the passes up).
    const auto update = [&](const std::vector<double>& se2, const std::vector<double>& sred, double floor,
                            double settled, std::vector<double>* scale) {
      scale->resize(n, 1.0);
      double change = 0.0;
      const std::vector<double> old = *scale;
      for (size_t i = 0; i + 1 < n; ++i) {
        if (!has[i]) continue;
        double se = 0.0, sr = 0.0;
        for (size_t k = i >= 5 ? i - 5 : 0; k < std::min(i + 6, n - 1); ++k) {
          se += se2[k];
          sr += sred[k];
        }
        if (!(sr > 1e-3) || !std::isfinite(se)) continue;
        double factor = std::clamp(se / sr, 1e-2, 1e2);
        // A strong narrowing is over-relaxed (the factor squared, kNarrowingRelaxation): where
        // the walk is far wider than the motion needs, the factor stays nearly the same pass after
        // pass, and squaring it reaches the same fixed point (factor 1) in fewer passes.
        if (factor < kRelaxedBelow) factor = std::pow(factor, kNarrowingRelaxation);
        (*scale)[i] = std::max(old[i] * std::sqrt(factor), floor);
        if ((*scale)[i] > settled) change = std::max(change, std::abs(std::log((*scale)[i] / old[i])));
      }
      return change;
    };
    // A walk narrowing below kSettledH (h) or kSettledD (the offsets) x its floor holds no pass
    // up: on a clean flight both narrow to their floors in nearly every join, which alone had
    // taken passes 8-10 of seed 1 (1.7 s) for the offsets, and the last 2-5 passes of the 20
    // clean seeds for h.
    const double h_floor = kMinHSigma / h_sigma_;
    const double change_h = update(e2, red, h_floor, kSettledH * h_floor, &h_scale_);
    const double d_floor = kMinLogTorqueSigma / o_.dynamic_log_torque_sigma_per_sqrt_s;
    const double change_d = update(e2_d, red_d, d_floor, kSettledD * d_floor, &d_scale_);
    return std::max(change_h, change_d);
  }

  // The photometer-derived angles' sigmas scaled by their variance factor on the current
  // solution: the mean squared normalised residual (redundancy ~1 each: ~200 angles against ~1e5
  // magnetometer rows), in [1e-2, 1e2] per pass. Their stated sigmas (+-4 deg and +-0.5 s,
  // section 3.5) are an upper bound: simulated ones fit to ~1/3 of them, and the axis sigma was 4x
  // its error with the photometer angles alone. Returns |log| of the sigma change (0: none).
  double EstimateAngleNoise() {
    if (!o_.use_lunar_angles || data_.angles.size() < 20) return 0.0;
    double z2 = 0.0;
    size_t count = 0;
    for (const Readout& r : data_.angles) {
      const Eigen::Matrix3d R = Track(IntervalAt(r.t_s)).RotationAt(r.t_s - cal_.clock[0]);
      const LunarGeometryT<double> g = LunarSensorGeometry(data_.lunar_lambda_rad, cal_.lunar_mu[0],
                                                           Eigen::Vector3d(R.transpose() * r.moon_NED));
      const double z = WrapPi(g.angle_rad - r.angle_rad) / r.sigma_angle_rad;
      if (!std::isfinite(z)) continue;
      z2 += z * z;
      ++count;
    }
    if (count < 20) return 0.0;
    const double scale = std::sqrt(std::clamp(z2 / static_cast<double>(count), 1e-2, 1e2));
    for (Readout& r : data_.angles) r.sigma_angle_rad *= scale;
    angle_sigma_scale_ *= scale;
    return std::abs(std::log(scale));
  }

  // The chain's constants with unit sigmas: its residuals are the errors [V].
  MagnetometerChainConstants UnitConstants() const {
    MagnetometerChainConstants c = data_.constants;
    c.sigma.setOnes();
    c.bias_t_ref_s = cal_.bias_t_ref_s;
    c.motor_t_ref_s = cal_.motor_t_ref_s;
    return c;
  }

  // Per interval, the per-axis sum of the squared unweighted magnetometer errors [V^2] over its
  // used samples, and their count, through the residual functor.
  struct MagSquares {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    size_t count = 0;
  };
  std::vector<MagSquares> MagSquaresPerInterval(size_t lo, size_t hi) const {
    const MagnetometerChainConstants c = UnitConstants();
    std::vector<MagSquares> out(hi - lo);
    for (size_t i = lo; i < hi; ++i) {
      const Interval& v = iv_[i];
      std::vector<MagnetometerResidualSample> samples;
      for (size_t j = v.mag_begin; j < v.mag_end; ++j)
        if (data_.mag[j].s.weight > 0.0) {
          samples.push_back(data_.mag[j].s);
          samples.back().weight = 1.0;
        }
      if (samples.empty()) continue;
      const DynamicMagnetometerResidual f(v.grid, samples, c, cal_.motor);
      std::vector<double> e(static_cast<size_t>(f.NumResiduals()));
      const Node& nd = nodes_[i];
      f(nd.q.data(), nd.rate.data(), aero_.data(), cal_.bias.data(), cal_.induced.data(), wobble_.data(), e.data());
      MagSquares& m = out[i - lo];
      for (size_t k = 0; k < samples.size(); ++k)
        for (int j = 0; j < 3; ++j) m.sum(j) += e[3 * k + j] * e[3 * k + j];
      m.count = samples.size();
    }
    return out;
  }
  // The per-axis RMS [V] over entries [lo, hi) of such sums (MagSquaresPerInterval).
  static Eigen::Vector3d RmsOf(const std::vector<MagSquares>& squares, size_t lo, size_t hi) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    size_t count = 0;
    for (size_t i = lo; i < hi; ++i) {
      sum += squares[i].sum;
      count += squares[i].count;
    }
    return (sum / static_cast<double>(std::max<size_t>(count, 1))).cwiseSqrt();
  }
  // Per-axis RMS of the unweighted magnetometer error [V] over the used samples of intervals
  // [lo, hi).
  Eigen::Vector3d MagRms(size_t lo, size_t hi) const {
    const std::vector<MagSquares> squares = MagSquaresPerInterval(lo, hi);
    return RmsOf(squares, 0, squares.size());
  }

  // The prediction [V] at the current blocks at times ts (ascending, within the window; those
  // outside it get NaN), each on the track of the interval holding it.
  std::vector<Eigen::Vector3d> Predict(const std::vector<double>& ts, const std::vector<Eigen::Vector3d>& field_NED_mG) const {
    const MagnetometerChainConstants c = UnitConstants();
    std::vector<Eigen::Vector3d> out(ts.size(), Eigen::Vector3d::Constant(NAN));
    size_t k = 0;
    while (k < ts.size() && ts[k] < iv_.front().t0) ++k;
    while (k < ts.size() && ts[k] <= iv_.back().t1) {
      const size_t i = IntervalAt(ts[k]);
      const double end = i + 1 < iv_.size() ? iv_[i + 1].t0 : iv_.back().t1 + 1e-9;
      std::vector<MagnetometerResidualSample> samples;
      const size_t first = k;
      for (; k < ts.size() && ts[k] < end; ++k) {
        MagnetometerResidualSample s;
        s.t_s = ts[k];
        s.field_NED_mG = field_NED_mG[k];
        samples.push_back(s);  // measured 0: the residual is the prediction
      }
      const DynamicMagnetometerResidual f(iv_[i].grid, samples, c, cal_.motor);
      std::vector<double> e(static_cast<size_t>(f.NumResiduals()));
      const Node& nd = nodes_[i];
      f(nd.q.data(), nd.rate.data(), aero_.data(), cal_.bias.data(), cal_.induced.data(), wobble_.data(), e.data());
      for (size_t j = 0; j < samples.size(); ++j) out[first + j] = Eigen::Vector3d(e[3 * j], e[3 * j + 1], e[3 * j + 2]);
    }
    return out;
  }

  // The low-pass (data_.lowpass_kernel) took from the samples what lies above its cutoff, also
  // the vendor curve's spin harmonics from about the 6th up (34 Hz at 0.175 s per turn), which
  // the prediction at the sample time still holds: measured on the preset without its motor
  // line, lateral residuals of 0.0015 V RMS against the filtered white noise's 0.0009 V, the
  // excess at 30-56 Hz after the decimation, and none on the axial channel. So each used sample compares
  // with the prediction through the same filter: its measured value becomes the low-passed one
  // plus p(t) - sum_k h_k p(t + k dt), p the prediction at the current blocks on the raw grid
  // (held between solves: it moves with the harmonics' small amplitudes only). Samples whose
  // filter support leaves the window or whose time is off the raw grid keep the low-passed
  // value. Returns the number of samples corrected. One raw grid over the whole window where
  // every interval's first used sample lies on it (the usual case: each raw point predicted once;
  // per interval, the filter's margins had been predicted twice, ~30% more points, and the left
  // margin's field held at the sample before the interval instead of interpolated), else one grid
  // per interval, anchored on its first used sample.
  size_t LowpassPrediction() {
    const std::vector<double>& h = data_.lowpass_kernel;
    const double dt = data_.raw_dt_s;
    if (h.size() < 3 || h.size() % 2 == 0 || !(dt > 0.0)) return 0;
    const auto first_used = [&](size_t begin, size_t end) {
      while (begin < end && data_.mag[begin].s.weight == 0.0) ++begin;
      return begin;
    };
    const size_t j_all = first_used(iv_.front().mag_begin, iv_.back().mag_end);
    if (j_all >= iv_.back().mag_end) return 0;
    const double G0 = data_.mag[j_all].s.t_s;
    bool on_one_grid = true;
    for (const Interval& v : iv_) {
      const size_t j0 = first_used(v.mag_begin, v.mag_end);
      if (j0 >= v.mag_end) continue;
      const double u = (data_.mag[j0].s.t_s - G0) / dt;
      on_one_grid = on_one_grid && std::abs(u - std::round(u)) <= 1e-3;
    }
    if (on_one_grid) return CorrectOnRawGrid(G0, iv_.front().t0, iv_.back().t1, iv_.front().mag_begin, iv_.back().mag_end);
    size_t corrected = 0;
    for (const Interval& v : iv_) {
      const size_t j0 = first_used(v.mag_begin, v.mag_end);
      if (j0 < v.mag_end) corrected += CorrectOnRawGrid(data_.mag[j0].s.t_s, v.t0, v.t1, v.mag_begin, v.mag_end);
    }
    return corrected;
  }

  // LowpassPrediction on the raw grid g0 + k dt covering [t0, t1] and the filter's half width,
  // for the samples [j_begin, j_end).
  size_t CorrectOnRawGrid(double g0, double t0, double t1, size_t j_begin, size_t j_end) {
    const std::vector<double>& h = data_.lowpass_kernel;
    const double dt = data_.raw_dt_s;
    const int half = static_cast<int>(h.size() / 2);
    const int k_lo = static_cast<int>(std::floor((t0 - g0) / dt)) - half;
    const int k_hi = static_cast<int>(std::ceil((t1 - g0) / dt)) + half;
    std::vector<double> ts;
    std::vector<Eigen::Vector3d> field;
    ts.reserve(static_cast<size_t>(k_hi - k_lo + 1));
    field.reserve(ts.capacity());
    size_t s = j_begin > 0 ? j_begin - 1 : 0;  // field: linear between the samples
    for (int k = k_lo; k <= k_hi; ++k) {
      const double t = g0 + k * dt;
      while (s + 1 < data_.mag.size() && data_.mag[s + 1].s.t_s <= t) ++s;
      const MagnetometerResidualSample& a = data_.mag[s].s;
      const MagnetometerResidualSample& b = data_.mag[std::min(s + 1, data_.mag.size() - 1)].s;
      const double u = b.t_s > a.t_s ? std::clamp((t - a.t_s) / (b.t_s - a.t_s), 0.0, 1.0) : 0.0;
      ts.push_back(t);
      field.push_back(a.field_NED_mG + u * (b.field_NED_mG - a.field_NED_mG));
    }
    const std::vector<Eigen::Vector3d> p = Predict(ts, field);
    size_t corrected = 0;
    for (size_t j = j_begin; j < j_end; ++j) {
      FitSample& fs = data_.mag[j];
      fs.s.measured = fs.lowpassed_V;
      if (fs.s.weight == 0.0) continue;
      const double u = (fs.s.t_s - g0) / dt;
      const long kc = std::lround(u) - k_lo;
      if (std::abs(u - std::round(u)) > 1e-3 || kc - half < 0 || kc + half >= static_cast<long>(p.size())) continue;
      Eigen::Vector3d filtered = Eigen::Vector3d::Zero();
      for (int k = -half; k <= half; ++k) filtered += h[static_cast<size_t>(k + half)] * p[static_cast<size_t>(kc + k)];
      const Eigen::Vector3d correction = p[static_cast<size_t>(kc)] - filtered;
      if (!correction.allFinite()) continue;
      fs.s.measured += correction;
      ++corrected;
    }
    return corrected;
  }

  // Node i+1 from node i integrated over interval i (forward), or node i-1 from node i
  // integrated backward over interval i-1. Where the torque model fitted so far diverges there
  // (it is extrapolated to a lower, denser altitude: measured on 2 of 4 flights with a smaller
  // process noise), the new node is the torque-free continuation instead, and the growth's
  // solve fits the torque with the new interval's data.
  // The new node's interval is then regridded for its motion (Regrid).
  void ExtendForward(size_t i) {
    Extend(*iv_[i].grid, i, i + 1, iv_[i].t1);
    Regrid(i + 1);
  }
  void ExtendBackward(size_t i) {
    const auto flow = [this](double t) { return Flow(t); };
    const SpinGrid back = SpinGrid::Make(iv_[i].t0, iv_[i - 1].t0, std::abs(iv_[i].grid->step_s), flow);
    Extend(back, i, i - 1, iv_[i - 1].t0);
    Regrid(i - 1);
  }
  void Extend(const SpinGrid& grid, size_t from, size_t to, double t_s) {
    const Node& nd = nodes_[from];
    NodeFromTrack(SpinTrack<double>(grid, nd.q.data(), nd.rate.data(), aero_.data()), t_s, nodes_[to].q.data(),
                  nodes_[to].rate.data());
    if (NodePlausible(to)) return;
    // kappa ~ 2e-22 kappa_0 (the damping scales with kappa)
    const std::array<double, kSpinAeroSize> torque_free{-50.0, aero_[1], aero_[2], aero_[3]};
    NodeFromTrack(SpinTrack<double>(grid, nd.q.data(), nd.rate.data(), torque_free.data()), t_s, nodes_[to].q.data(),
                  nodes_[to].rate.data());
    if (!NodePlausible(to))
      throw ComputationError("joint estimator (dynamic): the motion integrated to " + std::to_string(t_s) +
                             " s is not finite (from node " + std::to_string(from) + ": h " +
                             std::to_string(nd.rate[0]) + " " + std::to_string(nd.rate[1]) + " " +
                             std::to_string(nd.rate[2]) + ", n " + std::to_string(nd.rate[3]) + "; torque model " +
                             std::to_string(aero_[0]) + " " + std::to_string(aero_[1]) + " " +
                             std::to_string(aero_[2]) + " " + std::to_string(aero_[3]) + ")");
  }
  // Finite, and a transverse angular momentum / I_t below kMaxH_rad_s.
  bool NodePlausible(size_t i) const {
    for (double v : nodes_[i].q)
      if (!std::isfinite(v)) return false;
    for (double v : nodes_[i].rate)
      if (!std::isfinite(v)) return false;
    return Eigen::Vector3d(nodes_[i].rate[0], nodes_[i].rate[1], nodes_[i].rate[2]).norm() < kMaxH_rad_s;
  }

  FitData& data_;
  const FlightConfig& config_;
  const Trajectory& trajectory_;
  const JointOptions& o_;
  std::vector<Interval> iv_;
  std::vector<Node> nodes_;
  // Per interval, its tracks at the last point evaluated (Build): with exact Jacobians, and with
  // those of dynamic_jacobian_step_factor.
  std::vector<std::array<std::shared_ptr<SpinTrackCache>, 2>> track_caches_;
  std::array<double, kSpinAeroSize> aero_{0.0, std::log(10000.0 / kScaleHeightPrior_m), 0.0, 0.0};
  CalibrationBlocks cal_;
  // The transverse inertia asymmetry c (models/spin_dynamics.h, SpinWobbleBasis): 0 through the
  // growth, free in the whole-window solves.
  std::array<double, kSpinWobbleSize> wobble_{};
  std::vector<double> h_scale_;  // per join, the factor on the h process noise (EstimateProcessNoise)
  std::vector<double> d_scale_;  // per join, the factor on the log torque random walk (the same)
  bool log_torque_free_ = true;  // false: the offsets held at 0 by their priors
  double h_sigma_ = 1e-4;        // the h process noise [rad/s/sqrt(s)] (growth, then the option's)
  double angle_sigma_scale_ = 1.0;  // on the photometer angles' sigmas (EstimateAngleNoise)
};

}  // namespace

namespace {

// SolveDynamicWindow's steps; local_aero_free: the torque model free in the growth's local solves
// (else held there, and fitted only where all active nodes are solved together).
void SolveDynamicWindowWith(FitData data, const FlightConfig& config, const Trajectory& trajectory,
                            const JointOptions& o, const SegmentBlocks& anchor, const CalibrationBlocks& cal,
                            bool local_aero_free, JointSolution* sol) {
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
  for (size_t i = alo; i < ahi; ++i) {
    NodeFromConing(cone, st.iv_[i].t0, st.nodes_[i].q.data(), st.nodes_[i].rate.data());
    st.Regrid(i);
  }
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
  // The growth with at least kGrowthHSigma of process noise: with less (1e-5) its local solves,
  // which see few data at the window's ends, took the torque model to its bounds on 1 flight of 4
  // and the integration diverged; the joins tighten to the option's value afterwards.
  constexpr double kGrowthHSigma = 1e-4;
  st.h_sigma_ = std::max(o.dynamic_h_sigma_rad_s_per_sqrt_s, kGrowthHSigma);
  // The log torque offsets held at 0 through the growth (free there, its local solves with few
  // data found offsets at their bounds on the damping flight, and the solves after diverged).
  st.log_torque_free_ = false;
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
      sc.aero_free = local_aero_free;
      st.Solve(sc, 20);
    }
    if (ahi < n) {
      st.ExtendForward(ahi - 1);
      ++ahi;
      const size_t lo = ahi > alo + w ? ahi - w : alo;
      Scope sc = window(lo, ahi, lo, ahi, stride);
      sc.join_lo = lo > alo ? lo - 1 : alo;
      sc.join_hi = ahi - 1;
      sc.aero_free = local_aero_free;
      st.Solve(sc, 20);
    }
    // All active nodes together every 5 steps where the local solves hold the torque model,
    // which only these solves fit then (a 6 deg cone: at 20, the local solves misfit from ~320 s
    // on as the descent's torque grew, 0.2-0.3 V; at 5, 0.0015 deg, err/sigma 0.73). Where the
    // local solves fit it, the coarse solve below is the first of all nodes together: every 20
    // steps until session 14 (seeds 1-4: every 10 gave the same errors to 1e-4 deg in twice the
    // time), then never, which saved 0.05-0.07 s of seed 1's 0.17 s growth with the benches the
    // same to 3 digits but the damping flight's RMS 0.0107 -> 0.0109 deg (seed 5: 0.0158 ->
    // 0.0162), and all 48 geometry flights solved.
    if (!local_aero_free && ++steps % 5 == 0) st.Solve(active(stride), 20);
  }
  // ---- Everything free, first on the growth's subset of the samples, then on all of them; the
  // noise from the anchor's intervals; once more. ----
  stage.Mark("growth");
  st.h_sigma_ = o.dynamic_h_sigma_rad_s_per_sqrt_s;
  st.log_torque_free_ = o.dynamic_log_torque;
  Scope coarse = active(stride);
  coarse.cal_free = true;
  st.RegridAll();  // for the torque model fitted by the growth
  st.LowpassPrediction();  // on the growth's track; again before the all-sample solve
  st.Solve(coarse, o.max_iterations);
  stage.Mark("coarse_solve");
  {  // A growth far from the motion is not worth the noise passes (SolveDynamicWindow). (Not at
     // kFailedFitFactor: the mismatch flight with its log torque offsets held is 4x here, 1x after.)
    const Eigen::Vector3d rms = st.MagRms(0, n);
    if (!(rms.array() <= kHopelessGrowthFactor * data.constants.sigma.array()).all()) {
      char buf[200];
      if (rms.allFinite())
        std::snprintf(buf, sizeof buf,
                      "joint estimator (dynamic): magnetometer residuals %.3g %.3g %.3g V at the end of the growth, against "
                      "the anchor's %.3g %.3g %.3g V",
                      rms(0), rms(1), rms(2), data.constants.sigma(0), data.constants.sigma(1), data.constants.sigma(2));
      else
        std::snprintf(buf, sizeof buf, "joint estimator (dynamic): the integration diverged in the growth");
      throw ComputationError(buf);
    }
  }
  // The noise of the photometer angles and the process noise from the data, each pass solved again.
  for (int pass = 0; pass < kMaxNoisePasses && o.estimate_process_noise; ++pass) {
    const double change = std::max(st.EstimateAngleNoise(), st.EstimateProcessNoise(coarse));
    sol->noise_passes = pass + 1;
    if (!(change > std::log(1.2))) break;
    st.Solve(coarse, o.max_iterations, kNoisePassExtrapolatedChange);
  }
  sol->angle_sigma_scale = st.angle_sigma_scale_;
  stage.Mark("process_noise");
  Scope all = active(1);
  all.cal_free = true;
  st.RegridAll();
  st.LowpassPrediction();
  // Each interval's magnetometer sigma from its residuals on all samples at the passes'
  // solution, at least the anchor's (the passes' subset shares their noise), then one solve on
  // all samples. (An all-sample solve before the reweighting, as until session 9, took 2
  // Jacobians more for the same clean and damping benches to 3 digits; mismatch 0.0297 -> 0.0300
  // deg.)
  size_t an_lo = st.IntervalAt(anchor.t_begin_s), an_hi = st.IntervalAt(anchor.t_end_s - 1e-6) + 1;
  const std::vector<Stage::MagSquares> passes_squares = st.MagSquaresPerInterval(0, n);
  data.constants.sigma = Stage::RmsOf(passes_squares, an_lo, an_hi).cwiseMax(Eigen::Vector3d::Constant(1e-4));
  data.piece_sigma.assign(n, data.constants.sigma);
  std::vector<Eigen::Vector3d> rms(n);
  for (size_t i = 0; i < n; ++i) {
    rms[i] = Stage::RmsOf(passes_squares, i, i + 1);
    if (rms[i].allFinite() && rms[i].minCoeff() > 0.0) data.piece_sigma[i] = rms[i].cwiseMax(data.constants.sigma);
  }
  const ceres::Solver::Summary summary = st.Solve(all, o.max_iterations);
  stage.Mark("all_samples_solve");
  sol->seconds_solve += Seconds(t_solve, Clock::now());
  sol->converged = summary.termination_type == ceres::CONVERGENCE;
  sol->termination = summary.message;
  sol->iterations = static_cast<int>(summary.iterations.size());
  sol->final_cost = summary.final_cost;
  if (!summary.IsSolutionUsable()) throw ComputationError("joint estimator (dynamic): no usable solve: " + summary.message);

  // ---- Covariance. ----
  const auto t_cov = Clock::now();
  ceres::Problem final_problem;
  std::vector<std::pair<size_t, ceres::ResidualBlockId>> mag_blocks, join_blocks;
  st.Build(all, &final_problem, &join_blocks, &mag_blocks);
  std::vector<int> node_col;
  const std::vector<double*> blocks = st.FreeBlocks(final_problem, &node_col);
  std::vector<std::string> names;
  int col = 0;
  for (size_t i = 0; i < n; ++i) {
    if (node_col[i] < 0) throw ComputationError("joint estimator (dynamic): node " + std::to_string(i) + " not solved");
    const std::string p = "node" + std::to_string(i) + ".";
    for (const char* nm : {"q.tangent_1", "q.tangent_2", "q.tangent_3", "h_N_rad_s", "h_E_rad_s", "h_D_rad_s",
                           "spin_rate_rad_s", "log_torque"})
      names.push_back(p + nm);
    static_assert(kNodeTangentSize == 8);
    col += kNodeTangentSize;
  }
  const int aero_col = col;
  for (const char* nm : {"aero.a0", "aero.a1", "aero.a2", "aero.damping_s"}) names.push_back(nm);
  static_assert(kSpinAeroSize == 4);
  const int cal_col = col + kSpinAeroSize;
  for (const std::string& nm : CalibrationNames()) names.push_back(nm);
  // The inertia asymmetry last (FreeBlocks), where the magnetometer holds it.
  const int wobble_col = final_problem.HasParameterBlock(st.wobble_.data()) ? static_cast<int>(names.size()) : -1;
  if (wobble_col >= 0)
    for (const char* nm : {"inertia.asymmetry_c1", "inertia.asymmetry_c2"}) names.push_back(nm);
  static_assert(kSpinWobbleSize == 2);
  EvaluatedRows evaluated;
  const Eigen::MatrixXd cov = TangentCovariance(&final_problem, blocks, {}, names, &sol->observability,
                                                o.covariance_cluster_s > 0.0 ? &evaluated : nullptr);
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
  // The covariance columns interval i's attitude depends on: its node's tangent, then the torque
  // model's, then the inertia asymmetry's (where estimated).
  const auto attitude_columns = [&](size_t i) {
    std::vector<int> idx;
    for (int c = 0; c < kNodeTangentSize; ++c) idx.push_back(node_col[i] + c);
    for (int c = 0; c < kSpinAeroSize; ++c) idx.push_back(aero_col + c);
    for (int c = 0; c < kSpinWobbleSize && wobble_col >= 0; ++c) idx.push_back(wobble_col + c);
    return idx;
  };
  // The attitude blocks' cluster-robust covariance: the magnetometer rows in clusters of
  // covariance_cluster_s within each interval, the joins' attitude rows exact.
  std::vector<Eigen::MatrixXd> robust;
  if (o.covariance_cluster_s > 0.0) {
    RobustRows rows;
    for (const auto& [i, id] : join_blocks) rows.exact.emplace_back(id, kSpinDefectAttitudeRows);
    int cluster = 0;
    for (const auto& [i, id] : mag_blocks) {
      rows.clustered.push_back(id);
      // The block's groups are its clusters (Build).
      const auto* cost = dynamic_cast<const DynamicMagnetometerCost*>(final_problem.GetCostFunctionForResidualBlock(id));
      if (!cost) throw ComputationError("joint estimator (dynamic): a magnetometer block of another kind");
      for (int group_rows : cost->GroupRows()) rows.cluster_of_row.insert(rows.cluster_of_row.end(), group_rows, cluster++);
    }
    std::vector<std::vector<int>> sets(n + 1);
    for (size_t i = 0; i < n; ++i) sets[i] = attitude_columns(i);
    for (int c = aero_col; c < static_cast<int>(cov.rows()); ++c) sets[n].push_back(c);  // the flight's own
    robust = ClusterRobustCovariance(evaluated, cov, rows, sets);
  }
  // The flight's parameters (torque model, calibration, inertia asymmetry) with the sigmas of the
  // same covariance as the attitude's: the cluster-robust one where it is computed. (The model
  // covariance counts the low-passed samples as independent: the asymmetry's estimates had
  // scattered 1.3-1.6x its sigmas, session 12.)
  {
    const int n_global = static_cast<int>(cov.rows()) - aero_col;
    const Eigen::MatrixXd P_global = robust.empty() ? Eigen::MatrixXd(cov.bottomRightCorner(n_global, n_global)) : robust.back();
    const auto sigma = [&](int col) { return std::sqrt(std::max(P_global(col - aero_col, col - aero_col), 0.0)); };
    for (int i = 0; i < kSpinAeroSize; ++i) sol->parameters.push_back({names[aero_col + i], st.aero_[i], sigma(aero_col + i)});
    AppendCalibrationParameters(st.cal_, P_global, cal_col - aero_col, &sol->parameters);
    for (int i = 0; i < kSpinWobbleSize && wobble_col >= 0; ++i)
      sol->parameters.push_back(
          {names[static_cast<size_t>(wobble_col + i)], st.wobble_[static_cast<size_t>(i)], sigma(wobble_col + i)});
  }
  sol->seconds_covariance = Seconds(t_cov, Clock::now());
  stage.Mark("covariance");

  // ---- Per interval: residual RMS, inflation, the osculating coning of its node. ----
  sol->pieces.clear();
  sol->piece_magnetometer_rms_v.clear();
  sol->piece_covariance_inflation.clear();
  sol->piece_process_noise_h.clear();
  sol->piece_log_torque.clear();
  sol->piece_log_torque_sigma.clear();
  sol->piece_process_noise_log_torque.clear();
  sol->node_times_s.clear();
  std::vector<double> inflation(n, 1.0);
  const std::vector<Stage::MagSquares> final_squares = st.MagSquaresPerInterval(0, n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d r = Stage::RmsOf(final_squares, i, i + 1);
    const Eigen::Vector3d ratio = r.cwiseQuotient(data.constants.sigma);
    if (ratio.allFinite() && r.minCoeff() > 0.0) inflation[i] = std::max(1.0, ratio.squaredNorm() / 3.0);
    sol->piece_magnetometer_rms_v.push_back(r);
    sol->piece_covariance_inflation.push_back(inflation[i]);
    sol->piece_process_noise_h.push_back(st.h_sigma_ * st.HScale(i));
    sol->piece_log_torque.push_back(st.nodes_[i].rate[kSpinNodeRateLogTorque]);
    const int d_col = node_col[i] + 3 + kSpinNodeRateLogTorque;  // after q's 3 tangent columns
    sol->piece_log_torque_sigma.push_back(std::sqrt(std::max(cov(d_col, d_col), 0.0)));
    sol->piece_process_noise_log_torque.push_back(o.dynamic_log_torque_sigma_per_sqrt_s * st.DScale(i));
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
  sol->magnetometer_rms_v = Stage::RmsOf(final_squares, 0, n);
  sol->magnetometer_rejected = data.rejected;
  sol->magnetometer_spikes = data.spikes;
  sol->magnetometer_used = data.mag.size() - data.rejected;

  // ---- Attitude with the axis covariance through the integration from its node (node tangent
  // kNodeTangentSize + torque model kSpinAeroSize + the inertia asymmetry kSpinWobbleSize where
  // estimated, finite differences), scaled by its interval's inflation. ----
  const int kCols = kNodeTangentSize + kSpinAeroSize + (wobble_col >= 0 ? kSpinWobbleSize : 0);
  const int kMotionCols = kNodeTangentSize + kSpinAeroSize;
  const double step = 1.0 / o.output_rate_hz;
  const int n_out = static_cast<int>(std::floor((sol->t_end_s - sol->t_begin_s) / step + 1e-9)) + 1;
  sol->attitude.rows.clear();
  const ceres::EigenQuaternionManifold qm;
  size_t current = n;
  std::vector<SpinTrack<double>> tracks;
  std::vector<Node> perturbed_nodes;
  std::vector<std::array<double, kSpinAeroSize>> perturbed_aero;
  Eigen::MatrixXd P(kCols, kCols), P_model(kCols, kCols), J(2, kCols);
  bool first_of_interval = false;
  const double hstep = 1e-6;
  for (int k = 0; k < n_out; ++k) {
    const double t = sol->t_begin_s + k * step;
    const size_t i = st.IntervalAt(t);
    if (i != current) {
      current = i;
      tracks.clear();
      perturbed_nodes.assign(kMotionCols + 1, st.nodes_[i]);
      perturbed_aero.assign(kMotionCols + 1, st.aero_);
      for (int c = 0; c < kMotionCols; ++c) {
        Node& nd = perturbed_nodes[static_cast<size_t>(c + 1)];
        if (c < 3) {
          double delta[3] = {c == 0 ? hstep : 0.0, c == 1 ? hstep : 0.0, c == 2 ? hstep : 0.0};
          qm.Plus(st.nodes_[i].q.data(), delta, nd.q.data());
        } else if (c < kNodeTangentSize) {
          nd.rate[static_cast<size_t>(c - 3)] += hstep;
        } else {
          perturbed_aero[static_cast<size_t>(c + 1)][static_cast<size_t>(c - kNodeTangentSize)] += hstep;
        }
      }
      tracks.reserve(kMotionCols + 1);
      for (int c = 0; c <= kMotionCols; ++c) {
        const Node& nd = perturbed_nodes[static_cast<size_t>(c)];
        tracks.emplace_back(*st.iv_[i].grid, nd.q.data(), nd.rate.data(), perturbed_aero[static_cast<size_t>(c)].data());
      }
      const std::vector<int> idx = attitude_columns(i);
      for (int a = 0; a < kCols; ++a)
        for (int b = 0; b < kCols; ++b) P(a, b) = cov(idx[static_cast<size_t>(a)], idx[static_cast<size_t>(b)]);
      P_model = P;
      if (robust.empty()) P *= inflation[i];
      else P = robust[i];
      first_of_interval = true;
    }
    // The wobble's turn d = D c of the solution's track, on the perturbed tracks too (its own
    // dependence on the motion is ~1e-4 of the attitude's); D's columns give the asymmetry's.
    const SpinState<double> s0 = tracks[0].StateAt(t);
    const Eigen::Matrix3d R0 = SpinTrack<double>::Rotation(s0, tracks[0].spin_rate() * (t - tracks[0].grid().t0_s));
    const Eigen::Matrix<double, 3, kSpinWobbleSize> D =
        SpinWobbleBasis<double>(R0.col(0), R0.col(1), s0.h, tracks[0].spin_rate());
    const Eigen::Vector3d d = D * Eigen::Vector2d(st.wobble_[0], st.wobble_[1]);
    const Eigen::Matrix3d R = TurnedBy(R0, d);
    // The axis error (d_el, cos(el) d_az: AxisTangentError's) of a perturbed axis v to first order
    // in its hstep perturbation: its difference from the axis along the directions of increasing
    // elevation and azimuth (without two atan2 per column and epoch: 228k on a whole flight).
    const Eigen::Vector3d a_ref = AxisN(R);
    const ElAz ref = ElAzFromN(a_ref);
    const double se = std::sin(ref.el_rad), ce = std::cos(ref.el_rad);
    const double sa = std::sin(ref.az_rad), ca = std::cos(ref.az_rad);
    const Eigen::Vector3d u_el(-se * ca, -se * sa, ce), u_az(-sa, ca, 0.0);
    const auto tangent_error = [&](const Eigen::Vector3d& v_N) {
      const Eigen::Vector3d dv = v_N - a_ref;
      return Eigen::Vector2d(u_el.dot(dv), u_az.dot(dv));
    };
    // (The axis alone: the body +x of a track's rotation is its state's e, whatever the roll.)
    for (int c = 0; c < kMotionCols; ++c) {
      const Eigen::Vector3d e = tracks[static_cast<size_t>(c + 1)].StateAt(t).e;
      J.col(c) = tangent_error(NeuFromNed<double>(TurnedVector(e, d))) / hstep;
    }
    const Eigen::Vector3d e0 = R0.col(0);
    for (int c = kMotionCols; c < kCols; ++c) {
      const Eigen::Vector3d dc = d + D.col(c - kMotionCols) * hstep;
      J.col(c) = tangent_error(NeuFromNed<double>(TurnedVector(e0, dc))) / hstep;
    }
    const Eigen::Matrix2d P_axis = J * P * J.transpose();
    if (first_of_interval && !robust.empty()) {
      const double model = (J * P_model * J.transpose()).trace();
      if (model > 0.0) sol->piece_covariance_inflation[i] = P_axis.trace() / model;
    }
    first_of_interval = false;
    sol->attitude.rows.push_back(AttitudeRowWithAxisCovariance(t, R, P_axis));
  }

  stage.Mark("attitude");
  // ---- Lunar residual statistics. ----
  LunarResidualStatistics(
      data, [&](double t) { return st.Track(st.IntervalAt(t)).RotationAt(t); }, st.cal_, o, sol);
  stage.Mark("lunar_statistics");
}

}  // namespace

void SolveDynamicWindow(const FitData& data, const FlightConfig& config, const Trajectory& trajectory,
                        const JointOptions& o, const SegmentBlocks& anchor, const CalibrationBlocks& cal,
                        JointSolution* sol) {
  // The growth's local solves see one end of the flight: with the torque model free there each
  // fits it to its own altitudes. That follows the flights the model lacks something on (with it
  // held, configs/sim/a09_209_1_damping.yaml gave 11.5 deg over 5 seeds instead of 0.011, the
  // mismatch flight err/sigma 1.59 instead of 1.10), but on a flight with a 12 deg cone the two
  // ends pulled it back and forth until the integration at the other end diverged and no solve
  // was usable. So that is the fallback: the torque model held in the local solves and fitted
  // where all active nodes are solved together, every 5 steps (the 12 deg cone 0.0015 deg,
  // err/sigma 0.75; a 6 deg cone, which neither followed before, 0.0015 deg, 0.73).
  // A try failed when no solve was usable (ComputationError, also for a growth 20x off), or when
  // its residuals are 3x above the torque-free anchor's (data.constants.sigma here) or leave 1%
  // of the data's spread: the motion was not followed (the 12 deg cone, seed 3: 0.26-0.38 V
  // against the anchor's 0.0024-0.0029 V, 18.8 deg with sigmas of 1.7 deg).
  const Eigen::Vector3d anchor_noise_v = data.constants.sigma;
  sol->anchor_noise_v = anchor_noise_v;
  const Eigen::Vector3d signal_v = SignalRmsV(data);
  const auto misfit = [&](const JointSolution& s) {
    return !(s.magnetometer_rms_v.array() <= kFailedFitFactor * anchor_noise_v.array()).all() ||
           LeavesDataUnexplained(s.magnetometer_rms_v, signal_v);
  };
  const JointSolution before = *sol;
  const auto t_first = Clock::now();
  std::string failure;
  bool first_usable = false;
  try {
    SolveDynamicWindowWith(data, config, trajectory, o, anchor, cal, true, sol);
    first_usable = true;
    if (misfit(*sol)) {
      char buf[200];
      std::snprintf(buf, sizeof buf,
                    "magnetometer residuals %.3g %.3g %.3g V against the anchor's %.3g %.3g %.3g V and the data's "
                    "spread %.3g V",
                    sol->magnetometer_rms_v(0), sol->magnetometer_rms_v(1), sol->magnetometer_rms_v(2),
                    anchor_noise_v(0), anchor_noise_v(1), anchor_noise_v(2), signal_v.norm());
      failure = buf;
    }
  } catch (const ComputationError& e) {
    failure = e.what();
  }
  if (failure.empty()) return;
  const double first_s = Seconds(t_first, Clock::now());
  const JointSolution first = first_usable ? *sol : before;
  std::vector<std::pair<std::string, double>> stages = sol->stage_seconds;
  for (size_t k = before.stage_seconds.size(); k < stages.size(); ++k) stages[k].first = "failed_" + stages[k].first;
  *sol = before;
  sol->stage_seconds = stages;
  sol->growth_fallback = failure;
  std::string fallback_failure;
  try {
    SolveDynamicWindowWith(data, config, trajectory, o, anchor, cal, false, sol);
    sol->seconds_solve += first_s;  // the first try's time is the run's too
  } catch (const ComputationError& e) {
    if (!first_usable) throw ComputationError(failure + "; with the torque model held in the growth's local solves: " + e.what());
    fallback_failure = e.what();
  }
  // The first try's misfit, when the fallback failed or misfits more.
  if (first_usable &&
      (!fallback_failure.empty() || (misfit(*sol) && first.magnetometer_rms_v.norm() < sol->magnetometer_rms_v.norm()))) {
    std::vector<std::pair<std::string, double>> all_stages = sol->stage_seconds;  // both tries'
    *sol = first;
    sol->stage_seconds = std::move(all_stages);
    sol->seconds_solve += Seconds(t_first, Clock::now()) - first_s;  // and the fallback's time
    sol->growth_fallback = failure + "; the fallback's " +
                           (fallback_failure.empty() ? std::string("residuals were larger") : fallback_failure) +
                           ": the first try kept";
  }
  sol->fit_failed = misfit(*sol);
}

}  // namespace spinaxis::joint_detail

// \brief Residuals of the joint estimator's dynamic model: the flight as a chain of nodes whose
// motion between them is integrated under the aerodynamic restoring torque (models/spin_dynamics.h),
// multiple shooting style.
//
// Parameter blocks (per node i at time t_i; per flight):
//   node_q[4]     q_NED_B at t_i, Eigen order [x, y, z, w] (ceres::EigenQuaternionManifold)
//   node_rate[5]  h_NED = H / I_t [rad/s] (3), spin rate n = omega_x [rad/s], log torque offset d
//                 [-]: the interval's torque is the model's times exp(d) (models/spin_dynamics.h)
//   aero[4]       a0, a1, a2 of kappa, a3 of the pitch damping (models/spin_dynamics.h)
//   bias[9], induced[9], clock[1], lunar_mu[1]  as problems/joint_parameters.h; the motor
//                 line's motor[7] is a constant of the magnetometer residual (not estimated here)
//   wobble[2]     the transverse inertia asymmetry c (models/spin_dynamics.h, SpinWobbleBasis): the
//                 magnetometer's attitude is the track's turned by it. The lunar rows leave it out:
//                 its 1e-4 rad at 2x the spin is ~1e-3 of their sigma (1 ms x 35 rad/s).
// Interval i = [t_i, t_{i+1}) is integrated from node i on its own SpinGrid (shared, constant).
//
// Residuals, one functor per interval for each kind (every sample of the interval shares one
// integration). The autodiff functors below are the reference; the costs the estimator uses
// (DynamicMagnetometerCost, DynamicLunarCost, SpinNodeDefectCost) share one SpinTrackCache per
// interval, so the interval is integrated once per evaluation point, not once per functor:
//   DynamicMagnetometerResidual  3 rows per sample: w_i e_ij / sigma_j, e from
//                                MagnetometerChain (problems/magnetometer_residual.h) with the body
//                                field R(t_i)^T f_NED_i, R with the wobble
//   DynamicLunarResidual         1 row per item: a readout's plane residual g / sigma_g, or a lunar
//                                angle's wrapped error / sigma (problems/lunar_residuals.h's
//                                geometry, at t_stamp - clock)
//   SpinNodeDefectResidual       8 rows: node i integrated to t_{i+1} against node i+1: attitude
//                                (small-angle vee of R_{i+1}^T R_int) / sigma_att, (h_int -
//                                h_{i+1}) / sigma_h, (n_i - n_{i+1}) / sigma_n, (d_i - d_{i+1}) /
//                                sigma_d. sigma_h, sigma_n and sigma_d carry the process noise (a
//                                torque the model lacks: a random walk of the torque's log scale
//                                for an atmosphere or aerodynamics the model's form does not
//                                follow), the attitude's is only numerical.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include <ceres/ceres.h>
#include <Eigen/Core>

#include "models/errors.h"
#include "models/lunar_sensor.h"
#include "models/spin_dynamics.h"
#include "problems/joint_parameters.h"
#include "problems/magnetometer_residual.h"

namespace spinaxis {

/// Jets of the interval's node and torque model: node q (slots 0-3), node rate (4-8), aero (9-12);
/// slot 13 is padding, always 0: Eigen vectorises the derivative arithmetic of an even number of
/// slots (perf on seed 1: 38% of a whole-window reprocessing was in it; padding 11 slots to 12
/// made the reprocessing 4% faster with the same solution to the last bit). The lunar and defect
/// costs' wider Jets are even too.
constexpr int kSpinNodeSlots = kSpinNodeQSize + kSpinNodeRateSize + kSpinAeroSize;
constexpr int kSpinAeroSlot = kSpinNodeQSize + kSpinNodeRateSize;  ///< aero's first slot
constexpr int kSpinNodeJetSize = kSpinNodeSlots + kSpinNodeSlots % 2;
using SpinNodeJet = ceres::Jet<double, kSpinNodeJetSize>;
constexpr int kSpinDefectRows = 8;  ///< SpinNodeDefectResidual's rows
constexpr int kSpinDefectAttitudeRows = 3;  ///< its first rows: the attitude continuity

/// [v]x, the matrix of v x (.).
inline Eigen::Matrix3d CrossMatrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v(2), v(1), v(2), 0.0, -v(0), -v(1), v(0), 0.0;
  return m;
}

/// The attitude sensitivities of a SpinNodeJet track at its grid points, for per-sample
/// Jacobians in doubles: phi[k] (3 x kSpinNodeSlots) is the derivative of the small rotation
/// (NED) of the non-rolling frame [e, y, e x y] at t_k with respect to each slot, so that a
/// perturbation moves R_NED_B to (I + [phi d]x) R_NED_B. Between grid points the cubic Lagrange
/// through the four nearest (the sensitivities vary with the coning, not the spin: ~1e-6 relative
/// at 0.05 s steps, tests/problems/dynamic_residuals_test.cc); the roll psi = n (t - t_0) adds
/// e (t - t_0) to the spin rate's column.
class SpinTrackTangents {
 public:
  using Phi = Eigen::Matrix<double, 3, kSpinNodeSlots>;

  explicit SpinTrackTangents(const SpinTrack<SpinNodeJet>& track)
      : t0_s_(track.grid().t0_s), step_s_(track.grid().step_s), steps_(track.grid().steps) {
    phi_.resize(static_cast<size_t>(steps_) + 1);
    for (int k = 0; k <= steps_; ++k) {
      const SpinState<SpinNodeJet>& s = track.GridState(k);
      Eigen::Matrix<SpinNodeJet, 3, 3> RJ;
      RJ.col(0) = s.e;
      RJ.col(1) = s.y;
      RJ.col(2) = s.e.cross(s.y);
      Eigen::Matrix3d R;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) R(a, b) = RJ(a, b).a;
      Phi& phi = phi_[static_cast<size_t>(k)];
      for (int c = 0; c < kSpinNodeSlots; ++c) {
        Eigen::Matrix3d dR;
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) dR(a, b) = RJ(a, b).v(c);
        const Eigen::Matrix3d W = dR * R.transpose();  // skew for an orthonormal R
        phi.col(c) = 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
      }
    }
  }

  /// False when the integration left the finite numbers (SpinTrack::Finite).
  bool Finite() const { return phi_.back().allFinite(); }

  /// The sensitivity of R_NED_B at t [s] (within a step of the grid), e the axis there (NED).
  Phi At(double t_s, const Eigen::Vector3d& e_NED) const {
    const double u = (t_s - t0_s_) / step_s_;
    const int m = std::min(4, steps_ + 1);
    const int base = std::clamp(static_cast<int>(std::floor(u)) - 1, 0, steps_ + 1 - m);
    Phi out = Phi::Zero();
    for (int j = 0; j < m; ++j) {
      double w = 1.0;
      for (int i = 0; i < m; ++i)
        if (i != j) w *= (u - (base + i)) / static_cast<double>(j - i);
      out += w * phi_[static_cast<size_t>(base + j)];
    }
    out.col(kSpinNodeQSize + kSpinNodeRateN) += e_NED * (t_s - t0_s_);
    return out;
  }

 private:
  double t0_s_, step_s_;
  int steps_;
  std::vector<Phi> phi_;
};

/// The motion of one interval integrated at the last parameter values asked for, in doubles and
/// in SpinNodeJet, shared by the interval's costs: the solver evaluates every block at one point,
/// so the magnetometer, lunar and defect costs of an interval integrate once there instead of
/// three times. Thread-safe (a mutex; a track handed out stays valid while another is built).
///
/// The SpinNodeJet track, which only gives the costs their Jacobians (their residuals always come
/// from the double track on the interval's grid), may be integrated on a grid jacobian_step_factor
/// times coarser (SpinGrid::Coarsened; the factor must divide the grid's steps, else the grid's own
/// is used). Its 14-slot Jets were about half of the growth's time (at twice the step seed 1's
/// growth took 0.73 s instead of 1.00 s); at twice the step the
/// derivatives differ from the fine grid's by RK4's h^4 error on the sensitivities (5e-6 of their
/// scale in tests/problems/dynamic_residuals_test.cc), which moves a Gauss-Newton step, not the
/// optimum: the residuals are the fine grid's.
class SpinTrackCache {
 public:
  /// Throws InputError without a grid or with jacobian_step_factor < 1.
  explicit SpinTrackCache(std::shared_ptr<const SpinGrid> grid, int jacobian_step_factor = 1)
      : grid_(std::move(grid)) {
    if (!grid_) throw InputError("spin track cache: no grid");
    if (jacobian_step_factor < 1) throw InputError("spin track cache: the Jacobian step factor must be >= 1");
    jet_grid_ = jacobian_step_factor > 1 && grid_->steps % jacobian_step_factor == 0
                    ? std::make_shared<const SpinGrid>(grid_->Coarsened(jacobian_step_factor))
                    : grid_;
  }
  SpinTrackCache(const SpinTrackCache&) = delete;
  SpinTrackCache& operator=(const SpinTrackCache&) = delete;

  const std::shared_ptr<const SpinGrid>& grid() const { return grid_; }
  /// The grid of the SpinNodeJet track (the interval's, or coarser).
  const std::shared_ptr<const SpinGrid>& jacobian_grid() const { return jet_grid_; }

  /// The track from node (q [4], rate [5]) under aero [kSpinAeroSize], in doubles.
  std::shared_ptr<const SpinTrack<double>> Track(const double* q, const double* rate, const double* aero) const {
    const std::array<double, kSpinNodeSlots> key = Key(q, rate, aero);
    std::lock_guard<std::mutex> lock(mutex_);
    if (!track_ || key != track_key_) {
      track_ = std::make_shared<const SpinTrack<double>>(*grid_, q, rate, aero);
      track_key_ = key;
    }
    return track_;
  }

  /// The same track in SpinNodeJet (derivatives w.r.t. q, rate and aero).
  std::shared_ptr<const SpinTrack<SpinNodeJet>> JetTrack(const double* q, const double* rate,
                                                         const double* aero) const {
    std::lock_guard<std::mutex> lock(mutex_);
    UpdateJetTrack(q, rate, aero);
    return jet_track_;
  }

  /// The attitude sensitivities of that track at its grid points.
  std::shared_ptr<const SpinTrackTangents> Tangents(const double* q, const double* rate, const double* aero) const {
    std::lock_guard<std::mutex> lock(mutex_);
    UpdateJetTrack(q, rate, aero);
    return tangents_;
  }

 private:
  // Under the lock.
  void UpdateJetTrack(const double* q, const double* rate, const double* aero) const {
    const std::array<double, kSpinNodeSlots> key = Key(q, rate, aero);
    if (!jet_track_ || key != jet_key_) {
      SpinNodeJet qj[kSpinNodeQSize], rj[kSpinNodeRateSize], aj[kSpinAeroSize];
      for (int k = 0; k < kSpinNodeQSize; ++k) qj[k] = SpinNodeJet(q[k], k);
      for (int k = 0; k < kSpinNodeRateSize; ++k) rj[k] = SpinNodeJet(rate[k], kSpinNodeQSize + k);
      for (int k = 0; k < kSpinAeroSize; ++k) aj[k] = SpinNodeJet(aero[k], kSpinAeroSlot + k);
      jet_track_ = std::make_shared<const SpinTrack<SpinNodeJet>>(*jet_grid_, qj, rj, aj);
      tangents_ = std::make_shared<const SpinTrackTangents>(*jet_track_);
      jet_key_ = key;
    }
  }

  static std::array<double, kSpinNodeSlots> Key(const double* q, const double* rate, const double* aero) {
    std::array<double, kSpinNodeSlots> key;
    std::copy(q, q + kSpinNodeQSize, key.begin());
    std::copy(rate, rate + kSpinNodeRateSize, key.begin() + kSpinNodeQSize);
    std::copy(aero, aero + kSpinAeroSize, key.begin() + kSpinAeroSlot);
    return key;
  }

  std::shared_ptr<const SpinGrid> grid_, jet_grid_;
  mutable std::mutex mutex_;
  mutable std::shared_ptr<const SpinTrack<double>> track_;
  mutable std::shared_ptr<const SpinTrack<SpinNodeJet>> jet_track_;
  mutable std::shared_ptr<const SpinTrackTangents> tangents_;
  mutable std::array<double, kSpinNodeSlots> track_key_{}, jet_key_{};
};

/// A SpinNodeJet carried into a wider Jet (its kSpinNodeSlots slots first, the rest zero).
template <int N>
ceres::Jet<double, N> LiftSpinNodeJet(const SpinNodeJet& x) {
  static_assert(N >= kSpinNodeSlots);
  ceres::Jet<double, N> y(x.a);
  y.v.template head<kSpinNodeSlots>() = x.v.template head<kSpinNodeSlots>();
  return y;
}

/// Magnetometer samples of one interval against the integrated motion of its node.
class DynamicMagnetometerResidual {
 public:
  /// grid: the interval's integration grid (from t_i); samples: with weights (0 excludes);
  /// constants: the chain (sigma per axis); motor: the motor line's block (constant here).
  /// Throws InputError on bad constants, no samples, or a non-finite weighted sample.
  DynamicMagnetometerResidual(std::shared_ptr<const SpinGrid> grid,
                              std::vector<MagnetometerResidualSample> samples,
                              const MagnetometerChainConstants& constants,
                              const std::array<double, kMotorSize>& motor)
      : grid_(std::move(grid)), samples_(std::move(samples)), constants_(constants), motor_(motor) {
    constants_.Check(MagnetometerOutput::kVolts);
    if (!grid_ || samples_.empty()) throw InputError("dynamic magnetometer residual: no grid or no samples");
    for (MagnetometerResidualSample& s : samples_) {
      if (!(s.weight >= 0.0 && std::isfinite(s.weight)) || !std::isfinite(s.t_s))
        throw InputError("dynamic magnetometer residual: bad weight or time at t = " + std::to_string(s.t_s) + " s");
      if (s.weight == 0.0) {
        s.measured.setZero();
        s.field_NED_mG.setZero();
      } else if (!s.measured.allFinite() || !s.field_NED_mG.allFinite()) {
        throw InputError("dynamic magnetometer residual: non-finite sample at t = " + std::to_string(s.t_s) + " s");
      }
    }
    // The motor line is a constant here: its value at each sample once (four sines a sample had
    // been ~4% of a whole-flight reprocessing).
    const std::array<double, kBiasSize> no_bias{};
    const std::array<double, kInducedSize> no_induced{};
    const MagnetometerChain<double> chain(constants_, no_bias.data(), no_induced.data(), motor_.data());
    line_mG_.reserve(samples_.size());
    for (const MagnetometerResidualSample& s : samples_) line_mG_.push_back(MotorInterferenceMg(chain.motor_line(), s.t_s));
    if (!line_mG_.empty() && !std::isfinite(line_mG_.back().sum())) throw InputError("dynamic magnetometer residual: non-finite motor line");
  }

  int NumResiduals() const { return 3 * static_cast<int>(samples_.size()); }

  template <typename T>
  bool operator()(const T* node_q, const T* node_rate, const T* aero, const T* bias, const T* induced,
                  const T* wobble, T* residual) const {
    const SpinTrack<T> track(*grid_, node_q, node_rate, aero);
    return Residuals(track, bias, induced, wobble, residual);
  }

  /// The residuals on a given track of this interval.
  template <typename T>
  bool Residuals(const SpinTrack<T>& track, const T* bias, const T* induced, const T* wobble, T* residual) const {
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    std::array<T, kMotorSize> motor;
    for (int k = 0; k < kMotorSize; ++k) motor[static_cast<size_t>(k)] = T(motor_[static_cast<size_t>(k)]);
    const MagnetometerChain<T> chain(constants_, bias, induced, motor.data());
    bool unwobbled = false;
    if constexpr (std::is_same_v<T, double>) unwobbled = wobble[0] == 0.0 && wobble[1] == 0.0;
    for (size_t i = 0; i < samples_.size(); ++i) {
      const MagnetometerResidualSample& s = samples_[i];
      T* r = residual + 3 * i;
      if (s.weight == 0.0) {
        r[0] = r[1] = r[2] = T(0.0);
        continue;
      }
      // (In doubles a wobble held at 0, as in the growth, is skipped.)
      const Vec3 field_B_mG = (unwobbled ? track.RotationAt(T(s.t_s)) : track.RotationAt(T(s.t_s), wobble)).transpose() *
                              s.field_NED_mG.template cast<T>();
      chain.template ErrorWithLine<MagnetometerOutput::kVolts>(s, field_B_mG, line_mG_[i].template cast<T>(), r);
      for (int j = 0; j < 3; ++j) r[j] *= s.weight / constants_.sigma(j);
    }
    return true;
  }

  /// The cost function (AutoDiff, residual count fixed at construction). Takes ownership.
  static ceres::CostFunction* Create(std::shared_ptr<const SpinGrid> grid,
                                     std::vector<MagnetometerResidualSample> samples,
                                     const MagnetometerChainConstants& constants,
                                     const std::array<double, kMotorSize>& motor) {
    auto* f = new DynamicMagnetometerResidual(std::move(grid), std::move(samples), constants, motor);
    const int n = f->NumResiduals();
    return new ceres::AutoDiffCostFunction<DynamicMagnetometerResidual, ceres::DYNAMIC, kSpinNodeQSize,
                                           kSpinNodeRateSize, kSpinAeroSize, kBiasSize, kInducedSize,
                                           kSpinWobbleSize>(f, n);
  }

  const std::vector<MagnetometerResidualSample>& samples() const { return samples_; }
  /// The motor line at sample i [mG].
  const Eigen::Vector3d& line_mG(size_t i) const { return line_mG_[i]; }

 private:
  std::shared_ptr<const SpinGrid> grid_;
  std::vector<MagnetometerResidualSample> samples_;
  std::vector<Eigen::Vector3d> line_mG_;
  MagnetometerChainConstants constants_;
  std::array<double, kMotorSize> motor_;
};

/// The same residual as DynamicMagnetometerResidual with the chain rule written out: the motion
/// is integrated once with SpinNodeJets (node q, node rate, aero: 13 slots), whose attitude
/// sensitivities at the grid points (SpinTrackTangents) are interpolated to each sample; the
/// calibration chain is linear in bias and induced and the vendor curve's slope is exact, so the
/// Jacobian of each sample is formed in doubles (the residuals are exactly the functor's; the
/// Jacobian within ~1e-6 of autodiff through 29-dimensional Jets, which was ~3x slower than
/// Jets of the motion only at each sample, themselves slower than the tangents; the test
/// compares them). The wobble's columns are exact (it is linear in c); its own dependence on the
/// motion (~1e-4 of the attitude's) is left out of the motion's columns. Needs
/// dither_amplitude_mG = 0 (tabulate the averaged curve with VendorCurve::Dithered instead).
///
/// Rows::kCompressed gives the block's normal equations in kCompressedRows rows instead of 3 per
/// sample: with the Jacobian J and residuals r of the samples, rows [R; 0] and residuals
/// [r~; e] where R^T R = J^T J, R^T r~ = J^T r and e^2 = |r|^2 - |r~|^2, so that the block's
/// squared norm, gradient and Gauss-Newton matrix (and with them a loss function's correction,
/// which sees only those) are the samples' to rounding, for any linear solver: |J d + r|^2 =
/// |R d + r~|^2 + e^2. Without Jacobians the residuals are [0, ..., 0, |r|]. The samples' rows,
/// 20x as many on a 2 s interval of 110 samples/s, had been most of the solver's linear algebra
/// and memory. The rows are not the samples': their RMS or plots need Rows::kSamples. With
/// `groups` (each group's end, a sample index), each group of samples is compressed on its own
/// (a group of at most 11 samples keeps its samples' rows), so that sums over a group's rows
/// (a cluster-robust covariance's scores J_g^T r_g) are the samples' too. R from a pivoted
/// Cholesky factor of J^T J scaled to unit diagonal, ended at pivots below 1e-13 of the first
/// (rounding).
class DynamicMagnetometerCost final : public ceres::CostFunction {
 public:
  enum class Rows { kSamples, kCompressed };
  static constexpr int kColumns = kSpinNodeSlots + kBiasSize + kInducedSize + kSpinWobbleSize;
  static constexpr int kCompressedRows = kColumns + 1;

  /// As DynamicMagnetometerResidual; throws InputError when a dither amplitude is set.
  DynamicMagnetometerCost(std::shared_ptr<const SpinGrid> grid, std::vector<MagnetometerResidualSample> samples,
                          const MagnetometerChainConstants& constants, const std::array<double, kMotorSize>& motor,
                          Rows rows = Rows::kSamples, std::vector<size_t> groups = {})
      : DynamicMagnetometerCost(std::make_shared<SpinTrackCache>(std::move(grid)), std::move(samples), constants,
                                motor, rows, std::move(groups)) {}
  /// The interval's motion from a cache shared with its other costs.
  DynamicMagnetometerCost(std::shared_ptr<const SpinTrackCache> cache, std::vector<MagnetometerResidualSample> samples,
                          const MagnetometerChainConstants& constants, const std::array<double, kMotorSize>& motor,
                          Rows rows = Rows::kSamples, std::vector<size_t> groups = {})
      : model_(cache ? cache->grid() : nullptr, std::move(samples), constants, motor), cache_(std::move(cache)),
        constants_(constants), motor_(motor), compressed_(rows == Rows::kCompressed) {
    if (constants.dither_amplitude_mG.maxCoeff() > 0.0)
      throw InputError("dynamic magnetometer cost: tabulate the dithered curve (VendorCurve::Dithered)");
    const size_t m = model_.samples().size();
    if (groups.empty()) groups.push_back(m);
    if (!compressed_) groups.assign(1, m);
    size_t begin = 0;
    int rows_so_far = 0;
    for (size_t end : groups) {
      if (end <= begin || end > m) throw InputError("dynamic magnetometer cost: groups must end in ascending sample order");
      const int sample_rows = 3 * static_cast<int>(end - begin);
      const bool compress = compressed_ && sample_rows > kCompressedRows;
      groups_.push_back({begin, end, rows_so_far, compress ? kCompressedRows : sample_rows, compress});
      rows_so_far += groups_.back().rows;
      begin = end;
    }
    if (begin != m) throw InputError("dynamic magnetometer cost: the last group must end at the last sample");
    set_num_residuals(rows_so_far);
    *mutable_parameter_block_sizes() = {kSpinNodeQSize, kSpinNodeRateSize, kSpinAeroSize, kBiasSize, kInducedSize,
                                        kSpinWobbleSize};
  }

  bool compressed() const { return compressed_; }
  /// The rows of each group (one group without `groups`), in order.
  std::vector<int> GroupRows() const {
    std::vector<int> out;
    for (const Group& g : groups_) out.push_back(g.rows);
    return out;
  }

  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    // A track that left the finite numbers is an evaluation Ceres cannot use (false: it shortens
    // the step), not residuals full of NaN (which Ceres logs in full, every row, before the same).
    const std::shared_ptr<const SpinTrack<double>> double_track = cache_->Track(p[0], p[1], p[2]);
    if (!double_track->Finite()) return false;
    if (jacobians == nullptr && !compressed_) return model_.Residuals(*double_track, p[3], p[4], p[5], residuals);
    if (jacobians == nullptr) {
      std::vector<double> r(static_cast<size_t>(model_.NumResiduals()));
      if (!model_.Residuals(*double_track, p[3], p[4], p[5], r.data())) return false;
      for (const Group& g : groups_) {
        const double* first = r.data() + 3 * g.begin;
        const Eigen::Index count = 3 * static_cast<Eigen::Index>(g.end - g.begin);
        double* out = residuals + g.row0;
        if (!g.compressed) {
          std::copy(first, first + count, out);
          continue;
        }
        std::fill(out, out + kCompressedRows, 0.0);
        out[kColumns] = Eigen::Map<const Eigen::VectorXd>(first, count).norm();
      }
      return true;
    }
    const std::shared_ptr<const SpinTrackTangents> tangents = cache_->Tangents(p[0], p[1], p[2]);
    if (!tangents->Finite()) return false;
    const int n = num_residuals();
    for (int b = 0; b < 6; ++b) {
      if (jacobians[b] == nullptr) continue;
      std::fill(jacobians[b], jacobians[b] + n * parameter_block_sizes()[static_cast<size_t>(b)], 0.0);
    }
    const bool wobble_columns = jacobians[5] != nullptr;
    for (const Group& g : groups_) {
      if (g.compressed) {
        if (!Compress(*double_track, *tangents, p, g, jacobians, residuals)) return false;
        continue;
      }
      const size_t shift = static_cast<size_t>(g.row0) - 3 * g.begin;  // sample rows to the block's
      ForEachRow(*double_track, *tangents, p, wobble_columns, g.begin, g.end,
                 [&](size_t row, int j, double r, const RowVector& u) {
                   residuals[row + shift] = r;
                   ScatterRow(j, u, row + shift, jacobians);
                 });
    }
    return true;
  }

 private:
  // Samples [begin, end) as the block's rows [row0, row0 + rows): compressed or their own.
  struct Group {
    size_t begin = 0, end = 0;
    int row0 = 0, rows = 0;
    bool compressed = false;
  };

  // One row's Jacobian in a channel's own columns: the motion's kSpinNodeSlots, then the
  // channel's bias c0, c1, c2, its row of the induced matrix, the wobble.
  static constexpr int kRowEntries = kSpinNodeSlots + 3 + 3 + kSpinWobbleSize;
  using RowVector = Eigen::Matrix<double, kRowEntries, 1>;

  // Channel j's row entry k as a column of the block order (node q, node rate, aero, bias,
  // induced, wobble).
  static constexpr int ColumnOf(int j, int k) {
    return k < kSpinNodeSlots            ? k
           : k < kSpinNodeSlots + 3      ? kSpinNodeSlots + j + 3 * (k - kSpinNodeSlots)
           : k < kSpinNodeSlots + 6      ? kSpinNodeSlots + kBiasSize + 3 * j + (k - kSpinNodeSlots - 3)
                                         : kSpinNodeSlots + kBiasSize + kInducedSize + (k - kSpinNodeSlots - 6);
  }
  // Column c's parameter block and its index there.
  static constexpr int kBlockStart[7] = {0,
                                         kSpinNodeQSize,
                                         kSpinNodeQSize + kSpinNodeRateSize,
                                         kSpinNodeSlots,
                                         kSpinNodeSlots + kBiasSize,
                                         kSpinNodeSlots + kBiasSize + kInducedSize,
                                         kColumns};
  static int BlockOf(int c) {
    int b = 0;
    while (c >= kBlockStart[b + 1]) ++b;
    return b;
  }

  // Row `row` of the samples' Jacobians (channel j, entries u) into the blocks asked for.
  void ScatterRow(int j, const RowVector& u, size_t row, double** jacobians) const {
    for (int k = 0; k < kRowEntries; ++k) {
      const int c = ColumnOf(j, k), b = BlockOf(c);
      if (jacobians[b] == nullptr) continue;
      const int size = parameter_block_sizes()[static_cast<size_t>(b)];
      jacobians[b][row * static_cast<size_t>(size) + static_cast<size_t>(c - kBlockStart[b])] = u(k);
    }
  }

  // f(row, channel, residual, entries) for every row of a sample with weight (a zero-weight
  // sample's rows are 0: residuals[row] = 0 is the caller's). wobble_columns: the wobble's
  // entries are computed (else 0).
  template <typename F>
  void ForEachRow(const SpinTrack<double>& track, const SpinTrackTangents& tangents, double const* const* p,
                  bool wobble_columns, size_t begin, size_t end, F&& f) const {
    const double t0 = track.grid().t0_s;
    const MagnetometerChain<double> chain(constants_, p[3], p[4], motor_.data());
    const Eigen::Matrix3d& G = chain.gain_axes();
    const bool wobbled = wobble_columns || p[5][0] != 0.0 || p[5][1] != 0.0;
    const std::vector<MagnetometerResidualSample>& samples = model_.samples();
    RowVector u;
    for (size_t i = begin; i < end; ++i) {
      const MagnetometerResidualSample& s = samples[i];
      if (s.weight == 0.0) {
        u.setZero();
        for (int j = 0; j < 3; ++j) f(3 * i + static_cast<size_t>(j), j, 0.0, u);
        continue;
      }
      // b = R^T f; a perturbation R -> (I + [phi]x) R moves it by R^T [f]x phi (the wobble's
      // phi = D dc).
      // (Held at 0 without its Jacobian, as in the growth, the wobble is skipped.)
      const SpinState<double> st = track.StateAt(s.t_s);
      const Eigen::Matrix3d R0 = SpinTrack<double>::Rotation(st, track.spin_rate() * (s.t_s - t0));
      Eigen::Matrix<double, 3, kSpinWobbleSize> D = Eigen::Matrix<double, 3, kSpinWobbleSize>::Zero();
      if (wobbled) D = SpinWobbleBasis<double>(R0.col(0), R0.col(1), st.h, track.spin_rate());
      const Eigen::Matrix3d R = wobbled ? TurnedBy(R0, Eigen::Vector3d(D * Eigen::Vector2d(p[5][0], p[5][1]))) : R0;
      const Eigen::Vector3d& fN = s.field_NED_mG;
      const Eigen::Vector3d b = R.transpose() * fN;
      const Eigen::Matrix3d Rf = R.transpose() * CrossMatrix(fN);
      const Eigen::Matrix<double, 3, kSpinNodeSlots> db = Rf * tangents.At(s.t_s, st.e);
      Eigen::Matrix<double, 3, kSpinWobbleSize> db_c = Eigen::Matrix<double, 3, kSpinWobbleSize>::Zero();
      if (wobble_columns) db_c = Rf * D;
      const Eigen::Vector3d Ab = constants_.axes_B * b;
      const Eigen::Vector3d m = G * b + (chain.BiasMg(s.t_s) + model_.line_mG(i));
      const double tau = s.t_s - constants_.bias_t_ref_s;
      for (int j = 0; j < 3; ++j) {
        const VendorCurve& curve = (*constants_.curves)[static_cast<size_t>(j)];
        const double k = s.weight / constants_.sigma(j);
        double slope = 0.0;
        const double r = k * (curve.VoltsAndSlope(m(j), &slope) - s.measured(j));
        const double ks = k * slope;
        u.head<kSpinNodeSlots>() = ks * (G.row(j) * db).transpose();
        u(kSpinNodeSlots) = ks;
        u(kSpinNodeSlots + 1) = ks * tau;
        u(kSpinNodeSlots + 2) = ks * tau * tau;
        u.segment<3>(kSpinNodeSlots + 3) = ks * Ab;
        u.tail<kSpinWobbleSize>() = ks * (G.row(j) * db_c).transpose();
        f(3 * i + static_cast<size_t>(j), j, r, u);
      }
    }
  }

  // Group g's rows with Jacobians (the class comment).
  bool Compress(const SpinTrack<double>& track, const SpinTrackTangents& tangents, double const* const* p,
                const Group& group, double** jacobians, double* residuals) const {
    // Per channel, the rows' entries stacked, then their normal matrix (symmetric rank updates).
    const Eigen::Index m = static_cast<Eigen::Index>(group.end - group.begin);
    std::array<Eigen::Matrix<double, Eigen::Dynamic, kRowEntries>, 3> U;
    std::array<Eigen::VectorXd, 3> rj;
    for (int j = 0; j < 3; ++j) {
      U[static_cast<size_t>(j)].resize(m, kRowEntries);
      rj[static_cast<size_t>(j)].resize(m);
    }
    double r2 = 0.0;
    ForEachRow(track, tangents, p, jacobians[5] != nullptr, group.begin, group.end,
               [&](size_t row, int j, double r, const RowVector& u) {
      const Eigen::Index i = static_cast<Eigen::Index>(row / 3 - group.begin);
      U[static_cast<size_t>(j)].row(i) = u.transpose();
      rj[static_cast<size_t>(j)](i) = r;
      r2 += r * r;
    });
    Eigen::Matrix<double, kColumns, kColumns> A = Eigen::Matrix<double, kColumns, kColumns>::Zero();
    Eigen::Matrix<double, kColumns, 1> g = Eigen::Matrix<double, kColumns, 1>::Zero();
    for (int j = 0; j < 3; ++j) {
      Eigen::Matrix<double, kRowEntries, kRowEntries> Aj = Eigen::Matrix<double, kRowEntries, kRowEntries>::Zero();
      Aj.selfadjointView<Eigen::Lower>().rankUpdate(U[static_cast<size_t>(j)].transpose());
      const Eigen::Matrix<double, kRowEntries, 1> gj = U[static_cast<size_t>(j)].transpose() * rj[static_cast<size_t>(j)];
      // (ColumnOf ascends with the entry: the lower triangle goes to A's lower triangle.)
      int col[kRowEntries];
      for (int a = 0; a < kRowEntries; ++a) col[a] = ColumnOf(j, a);
      for (int b = 0; b < kRowEntries; ++b) {
        g(col[b]) += gj(b);
        for (int a = b; a < kRowEntries; ++a) A(col[a], col[b]) += Aj(a, b);
      }
    }
    // The columns of the blocks asked for.
    std::array<int, kColumns> active;
    int na = 0;
    for (int c = 0; c < kColumns; ++c)
      if (jacobians[BlockOf(c)] != nullptr) active[static_cast<size_t>(na++)] = c;
    using Square = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kColumns, kColumns>;
    using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kColumns, 1>;
    Square S(na, na);
    Vector scale(na), inv_scale(na), gs(na);
    for (int a = 0; a < na; ++a) {
      const double d = A(active[static_cast<size_t>(a)], active[static_cast<size_t>(a)]);
      scale(a) = d > 0.0 ? std::sqrt(d) : 1.0;
      inv_scale(a) = 1.0 / scale(a);
    }
    for (int b = 0; b < na; ++b) {
      gs(b) = g(active[static_cast<size_t>(b)]) * inv_scale(b);
      for (int a = b; a < na; ++a)
        S(a, b) = S(b, a) = A(active[static_cast<size_t>(a)], active[static_cast<size_t>(b)]) * (inv_scale(a) * inv_scale(b));
    }
    // Pivoted Cholesky of S, the largest remaining diagonal first, ended where it falls below
    // kRankTolerance of the first (the rest of the Schur complement, whose entries are at most its
    // diagonal, is rounding: the columns of c0, c1 and c2 on a 2 s interval 140 s from t_ref are
    // collinear to ~1e-11): S = R_s^T R_s with R_s's rows in pivot order, its columns S's.
    Square W = S;
    Square Rs = Square::Zero(na, na);
    std::array<int, kColumns> perm;
    for (int a = 0; a < na; ++a) perm[static_cast<size_t>(a)] = a;
    int rank = 0;
    const double first = na > 0 ? W.diagonal().maxCoeff() : 0.0;
    if (!std::isfinite(first) || !std::isfinite(r2)) return false;
    for (int k = 0; k < na; ++k) {
      Eigen::Index best = 0;
      const double pivot = W.diagonal().tail(na - k).maxCoeff(&best);
      if (!(pivot > kRankTolerance * first)) break;
      const int pk = k + static_cast<int>(best);
      if (pk != k) {
        W.row(k).swap(W.row(pk));
        W.col(k).swap(W.col(pk));
        std::swap(perm[static_cast<size_t>(k)], perm[static_cast<size_t>(pk)]);
      }
      const double inv_d = 1.0 / std::sqrt(pivot);
      for (int j = k; j < na; ++j) Rs(k, perm[static_cast<size_t>(j)]) = W(k, j) * inv_d;
      const int rest = na - k - 1;
      W.bottomRightCorner(rest, rest).noalias() -=
          (W.col(k).tail(rest) * (1.0 / pivot)) * W.row(k).tail(rest);
      rank = k + 1;
    }
    // R_s^T r~ = gs on the pivots' rows: forward substitution in pivot order.
    Vector rt = Vector::Zero(na);
    for (int k = 0; k < rank; ++k) {
      double v = gs(perm[static_cast<size_t>(k)]);
      for (int i = 0; i < k; ++i) v -= Rs(i, perm[static_cast<size_t>(k)]) * rt(i);
      rt(k) = v / Rs(k, perm[static_cast<size_t>(k)]);
    }
    // Unscaled: R = R_s diag(scale).
    Square R = Rs;
    for (int a = 0; a < na; ++a) R.col(a) *= scale(a);
    double* out = residuals + group.row0;
    std::fill(out, out + kCompressedRows, 0.0);
    for (int k = 0; k < na; ++k) out[k] = rt(k);
    out[kColumns] = std::sqrt(std::max(r2 - rt.squaredNorm(), 0.0));
    for (int a = 0; a < na; ++a) {
      const int c = active[static_cast<size_t>(a)], b = BlockOf(c);
      const size_t size = static_cast<size_t>(parameter_block_sizes()[static_cast<size_t>(b)]);
      for (int k = 0; k < na; ++k)
        jacobians[b][static_cast<size_t>(group.row0 + k) * size + static_cast<size_t>(c - kBlockStart[b])] = R(k, a);
    }
    return true;
  }

  DynamicMagnetometerResidual model_;
  std::shared_ptr<const SpinTrackCache> cache_;
  MagnetometerChainConstants constants_;
  std::array<double, kMotorSize> motor_;
  bool compressed_ = false;
  std::vector<Group> groups_;
  static constexpr double kRankTolerance = 1e-13;
};

/// One lunar measurement of an interval.
struct DynamicLunarItem {
  double t_stamp_s = 0.0;  ///< on the lunar sensor clock [s]
  Eigen::Vector3d moon_NED = Eigen::Vector3d::UnitX();  ///< Moon direction at t_stamp (NED)
  bool is_angle = false;   ///< false: readout time (g = 0); true: a lunar angle
  double angle_measured_rad = 0.0;  ///< is_angle: the measured angle [rad]
  double sigma = 1e-3;     ///< sigma of g [-] or of the angle [rad], > 0
};

/// Lunar readout times and angles of one interval (see the file comment).
class DynamicLunarResidual {
 public:
  /// Throws InputError on no items, a bad sigma or Moon direction, or lambda outside (0, pi).
  DynamicLunarResidual(std::shared_ptr<const SpinGrid> grid, std::vector<DynamicLunarItem> items,
                       double lambda_rad)
      : grid_(std::move(grid)), items_(std::move(items)), lambda_rad_(lambda_rad) {
    if (!grid_ || items_.empty()) throw InputError("dynamic lunar residual: no grid or no items");
    if (!(lambda_rad > 0.0 && lambda_rad < kPi))
      throw InputError("dynamic lunar residual: lunar sensor lambda must be in (0, pi) rad");
    for (DynamicLunarItem& it : items_) {
      if (!std::isfinite(it.t_stamp_s) || !it.moon_NED.allFinite() || !(it.moon_NED.norm() > 0.0) ||
          !(it.sigma > 0.0 && std::isfinite(it.sigma)) || !std::isfinite(it.angle_measured_rad))
        throw InputError("dynamic lunar residual: bad item at t = " + std::to_string(it.t_stamp_s) + " s");
      it.moon_NED.normalize();
    }
  }

  int NumResiduals() const { return static_cast<int>(items_.size()); }

  template <typename T>
  bool operator()(const T* node_q, const T* node_rate, const T* aero, const T* clock, const T* lunar_mu,
                  T* residual) const {
    const SpinTrack<T> track(*grid_, node_q, node_rate, aero);
    for (size_t i = 0; i < items_.size(); ++i)
      residual[i] = ItemResidual(items_[i], track.RotationAt(T(items_[i].t_stamp_s) - clock[0]), lunar_mu[0]);
    return true;
  }

  /// One item's residual for R_NED_B at its time on the magnetometer clock and the sensor azimuth.
  template <typename T>
  T ItemResidual(const DynamicLunarItem& it, const Eigen::Matrix<T, 3, 3>& R_NED_B, const T& lunar_mu) const {
    return ItemResidualOfMoon(it, Eigen::Matrix<T, 3, 1>(R_NED_B.transpose() * it.moon_NED.template cast<T>()),
                              lunar_mu);
  }

  /// The same for the Moon direction in body axes, moon_B = R_NED_B^T moon_NED.
  template <typename T>
  T ItemResidualOfMoon(const DynamicLunarItem& it, const Eigen::Matrix<T, 3, 1>& moon_B, const T& lunar_mu) const {
    const LunarGeometryT<T> g = LunarSensorGeometry(T(lambda_rad_), lunar_mu, moon_B);
    if (!it.is_angle) return g.plane_residual / it.sigma;
    const T diff = g.angle_rad - T(it.angle_measured_rad);
    const double d = vendor_curve_detail::ScalarPart(diff);
    return (diff - T(2.0 * kPi * std::floor((d + kPi) / (2.0 * kPi)))) / it.sigma;
  }

  const std::vector<DynamicLunarItem>& items() const { return items_; }

  static ceres::CostFunction* Create(std::shared_ptr<const SpinGrid> grid, std::vector<DynamicLunarItem> items,
                                     double lambda_rad) {
    auto* f = new DynamicLunarResidual(std::move(grid), std::move(items), lambda_rad);
    const int n = f->NumResiduals();
    return new ceres::AutoDiffCostFunction<DynamicLunarResidual, ceres::DYNAMIC, kSpinNodeQSize,
                                           kSpinNodeRateSize, kSpinAeroSize, 1, 1>(f, n);
  }

 private:
  std::shared_ptr<const SpinGrid> grid_;
  std::vector<DynamicLunarItem> items_;
  double lambda_rad_;
};

/// Continuity of node i integrated over its interval with node i+1 (see the file comment).
class SpinNodeDefectResidual {
 public:
  /// grid: interval i's grid (ending at t_{i+1}); sigmas > 0: attitude [rad], h [rad/s], n [rad/s],
  /// log torque offset [-].
  SpinNodeDefectResidual(std::shared_ptr<const SpinGrid> grid, double sigma_attitude_rad,
                         double sigma_h_rad_s, double sigma_n_rad_s, double sigma_log_torque)
      : grid_(std::move(grid)), sa_(sigma_attitude_rad), sh_(sigma_h_rad_s), sn_(sigma_n_rad_s),
        sd_(sigma_log_torque) {
    if (!grid_) throw InputError("spin node defect: no grid");
    for (double s : {sa_, sh_, sn_, sd_})
      if (!(s > 0.0 && std::isfinite(s))) throw InputError("spin node defect: sigmas must be finite and > 0");
  }

  template <typename T>
  bool operator()(const T* q_i, const T* rate_i, const T* aero, const T* q_j, const T* rate_j,
                  T* residual) const {
    const SpinTrack<T> track(*grid_, q_i, rate_i, aero);
    const T t_end(grid_->EndTime());
    Rows(track.RotationAt(t_end), track.StateAt(t_end).h, rate_i[kSpinNodeRateN], rate_i[kSpinNodeRateLogTorque], q_j,
         rate_j, residual);
    return true;
  }

  /// The rows from the integrated end (R_NED_B, h [rad/s]), node i's spin rate and log torque
  /// offset, and node i+1.
  template <typename T>
  void Rows(const Eigen::Matrix<T, 3, 3>& R_int, const Eigen::Matrix<T, 3, 1>& h_int, const T& n_i, const T& d_i,
            const T* q_j, const T* rate_j, T* residual) const {
    const Eigen::Matrix<T, 3, 3> R_j =
        Eigen::Quaternion<T>(q_j[3], q_j[0], q_j[1], q_j[2]).normalized().toRotationMatrix();
    const Eigen::Matrix<T, 3, 3> D = R_j.transpose() * R_int;
    residual[0] = 0.5 * (D(2, 1) - D(1, 2)) / sa_;
    residual[1] = 0.5 * (D(0, 2) - D(2, 0)) / sa_;
    residual[2] = 0.5 * (D(1, 0) - D(0, 1)) / sa_;
    for (int k = 0; k < 3; ++k) residual[3 + k] = (h_int(k) - rate_j[k]) / sh_;
    residual[6] = (n_i - rate_j[kSpinNodeRateN]) / sn_;
    residual[7] = (d_i - rate_j[kSpinNodeRateLogTorque]) / sd_;
  }

  static ceres::CostFunction* Create(std::shared_ptr<const SpinGrid> grid, double sigma_attitude_rad,
                                     double sigma_h_rad_s, double sigma_n_rad_s, double sigma_log_torque) {
    return new ceres::AutoDiffCostFunction<SpinNodeDefectResidual, kSpinDefectRows, kSpinNodeQSize,
                                           kSpinNodeRateSize, kSpinAeroSize, kSpinNodeQSize, kSpinNodeRateSize>(
        new SpinNodeDefectResidual(std::move(grid), sigma_attitude_rad, sigma_h_rad_s, sigma_n_rad_s,
                                   sigma_log_torque));
  }

 private:
  std::shared_ptr<const SpinGrid> grid_;
  double sa_, sh_, sn_, sd_;
};

/// DynamicLunarResidual on the interval's shared SpinTrackCache. The Jacobian through the body
/// Moon direction moon_B = R^T moon_NED: the node and torque model by the track's attitude
/// sensitivities (SpinTrackTangents, as DynamicMagnetometerCost: a perturbation R -> (I + [phi]x) R
/// moves moon_B by R^T [moon_NED]x phi); the clock through dR/dt (central difference of the double
/// track, +-1e-5 s: ~1e-8 relative); moon_B and the azimuth by a 4-slot Jet of the geometry.
/// (Jets of the whole track at each item, 16 slots through the Hermite step and the roll, had
/// been 9% of a whole-flight reprocessing, more than the magnetometer costs.)
class DynamicLunarCost final : public ceres::CostFunction {
 public:
  /// Throws InputError as DynamicLunarResidual, or without a cache.
  DynamicLunarCost(std::shared_ptr<const SpinTrackCache> cache, std::vector<DynamicLunarItem> items, double lambda_rad)
      : model_(cache ? cache->grid() : nullptr, std::move(items), lambda_rad), cache_(std::move(cache)) {
    set_num_residuals(model_.NumResiduals());
    *mutable_parameter_block_sizes() = {kSpinNodeQSize, kSpinNodeRateSize, kSpinAeroSize, 1, 1};
  }

  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const std::vector<DynamicLunarItem>& items = model_.items();
    const std::shared_ptr<const SpinTrack<double>> track = cache_->Track(p[0], p[1], p[2]);
    if (!track->Finite()) return false;  // as DynamicMagnetometerCost
    // A trial clock offset that puts a readout beyond its interval's track is a step Ceres cannot
    // take (false), not bad input (StateAt's InputError had ended a run: a 0.33 s trial clock).
    constexpr double kDt = 1e-5;
    for (const DynamicLunarItem& it : items)
      if (!track->Covers(it.t_stamp_s - p[3][0] - kDt) || !track->Covers(it.t_stamp_s - p[3][0] + kDt)) return false;
    if (jacobians == nullptr) {
      for (size_t i = 0; i < items.size(); ++i)
        residuals[i] = model_.ItemResidual(items[i], track->RotationAt(items[i].t_stamp_s - p[3][0]), p[4][0]);
      return true;
    }
    using J = ceres::Jet<double, 4>;  // moon_B (3), azimuth
    const std::shared_ptr<const SpinTrackTangents> tangents = cache_->Tangents(p[0], p[1], p[2]);
    if (!tangents->Finite()) return false;
    const J mu(p[4][0], 3);
    for (size_t i = 0; i < items.size(); ++i) {
      const DynamicLunarItem& it = items[i];
      const double t = it.t_stamp_s - p[3][0];
      const SpinState<double> st = track->StateAt(t);
      const Eigen::Matrix3d R = SpinTrack<double>::Rotation(st, track->spin_rate() * (t - track->grid().t0_s));
      const Eigen::Matrix3d dR_dt = (track->RotationAt(t + kDt) - track->RotationAt(t - kDt)) / (2.0 * kDt);
      const Eigen::Vector3d moon_B = R.transpose() * it.moon_NED;
      Eigen::Matrix<J, 3, 1> moon_J;
      for (int a = 0; a < 3; ++a) moon_J(a) = J(moon_B(a), a);
      const J r = model_.ItemResidualOfMoon(it, moon_J, mu);
      residuals[i] = r.a;
      const Eigen::RowVector3d dr_dmoon = r.v.head<3>().transpose();
      const Eigen::Matrix<double, 1, kSpinNodeSlots> dr =
          (dr_dmoon * (R.transpose() * CrossMatrix(it.moon_NED))) * tangents->At(t, st.e);
      const int row = static_cast<int>(i);
      if (jacobians[0]) for (int c = 0; c < kSpinNodeQSize; ++c) jacobians[0][row * kSpinNodeQSize + c] = dr(c);
      if (jacobians[1])
        for (int c = 0; c < kSpinNodeRateSize; ++c) jacobians[1][row * kSpinNodeRateSize + c] = dr(kSpinNodeQSize + c);
      if (jacobians[2])
        for (int c = 0; c < kSpinAeroSize; ++c) jacobians[2][row * kSpinAeroSize + c] = dr(kSpinAeroSlot + c);
      if (jacobians[3]) jacobians[3][row] = -dr_dmoon.dot(dR_dt.transpose() * it.moon_NED);  // t = t_stamp - clock
      if (jacobians[4]) jacobians[4][row] = r.v(3);
    }
    return true;
  }

 private:
  DynamicLunarResidual model_;
  std::shared_ptr<const SpinTrackCache> cache_;
};

/// SpinNodeDefectResidual on interval i's shared SpinTrackCache: the integration's derivatives
/// come from the cached SpinNodeJet track (22-slot Jets only for the 8 rows).
class SpinNodeDefectCost final : public ceres::SizedCostFunction<kSpinDefectRows, kSpinNodeQSize, kSpinNodeRateSize, kSpinAeroSize,
                                                                 kSpinNodeQSize, kSpinNodeRateSize> {
 public:
  /// Throws InputError as SpinNodeDefectResidual, or without a cache.
  SpinNodeDefectCost(std::shared_ptr<const SpinTrackCache> cache, double sigma_attitude_rad, double sigma_h_rad_s,
                     double sigma_n_rad_s, double sigma_log_torque)
      : model_(cache ? cache->grid() : nullptr, sigma_attitude_rad, sigma_h_rad_s, sigma_n_rad_s, sigma_log_torque),
        cache_(std::move(cache)) {}

  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const double t_end = cache_->grid()->EndTime();
    if (jacobians == nullptr) {
      const std::shared_ptr<const SpinTrack<double>> track = cache_->Track(p[0], p[1], p[2]);
      if (!track->Finite()) return false;  // as DynamicMagnetometerCost
      model_.Rows(track->RotationAt(t_end), track->StateAt(t_end).h, p[1][kSpinNodeRateN], p[1][kSpinNodeRateLogTorque],
                  p[3], p[4], residuals);
      return true;
    }
    constexpr int kQj = kSpinNodeSlots, kRatej = kSpinNodeSlots + kSpinNodeQSize;  // after SpinNodeJet's slots
    using J = ceres::Jet<double, kSpinNodeSlots + kSpinNodeQSize + kSpinNodeRateSize>;
    static_assert(J::DIMENSION % 2 == 0);
    const std::shared_ptr<const SpinTrack<SpinNodeJet>> track = cache_->JetTrack(p[0], p[1], p[2]);
    if (!track->Finite()) return false;
    const Eigen::Matrix<SpinNodeJet, 3, 3> R11 = track->RotationAt(SpinNodeJet(t_end));
    const Eigen::Matrix<SpinNodeJet, 3, 1> h11 = track->StateAt(SpinNodeJet(t_end)).h;
    // The values from the interval's grid (the Jet track's may be coarser), the derivatives theirs.
    const std::shared_ptr<const SpinTrack<double>> double_track = cache_->Track(p[0], p[1], p[2]);
    if (!double_track->Finite()) return false;
    const Eigen::Matrix3d R_d = double_track->RotationAt(t_end);
    const Eigen::Vector3d h_d = double_track->StateAt(t_end).h;
    Eigen::Matrix<J, 3, 3> R;
    Eigen::Matrix<J, 3, 1> h;
    for (int a = 0; a < 3; ++a) {
      h(a) = LiftSpinNodeJet<J::DIMENSION>(h11(a));
      h(a).a = h_d(a);
      for (int b = 0; b < 3; ++b) {
        R(a, b) = LiftSpinNodeJet<J::DIMENSION>(R11(a, b));
        R(a, b).a = R_d(a, b);
      }
    }
    J q_j[kSpinNodeQSize], rate_j[kSpinNodeRateSize];
    for (int k = 0; k < kSpinNodeQSize; ++k) q_j[k] = J(p[3][k], kQj + k);
    for (int k = 0; k < kSpinNodeRateSize; ++k) rate_j[k] = J(p[4][k], kRatej + k);
    J r[kSpinDefectRows];
    model_.Rows(R, h, J(p[1][kSpinNodeRateN], kSpinNodeQSize + kSpinNodeRateN),
                J(p[1][kSpinNodeRateLogTorque], kSpinNodeQSize + kSpinNodeRateLogTorque), q_j, rate_j, r);
    constexpr int kQ = kSpinNodeQSize, kRate = kSpinNodeRateSize;
    for (int row = 0; row < kSpinDefectRows; ++row) {
      residuals[row] = r[row].a;
      if (jacobians[0]) for (int c = 0; c < kQ; ++c) jacobians[0][row * kQ + c] = r[row].v(c);
      if (jacobians[1]) for (int c = 0; c < kRate; ++c) jacobians[1][row * kRate + c] = r[row].v(kQ + c);
      if (jacobians[2])
        for (int c = 0; c < kSpinAeroSize; ++c) jacobians[2][row * kSpinAeroSize + c] = r[row].v(kSpinAeroSlot + c);
      if (jacobians[3]) for (int c = 0; c < kQ; ++c) jacobians[3][row * kQ + c] = r[row].v(kQj + c);
      if (jacobians[4]) for (int c = 0; c < kRate; ++c) jacobians[4][row * kRate + c] = r[row].v(kRatej + c);
    }
    return true;
  }

 private:
  SpinNodeDefectResidual model_;
  std::shared_ptr<const SpinTrackCache> cache_;
};

}  // namespace spinaxis

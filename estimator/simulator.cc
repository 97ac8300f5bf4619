#include "estimator/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>

#include "estimator/simulator_magnetometer.h"
#include "models/aero_torque.h"
#include "models/errors.h"
#include "models/gyro_platform.h"
#include "models/photometer.h"
#include "models/rigid_body.h"

namespace spinaxis {

namespace fs = std::filesystem;

namespace {

// Stream ids of the random number generators.
enum Stream : std::uint32_t {
  kStreamMagnetometer = 1,
  kStreamLunar = 2,
  kStreamDropouts = 3,
  kStreamSpikes = 4,
  kStreamGyro = 5,
  kStreamGyroDropouts = 6,
  kStreamGyroSpikes = 7,
  kStreamLunarAngleError = 8,
  kStreamLunarMounting = 9,
  kStreamPhotometer0 = 100,  // + photometer index
};

// Dropout runs over n rows (one uniform draw per row, always): a run starts with probability
// p_start per kept row and continues with probability 1 - 1/L per row (geometric, mean L), so
// that the expected dropped fraction is f for p_start = f / (L (1 - f)). true = dropped.
std::vector<bool> DropoutMask(std::size_t n, double fraction, double mean_length, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double L = mean_length, f = fraction;
  const double p_start = f > 0.0 ? f / (L * (1.0 - f)) : 0.0;
  std::vector<bool> dropped(n, false);
  bool in_run = false;
  for (std::size_t k = 0; k < n; ++k) {
    const double draw = u(rng);
    in_run = in_run ? (draw >= 1.0 / L) : (draw < p_start);
    dropped[k] = in_run;
  }
  return dropped;
}

std::mt19937_64 MakeStream(std::uint64_t seed, std::uint32_t stream) {
  std::seed_seq seq{static_cast<std::uint32_t>(seed & 0xffffffffu), static_cast<std::uint32_t>(seed >> 32),
                    stream};
  return std::mt19937_64(seq);
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// ---- Truth attitudes. ----

class ConingTruth final : public TruthAttitude {
 public:
  ConingTruth(ConingParams<double> p, double t0, double t1) : p_(p), t0_(t0), t1_(t1) {}
  Eigen::Matrix3d RotationNedFromBody(double t) const override { return spinaxis::RotationNedFromBody(p_, t); }
  Eigen::Vector3d BodyRate_B(double t) const override { return BodyAngularVelocity_B(p_, t); }
  double StartTime() const override { return t0_; }
  double EndTime() const override { return t1_; }

 private:
  ConingParams<double> p_;
  double t0_, t1_;
};

// Rigid-body states on the grid t_ref + k h, k = k_min .. k_max, with body-rate derivatives;
// between nodes the body rate is the cubic Hermite of the two nodes' rates and derivatives and the
// quaternion is integrated (two RK4 steps) from the nearer node.
class GridTruth final : public TruthAttitude {
 public:
  GridTruth(double t_ref, double h, long k_min, std::vector<Eigen::Quaterniond> q,
            std::vector<Eigen::Vector3d> w, std::vector<Eigen::Vector3d> wdot)
      : t_ref_(t_ref), h_(h), k_min_(k_min), q_(std::move(q)), w_(std::move(w)), wdot_(std::move(wdot)) {}

  Eigen::Matrix3d RotationNedFromBody(double t) const override { return Quaternion(t).toRotationMatrix(); }
  Eigen::Vector3d BodyRate_B(double t) const override {
    std::size_t i = 0;
    double tau = 0.0;
    Locate(t, &i, &tau);
    return Rate(i, tau);
  }
  double StartTime() const override { return t_ref_ + static_cast<double>(k_min_) * h_; }
  double EndTime() const override {
    return t_ref_ + static_cast<double>(k_min_ + static_cast<long>(q_.size()) - 1) * h_;
  }

  Eigen::Quaterniond Quaternion(double t) const {
    std::size_t i = 0;
    double tau = 0.0;
    Locate(t, &i, &tau);
    // Integrate from the nearer node: node i at tau = 0 or node i + 1 at tau = h.
    const bool from_left = tau <= 0.5 * h_;
    Eigen::Quaterniond q = from_left ? q_[i] : q_[i + 1];
    const double start = from_left ? 0.0 : h_;
    const double dt = (tau - start) / 2.0;
    double s = start;
    auto f = [&](const Eigen::Quaterniond& qq, double ss) {
      const Eigen::Vector3d w = Rate(i, ss);
      Eigen::Quaterniond d = qq * Eigen::Quaterniond(0.0, w(0), w(1), w(2));
      d.coeffs() *= 0.5;
      return d;
    };
    for (int step = 0; step < 2; ++step) {
      const Eigen::Quaterniond k1 = f(q, s);
      Eigen::Quaterniond y;
      y.coeffs() = q.coeffs() + 0.5 * dt * k1.coeffs();
      const Eigen::Quaterniond k2 = f(y, s + 0.5 * dt);
      y.coeffs() = q.coeffs() + 0.5 * dt * k2.coeffs();
      const Eigen::Quaterniond k3 = f(y, s + 0.5 * dt);
      y.coeffs() = q.coeffs() + dt * k3.coeffs();
      const Eigen::Quaterniond k4 = f(y, s + dt);
      q.coeffs() += dt / 6.0 * (k1.coeffs() + 2.0 * k2.coeffs() + 2.0 * k3.coeffs() + k4.coeffs());
      s += dt;
    }
    return q.normalized();
  }

 private:
  void Locate(double t, std::size_t* i, double* tau) const {
    if (!(t >= StartTime() - 1e-9 && t <= EndTime() + 1e-9)) {
      throw InputError("truth attitude: time " + Num(t) + " s outside the propagated span [" + Num(StartTime()) +
                       ", " + Num(EndTime()) + "] s");
    }
    const double x = (t - StartTime()) / h_;
    auto k = static_cast<std::size_t>(std::max(0.0, std::floor(x)));
    if (k >= q_.size() - 1) k = q_.size() - 2;
    *i = k;
    *tau = t - (StartTime() + static_cast<double>(k) * h_);
  }
  Eigen::Vector3d Rate(std::size_t i, double tau) const {
    const double s = tau / h_, s2 = s * s, s3 = s2 * s;
    return (2 * s3 - 3 * s2 + 1) * w_[i] + (s3 - 2 * s2 + s) * h_ * wdot_[i] + (-2 * s3 + 3 * s2) * w_[i + 1] +
           (s3 - s2) * h_ * wdot_[i + 1];
  }
  double t_ref_, h_;
  long k_min_;
  std::vector<Eigen::Quaterniond> q_;
  std::vector<Eigen::Vector3d> w_, wdot_;
};

Eigen::Matrix3d InertiaTensor(const SimAttitudeConfig& a, double transverse) {
  Eigen::Matrix3d I;
  const Eigen::Vector3d& p = a.products_kgm2;  // I_xy, I_xz, I_yz
  I << a.axial_kgm2, p(0), p(1),  //
      p(0), transverse * (1.0 + a.transverse_asymmetry), p(2),  //
      p(1), p(2), transverse * (1.0 - a.transverse_asymmetry);
  return I;
}

std::shared_ptr<const TruthAttitude> MakeRigidBodyTruth(const SimAttitudeConfig& a, const Eigen::Matrix3d& inertia,
                                                        const ConingParams<double>& cone, const Trajectory& traj,
                                                        double t_lo, double t_hi) {
  RigidBodyOptions opt;
  opt.method = a.use_rk4 ? RigidBodyMethod::kRk4Fixed : RigidBodyMethod::kDormandPrince45;
  opt.step_s = a.rk4_step_s;
  opt.rel_tol = opt.abs_tol = a.dp45_tol;
  opt.despins = a.despins;
  opt.nutation_kicks = a.nutation_kicks;
  const double t_ref = a.reference_time_s;
  TorqueFunction torque;
  if (a.aero) torque = MakeAeroTorqueFunction(*a.aero, traj);
  const RigidBodyPropagator forward(inertia, opt, torque);
  RigidBodyOptions back_opt = opt;
  back_opt.despins.clear();
  back_opt.nutation_kicks.clear();
  TorqueFunction back_torque;
  if (torque) {
    back_torque = [torque, t_ref](double s, const Eigen::Quaterniond& q, const Eigen::Vector3d& w) {
      return torque(2.0 * t_ref - s, q, -w);
    };
  }
  const RigidBodyPropagator backward(inertia, back_opt, back_torque);

  const double h = a.grid_step_s;
  const long k_min = static_cast<long>(std::floor((t_lo - t_ref) / h)) - 2;
  const long k_max = static_cast<long>(std::ceil((t_hi - t_ref) / h)) + 2;
  RigidBodyState initial;
  initial.t_s = t_ref;
  initial.q_NED_B = Eigen::Quaterniond(spinaxis::RotationNedFromBody(cone, t_ref)).normalized();
  initial.omega_B_rad_s = BodyAngularVelocity_B(cone, t_ref);

  const std::size_t n = static_cast<std::size_t>(k_max - k_min + 1);
  std::vector<Eigen::Quaterniond> q(n);
  std::vector<Eigen::Vector3d> w(n), wdot(n);
  // Forward part: k >= max(k_min, 0).
  std::vector<double> times;
  const long kf0 = std::max(k_min, 0L);
  for (long k = kf0; k <= k_max; ++k) times.push_back(t_ref + static_cast<double>(k) * h);
  if (!times.empty()) {
    const auto states = forward.Propagate(initial, times);
    for (std::size_t j = 0; j < states.size(); ++j) {
      const auto idx = static_cast<std::size_t>(kf0 - k_min) + j;
      q[idx] = states[j].q_NED_B;
      w[idx] = states[j].omega_B_rad_s;
    }
  }
  // Backward part: k < 0, by time reversal s = 2 t_ref - t, omega~ = -omega.
  if (k_min < 0) {
    std::vector<double> s_times;
    const long kb1 = std::min(k_max, -1L);
    for (long k = kb1; k >= k_min; --k) s_times.push_back(t_ref - static_cast<double>(k) * h);
    RigidBodyState rev = initial;
    rev.omega_B_rad_s = -initial.omega_B_rad_s;
    const auto states = backward.Propagate(rev, s_times);
    for (std::size_t j = 0; j < states.size(); ++j) {
      const long k = kb1 - static_cast<long>(j);
      const auto idx = static_cast<std::size_t>(k - k_min);
      q[idx] = states[j].q_NED_B;
      w[idx] = -states[j].omega_B_rad_s;
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double t = t_ref + static_cast<double>(k_min + static_cast<long>(i)) * h;
    Eigen::Matrix<double, 7, 1> y;
    y << q[i].w(), q[i].x(), q[i].y(), q[i].z(), w[i];
    wdot[i] = forward.Derivative(t, y).tail<3>();
  }
  return std::make_shared<GridTruth>(t_ref, h, k_min, std::move(q), std::move(w), std::move(wdot));
}

std::vector<TrajectorySample> TabulateTrajectory(const Trajectory& traj, const Geodetic& launcher, double step) {
  std::vector<TrajectorySample> out;
  const double t0 = traj.StartTime(), t1 = traj.EndTime();
  const auto n = static_cast<std::size_t>(std::floor((t1 - t0) / step + 1e-9));
  for (std::size_t k = 0; k <= n + 1; ++k) {
    double t = t0 + static_cast<double>(k) * step;
    if (k == n + 1) {
      if (t1 - out.back().t_s < 1e-6) break;
      t = t1;
    }
    const TrajectoryState s = traj.At(t);
    const Eigen::Vector3d v_here = NeuAtLauncherFromNeuAt(s.position, launcher, s.velocity_N_mps);
    TrajectorySample r;
    r.t_s = t;
    r.lat_deg = RadToDeg(s.position.lat_rad);
    r.lon_deg = RadToDeg(s.position.lon_rad);
    r.alt_m = s.position.alt_m;
    r.v_north_mps = v_here(0);
    r.v_east_mps = v_here(1);
    r.v_up_mps = v_here(2);
    out.push_back(r);
  }
  return out;
}

JsonValue Vec3Json(const Eigen::Vector3d& v) { return JsonValue::NumberArray({v(0), v(1), v(2)}); }

// ---- Gyro platform (report section 1). ----

// True gimbal angles at the times t (increasing): GyroAnglesFromAttitude, with roll and pitch
// unwrapped (continuous) from the wrapped value at t[0]. Between samples the attitude is
// evaluated at substeps so that no step turns the body by more than 45 deg (|omega| dt), which
// keeps every wrapped increment well inside (-180, 180) deg.
std::vector<GyroAngles> TrueGyroAngles(const GyroReference& ref, const TruthAttitude& truth,
                                       const std::vector<double>& t, double* max_abs_yaw_rad) {
  std::vector<GyroAngles> out;
  out.reserve(t.size());
  *max_abs_yaw_rad = 0.0;
  if (t.empty()) return out;
  GyroAngles wrapped = GyroAnglesFromAttitude(ref, truth.RotationNedFromBody(t[0]));
  out.push_back(wrapped);
  double omega_prev = truth.BodyRate_B(t[0]).norm();
  for (std::size_t k = 1; k < t.size(); ++k) {
    const double dt = t[k] - t[k - 1];
    const double omega = truth.BodyRate_B(t[k]).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(std::max(omega, omega_prev) * dt / (kPi / 4))));
    omega_prev = omega;
    GyroAngles acc = out.back();
    for (int j = 1; j <= steps; ++j) {
      const double tj = j == steps ? t[k] : t[k - 1] + dt * j / steps;
      const GyroAngles w = GyroAnglesFromAttitude(ref, truth.RotationNedFromBody(tj));
      acc.roll_rad += WrapPi(w.roll_rad - wrapped.roll_rad);
      acc.pitch_rad += WrapPi(w.pitch_rad - wrapped.pitch_rad);
      acc.yaw_rad = w.yaw_rad;
      wrapped = w;
    }
    out.push_back(acc);
  }
  for (const GyroAngles& a : out) *max_abs_yaw_rad = std::max(*max_abs_yaw_rad, std::abs(a.yaw_rad));
  return out;
}

struct GyroSimOutput {
  NamedSeries series;                        // gyro.csv
  GyroAngles initial_measured;               // noise-free drifted angles at the first sample [rad]
  double max_abs_yaw_rad = 0.0;
  std::size_t dropped_rows = 0, spiked_values = 0, stuck_values = 0;
};

GyroSimOutput SimulateGyro(const SimGyroConfig& sg, const GyroConfig& gc, const TruthAttitude& truth, double A,
                           double B, std::uint64_t seed, const std::string& source) {
  const bool midas = gc.platform == GyroPlatform::kMidas;
  if (midas && sg.noise_sigma_V > 0.0) {
    throw InputError(source + ": gyro.noise_sigma_v: a MIDAS platform telemeters encoder counts, not volts; "
                     "use gyro.angle_noise_sigma_deg");
  }
  if (midas && sg.spike_amplitude_V) {
    throw InputError(source + ": gyro.faults.spikes.amplitude_v: a MIDAS platform telemeters counts; use amplitude_counts");
  }
  if (!midas && sg.spike_amplitude_counts) {
    throw InputError(source + ": gyro.faults.spikes.amplitude_counts: a " + GyroPlatformName(gc.platform) +
                     " platform telemeters volts; use amplitude_v");
  }
  GyroSimOutput out;
  NamedSeries& series = out.series;
  series.names = gc.ChannelNames();
  for (const GyroStuckFault& f : sg.stuck) {
    if (std::find(series.names.begin(), series.names.end(), f.channel) == series.names.end()) {
      std::string list;
      for (const std::string& n : series.names) {
        if (!list.empty()) list += ", ";
        list += n;
      }
      throw InputError(source + ": gyro.faults.stuck: '" + f.channel + "' is not a gyro.csv channel of the " +
                       GyroPlatformName(gc.platform) + " platform (" + list + ")");
    }
  }
  const auto count = static_cast<std::size_t>(std::floor((B - A) * gc.sample_rate_hz + 1e-9)) + 1;
  for (std::size_t k = 0; k < count; ++k) series.t_s.push_back(A + static_cast<double>(k) / gc.sample_rate_hz);
  const std::vector<GyroAngles> truth_angles = TrueGyroAngles(gc.reference, truth, series.t_s, &out.max_abs_yaw_rad);

  // Measured gimbal angles: truth + drift (t - t_ref) + white angle noise (3 draws per sample, always).
  std::mt19937_64 rng = MakeStream(seed, kStreamGyro);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<GyroAngles> measured(count);
  for (std::size_t k = 0; k < count; ++k) {
    const double dt = series.t_s[k] - sg.drift_t_ref_s;
    GyroAngles m = truth_angles[k];
    m.roll_rad += sg.drift_rad_s(0) * dt;
    m.pitch_rad += sg.drift_rad_s(1) * dt;
    m.yaw_rad += sg.drift_rad_s(2) * dt;
    if (k == 0) out.initial_measured = m;
    m.roll_rad += sg.angle_noise_sigma_rad * normal(rng);
    m.pitch_rad += sg.angle_noise_sigma_rad * normal(rng);
    m.yaw_rad += sg.angle_noise_sigma_rad * normal(rng);
    measured[k] = m;
  }
  std::vector<double> roll(count), pitch(count), yaw(count);
  for (std::size_t k = 0; k < count; ++k) {
    roll[k] = measured[k].roll_rad;
    pitch[k] = measured[k].pitch_rad;
    yaw[k] = measured[k].yaw_rad;
  }
  // Forward models (telemetry noise from the same stream, after the angle noise).
  switch (gc.platform) {
    case GyroPlatform::kMars: {
      MarsParams p = gc.mars;
      p.roll.noise_sigma_V = p.pitch.noise_sigma_V = p.yaw.noise_sigma_V = sg.noise_sigma_V;
      series.values.push_back(SimulateMarsVolts(p.roll, roll, rng));
      series.values.push_back(SimulateMarsVolts(p.pitch, pitch, rng));
      series.values.push_back(SimulateMarsVolts(p.yaw, yaw, rng));
      break;
    }
    case GyroPlatform::kMidas: {
      const MidasChannelParams* ch[3] = {&gc.midas.roll, &gc.midas.pitch, &gc.midas.yaw};
      const std::vector<double>* angle[3] = {&roll, &pitch, &yaw};
      for (int i = 0; i < 3; ++i) {
        std::vector<double> counts(count);
        for (std::size_t k = 0; k < count; ++k) counts[k] = MidasCountFromAngle(*ch[i], (*angle[i])[k]);
        series.values.push_back(std::move(counts));
      }
      break;
    }
    case GyroPlatform::kAcs: {
      AcsParams p = gc.acs;
      p.noise_sigma_V = sg.noise_sigma_V;
      // The roll potentiometer reads the roll modulo 360 deg (in [-180, 180)), clipping in the
      // band beyond its table (+-170 deg for 10370/10380); pitch and yaw are continuous.
      std::vector<GyroAngles> acs_angles = measured;
      for (GyroAngles& a : acs_angles) a.roll_rad = WrapPi(a.roll_rad);
      AcsTelemetry tm = SimulateAcs(p, acs_angles, rng);
      series.values.push_back(std::move(tm.roll_V));
      series.values.push_back(std::move(tm.pitch_coarse_V));
      if (p.model != AcsModel::k10390) series.values.push_back(std::move(tm.pitch_fine_V));
      series.values.push_back(std::move(tm.yaw_coarse_V));
      if (p.model != AcsModel::k10390) series.values.push_back(std::move(tm.yaw_fine_V));
      break;
    }
  }
  // Faults: spikes (two draws per value, always), stuck channels, then dropped rows.
  {
    std::mt19937_64 spike_rng = MakeStream(seed, kStreamGyroSpikes);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double amplitude = midas ? sg.spike_amplitude_counts.value_or(100.0) : sg.spike_amplitude_V.value_or(0.5);
    for (std::size_t k = 0; k < count; ++k) {
      for (std::vector<double>& channel : series.values) {
        const double draw = u(spike_rng), sign = u(spike_rng) < 0.5 ? -1.0 : 1.0;
        if (draw < sg.spike_fraction) {
          double v = channel[k] + sign * amplitude;
          if (midas) v = std::fmod(std::fmod(v, kMidasCountsPerTurn) + kMidasCountsPerTurn, kMidasCountsPerTurn);
          channel[k] = v;
          ++out.spiked_values;
        }
      }
    }
  }
  for (const GyroStuckFault& f : sg.stuck) {
    const auto index = static_cast<std::size_t>(
        std::find(series.names.begin(), series.names.end(), f.channel) - series.names.begin());
    std::vector<double>& channel = series.values[index];
    bool have = false;
    double held = 0.0;
    for (std::size_t k = 0; k < count; ++k) {
      const double t = series.t_s[k];
      if (t < f.interval.start_s) {
        held = channel[k];
        have = true;
      } else if (t <= f.interval.end_s) {
        if (!have) {
          held = channel[k];
          have = true;
        }
        channel[k] = held;
        ++out.stuck_values;
      }
    }
  }
  {
    std::mt19937_64 drop_rng = MakeStream(seed, kStreamGyroDropouts);
    const std::vector<bool> dropped = DropoutMask(count, sg.dropout_fraction, sg.dropout_mean_length, drop_rng);
    NamedSeries kept;
    kept.names = series.names;
    kept.values.resize(series.values.size());
    for (std::size_t k = 0; k < count; ++k) {
      if (dropped[k]) {
        ++out.dropped_rows;
        continue;
      }
      kept.t_s.push_back(series.t_s[k]);
      for (std::size_t i = 0; i < series.values.size(); ++i) kept.values[i].push_back(series.values[i][k]);
    }
    series = std::move(kept);
  }
  return out;
}

}  // namespace

SimulationResult Simulate(const SimulationConfig& config_in, const FlightConfig& flight_in,
                          std::optional<std::uint64_t> seed_override) {
  const auto wall0 = std::chrono::steady_clock::now();
  SimulationResult result;
  result.config = config_in;
  if (seed_override) result.config.seed = *seed_override;
  const SimulationConfig& cfg = result.config;
  const std::uint64_t seed = cfg.seed;
  const double A = cfg.span.start_s, B = cfg.span.end_s;

  // ---- 1. Flight config and environment on the tabulated trajectory. ----
  FlightConfig flight = flight_in;
  const Environment base_env(flight_in);
  std::vector<TrajectorySample> table = TabulateTrajectory(base_env.trajectory(), flight.site, cfg.trajectory_step_s);
  auto traj = std::make_shared<TabulatedTrajectory>(flight.site, table);
  if (!(A >= traj->StartTime() && B <= traj->EndTime())) {
    throw InputError(cfg.source_path + ": span_s [" + Num(A) + ", " + Num(B) + "] s is not inside the trajectory span [" +
                     Num(traj->StartTime()) + ", " + Num(traj->EndTime()) + "] s of " + flight_in.source_path);
  }
  flight.trajectory.source = TrajectoryConfig::Source::kFile;
  flight.trajectory.file = "trajectory.csv";
  result.environment = std::make_shared<Environment>(flight, traj);
  const Environment& env = *result.environment;
  const double env_t0 = std::max(traj->StartTime(), A - 1.0), env_t1 = std::min(traj->EndTime(), B + 1.0);
  const EnvironmentTable envt(env, env_t0, env_t1, 0.05);

  // ---- 2. Truth attitude. ----
  const SimAttitudeConfig& a = cfg.attitude;
  const double omega_x = 2.0 * kPi / a.spin_period_s;
  double transverse = 0.0, w_p = 0.0;
  if (a.precession_period_s) {
    w_p = 2.0 * kPi / *a.precession_period_s;
    transverse = a.axial_kgm2 * omega_x / (w_p * std::cos(a.half_cone_rad));
  } else {
    transverse = *a.transverse_kgm2;
    w_p = a.axial_kgm2 * omega_x / (transverse * std::cos(a.half_cone_rad));
  }
  const AxisymmetricInertia axi{a.axial_kgm2, transverse};
  axi.Check();
  const Eigen::Vector3d L_N = UnitNFromElAz(a.momentum_el_rad, a.momentum_az_rad);
  const double H = w_p * transverse;
  result.reference_coning = ConingFromMomentum<double>(axi, NedFromNeu<double>(L_N), H, a.half_cone_rad,
                                                       a.precession_phase_rad, a.spin_phase_rad, a.reference_time_s);
  result.inertia_B_kgm2 = InertiaTensor(a, transverse);
  const auto truth0 = std::chrono::steady_clock::now();
  if (a.model == SimAttitudeConfig::Model::kConing) {
    if (a.transverse_asymmetry != 0.0 || !a.products_kgm2.isZero()) {
      throw InputError(cfg.source_path + ": attitude.inertia: transverse_asymmetry and products_kgm2 need "
                       "attitude.model: rigid_body (the closed form is axisymmetric)");
    }
    result.truth = std::make_shared<ConingTruth>(result.reference_coning, A - 1.0, B + 1.0);
  } else {
    result.truth = MakeRigidBodyTruth(a, result.inertia_B_kgm2, result.reference_coning, *traj,
                                      std::max(traj->StartTime(), A - 0.5), std::min(traj->EndTime(), B + 0.5));
  }
  result.truth_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - truth0).count();
  const TruthAttitude& truth = *result.truth;
  const AttitudeFunction R_at = [&truth](double t) { return truth.RotationNedFromBody(t); };
  const DirectionNeuFunction moon_at = [&envt](double t) { return envt.MoonN(t); };

  // ---- 3. Magnetometer. ----
  const SimMagnetometerConfig& mc = cfg.magnetometer;
  sim_internal::MagnetometerSimSetup ms;
  const Mounting* mounts[3] = {&flight.instruments.magnetometer_x, &flight.instruments.magnetometer_y,
                               &flight.instruments.magnetometer_z};
  for (std::size_t i = 0; i < 3; ++i) {
    ms.lambda_rad[i] = mounts[i]->lambda_rad;
    ms.mu_rad[i] = mounts[i]->mu_rad;
  }
  ms.induced = mc.induced;
  ms.permanent_mG = mc.permanent_mG;
  ms.c0_mG = mc.bias_c0_mG;
  ms.c1_mG_per_s = mc.bias_c1_mG_per_s;
  ms.c2_mG_per_s2 = mc.bias_c2_mG_per_s2;
  ms.bias_t_ref_s = mc.bias_t_ref_s;
  if (mc.motor_enabled) {
    const auto& fm = flight.magnetometer.motor_interference;
    ms.motor_frequency_hz = mc.motor_frequency_hz ? *mc.motor_frequency_hz : (fm ? fm->frequency_hz : 50.0);
    ms.motor_amplitude_mG = mc.motor_amplitude_mG ? *mc.motor_amplitude_mG
                                                  : (fm ? fm->amplitude_mG : Eigen::Vector3d::Zero());
    ms.motor_phase_rad = mc.motor_phase_rad;
    ms.motor_frequency_rate_hz_per_s = mc.motor_frequency_rate_hz_per_s;
    ms.motor_wobble_amplitude_hz = mc.motor_wobble_amplitude_hz;
    ms.motor_wobble_period_s = mc.motor_wobble_period_s;
    ms.motor_wobble_phase_rad = mc.motor_wobble_phase_rad;
    ms.motor_t_ref_s = mc.motor_t_ref_s;
    MotorInterferenceConfig eff;
    eff.frequency_hz = ms.motor_frequency_hz;
    eff.amplitude_mG = ms.motor_amplitude_mG;
    flight.magnetometer.motor_interference = eff;
  } else {
    ms.motor_amplitude_mG.setZero();
    flight.magnetometer.motor_interference.reset();
  }
  ms.noise_sigma_V = mc.noise_sigma_V;
  ms.telemetry_bits = mc.telemetry_bits;
  ms.telemetry_min_V = flight.magnetometer.telemetry_min_v;
  ms.telemetry_max_V = flight.magnetometer.telemetry_max_v;
  ms.jitter_sigma_s = mc.jitter_sigma_s;
  ms.sample_rate_hz = flight.magnetometer.sample_rate_hz;
  if (mc.linear_vendor_curve) {
    flight.magnetometer.vendor_calibration.field_mG = {-600.0, 600.0};
    flight.magnetometer.vendor_calibration.volts = {2.40 - 0.004 * 600.0, 2.40 + 0.004 * 600.0};
  }
  ms.table_field_mG = flight.magnetometer.vendor_calibration.field_mG;
  ms.table_volts_V = flight.magnetometer.vendor_calibration.volts;
  const auto mag_count = static_cast<std::size_t>(std::floor((B - A) * ms.sample_rate_hz + 1e-9)) + 1;
  std::mt19937_64 mag_rng = MakeStream(seed, kStreamMagnetometer);
  const auto field_B_at = [&](double t) { return BodyFromNeu(truth.RotationNedFromBody(t), envt.FieldN(t)); };
  sim_internal::MagnetometerSimOutput mag = sim_internal::SimulateMagnetometer(ms, field_B_at, A, mag_count, mag_rng);

  // ---- 4. Lunar sensor. ----
  LunarSensorParams lp;
  lp.lambda_rad = flight.instruments.lunar_sensor.lambda_rad;
  // Per-flight mounting azimuth and clock errors (their own stream: the other draws do not move).
  std::mt19937_64 mount_rng = MakeStream(seed, kStreamLunarMounting);
  std::normal_distribution<double> mount_normal(0.0, 1.0);
  const double mu_error_rad = cfg.lunar_sensor.mu_error_sigma_rad * mount_normal(mount_rng);
  const double clock_error_s = cfg.lunar_sensor.clock_offset_sigma_s * mount_normal(mount_rng);
  lp.mu_rad = flight.instruments.lunar_sensor.mu_rad + mu_error_rad;
  LunarSensorParams lp_nominal = lp;  // the photometers share the NOMINAL azimuth (section 2.2)
  lp_nominal.mu_rad = flight.instruments.lunar_sensor.mu_rad;
  lp.min_angle_rad = flight.lunar_sensor.angle_min_rad;
  lp.max_angle_rad = flight.lunar_sensor.angle_max_rad;
  lp.resolution_rad = flight.lunar_sensor.resolution_rad;
  const LunarSensor lunar(lp);
  LunarEventOptions lo;
  double shortest_period = a.spin_period_s;
  for (const DespinEvent& d : a.despins) shortest_period = std::min(shortest_period, 2.0 * kPi / std::abs(d.axial_rate_after_rad_s));
  lo.spin_period_s = shortest_period;
  lo.grid_points_per_spin = 32;
  result.true_readouts = lunar.FindReadouts(R_at, moon_at, A, B, lo);
  const SimLunarSensorConfig& lc = cfg.lunar_sensor;
  std::mt19937_64 lunar_rng = MakeStream(seed, kStreamLunar);
  std::normal_distribution<double> normal(0.0, 1.0);
  LunarReadouts readouts;
  for (const LunarReadout& r : result.true_readouts) {
    const double z_t = normal(lunar_rng), z_a = normal(lunar_rng);  // two draws per readout, always
    const double t = r.t_s + lc.timing_sigma_s * z_t + cfg.faults.lunar_clock_offset_s + clock_error_s;
    const LunarReading reading = lunar.Read(r.angle_rad + lc.angle_noise_sigma_rad * z_a);
    bool output_angle = !reading.saturated;
    if (lc.saturation == SimLunarSensorConfig::Saturation::kAlways) output_angle = false;
    if (lc.saturation == SimLunarSensorConfig::Saturation::kSchedule) {
      bool inside = false;
      for (const TimeInterval& iv : lc.schedule) inside = inside || (r.t_s >= iv.start_s && r.t_s <= iv.end_s);
      output_angle = output_angle && inside;
    }
    if (!readouts.t_s.empty() && !(t > readouts.t_s.back())) {
      ++result.faults.dropped_readouts;
      continue;
    }
    readouts.t_s.push_back(t);
    readouts.angle_rad.push_back(output_angle ? reading.angle_rad : std::numeric_limits<double>::quiet_NaN());
  }

  // ---- 5. Photometers and derived lunar angles. ----
  const SimPhotometersConfig& pc = cfg.photometers;
  std::optional<NamedSeries> photometer;
  std::optional<LunarAngles> lunar_angles;
  for (const auto& [name, resp] : pc.per_photometer) {
    const bool known = std::any_of(flight.instruments.photometers.begin(), flight.instruments.photometers.end(),
                                   [&](const NamedMounting& m) { return m.name == name; });
    if (!known) {
      throw InputError(cfg.source_path + ": photometers.per_photometer." + name +
                       ": the flight config has no photometer of that name");
    }
  }
  if (pc.enabled && !flight.instruments.photometers.empty()) {
    TimeInterval window{A, B};
    if (pc.window) {
      window = *pc.window;
    } else if (flight.photometers && flight.photometers->window) {
      window = *flight.photometers->window;
    }
    window.start_s = std::max(window.start_s, A);
    window.end_s = std::min(window.end_s, B);
    if (!(window.end_s > window.start_s)) {
      throw InputError(cfg.source_path + ": the photometer window does not overlap span_s");
    }
    const auto count = static_cast<std::size_t>(std::floor((window.end_s - window.start_s) * pc.rate_hz + 1e-9)) + 1;
    NamedSeries series;
    for (std::size_t k = 0; k < count; ++k) series.t_s.push_back(window.start_s + static_cast<double>(k) / pc.rate_hz);
    std::vector<LunarAngleMeasurement> all;
    std::uint32_t index = 0;
    for (const NamedMounting& m : flight.instruments.photometers) {
      SimPhotometerResponse r = pc.default_response;
      for (const auto& [name, resp] : pc.per_photometer)
        if (name == m.name) r = resp;
      PhotometerParams pp;
      pp.name = m.name;
      pp.lambda_rad = m.mounting.lambda_rad;
      pp.mu_rad = m.mounting.mu_rad;
      pp.fwhm_rad = r.fwhm_rad;
      pp.cutoff_rad = r.cutoff_rad;
      pp.background = r.background;
      pp.brightness = r.brightness;
      pp.noise_sigma = r.noise_sigma;
      pp.sample_rate_hz = pc.rate_hz;
      const Photometer ph(pp);
      std::mt19937_64 rng = MakeStream(seed, kStreamPhotometer0 + index++);
      series.names.push_back(m.name);
      series.values.push_back(ph.SampleSeries(R_at, moon_at, window.start_s, count, rng));
      PhotometerPeakOptions po;
      po.threshold = pc.peak_threshold;
      po.min_separation_s = pc.peak_min_separation_s;
      po.tilt_toward_nose_rad = PhotometerTiltTowardNoseRad(pp, lp_nominal);
      po.sigma_angle_rad = pc.angle_sigma_rad;
      po.sigma_t_s = pc.time_sigma_s;
      const auto peaks = ReadPhotometerPeaks(series.t_s, series.values.back(), po);
      all.insert(all.end(), peaks.begin(), peaks.end());
    }
    std::sort(all.begin(), all.end(), [](const auto& x, const auto& y) { return x.t_s < y.t_s; });
    LunarAngles la;
    std::mt19937_64 error_rng = MakeStream(seed, kStreamLunarAngleError);
    std::normal_distribution<double> unit_normal(0.0, 1.0);
    for (const LunarAngleMeasurement& m : all) {
      if (!la.t_s.empty() && !(m.t_s > la.t_s.back())) continue;
      la.t_s.push_back(m.t_s);
      const double extra_rad = pc.angle_error_sigma_rad > 0.0 ? pc.angle_error_sigma_rad * unit_normal(error_rng) : 0.0;
      la.angle_rad.push_back(m.angle_rad + extra_rad);
      la.sigma_rad.push_back(std::hypot(m.sigma_angle_rad, pc.angle_error_sigma_rad));
      la.sigma_t_s.push_back(m.sigma_t_s);
    }
    photometer = std::move(series);
    if (!flight.photometers) flight.photometers = PhotometersConfig{};
    if (la.size() > 0) {  // no peaks (the Moon never crossed a field of view): no lunar_angles.csv
      lunar_angles = std::move(la);
      if (!flight.lunar_angles) flight.lunar_angles = LunarAnglesConfig{};
    } else {
      flight.lunar_angles.reset();
    }
  } else {
    flight.photometers.reset();
    flight.lunar_angles.reset();
  }

  // ---- 6. Faults on the magnetometer telemetry. ----
  const SimFaultsConfig& fc = cfg.faults;
  const double vmin = ms.telemetry_min_V, vmax = ms.telemetry_max_V;
  {
    std::mt19937_64 rng = MakeStream(seed, kStreamSpikes);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (std::size_t k = 0; k < mag.t_s.size(); ++k) {
      for (int i = 0; i < 3; ++i) {
        const double draw = u(rng), sign = u(rng) < 0.5 ? -1.0 : 1.0;  // two draws always
        if (draw < fc.spike_fraction) {
          mag.volts_V[k](i) = std::clamp(mag.volts_V[k](i) + sign * fc.spike_amplitude_V, vmin, vmax);
          ++result.faults.spiked_values;
        }
      }
    }
  }
  // Stuck channels after the spikes: a stuck channel outputs its held value, whatever.
  for (const StuckFault& s : fc.stuck) {
    bool have = false;
    double held = 0.0;
    for (std::size_t k = 0; k < mag.t_s.size(); ++k) {
      const double t = mag.t_s[k];
      if (t < s.interval.start_s) {
        held = mag.volts_V[k](s.channel);
        have = true;
      } else if (t <= s.interval.end_s) {
        if (!have) {
          held = mag.volts_V[k](s.channel);
          have = true;
        }
        mag.volts_V[k](s.channel) = held;
        ++result.faults.stuck_values;
      }
    }
  }
  MagnetometerSamples samples;
  {
    std::mt19937_64 rng = MakeStream(seed, kStreamDropouts);
    const std::vector<bool> dropped = DropoutMask(mag.t_s.size(), fc.dropout_fraction, fc.dropout_mean_length, rng);
    for (std::size_t k = 0; k < mag.t_s.size(); ++k) {
      if (dropped[k]) {
        ++result.faults.dropped_rows;
        continue;
      }
      samples.t_s.push_back(mag.t_s[k]);
      samples.x_v.push_back(mag.volts_V[k](0));
      samples.y_v.push_back(mag.volts_V[k](1));
      samples.z_v.push_back(mag.volts_V[k](2));
    }
  }

  // ---- 7. Gyro platform. ----
  std::optional<NamedSeries> gyro_series;
  JsonValue gyro_json;  // null without a gyro
  if (cfg.gyro && !flight.gyro) {
    throw InputError(cfg.source_path + ": gyro: the flight config " + flight_in.source_path +
                     " has no gyro: section (platform, references, channels)");
  }
  const SimGyroConfig sg = cfg.gyro.value_or(SimGyroConfig{});
  if (flight.gyro && !sg.enabled) flight.gyro.reset();
  if (flight.gyro) {
    GyroSimOutput g = SimulateGyro(sg, *flight.gyro, truth, A, B, seed, cfg.source_path);
    // The bundle's conversion parameters start at the simulated first sample: its channels'
    // initial angles (which select the span / turn of the first reading) are the noise-free
    // drifted angles there.
    GyroConfig& gc = *flight.gyro;
    const double initial[3] = {g.initial_measured.roll_rad, g.initial_measured.pitch_rad, g.initial_measured.yaw_rad};
    MarsChannelParams* mars[3] = {&gc.mars.roll, &gc.mars.pitch, &gc.mars.yaw};
    MidasChannelParams* midas[3] = {&gc.midas.roll, &gc.midas.pitch, &gc.midas.yaw};
    for (int i = 0; i < 3; ++i) {
      mars[i]->initial_angle_rad = initial[i];
      midas[i]->initial_angle_rad = initial[i];
    }
    gyro_json = JsonValue::MakeObject();
    gyro_json.Set("platform", GyroPlatformName(gc.platform))
        .Set("sample_rate_hz", gc.sample_rate_hz)
        .Set("rows", g.series.size())
        .Set("drift_deg_s", Vec3Json(sg.drift_rad_s * kRadToDeg))
        .Set("drift_t_ref_s", sg.drift_t_ref_s)
        .Set("angle_noise_sigma_deg", RadToDeg(sg.angle_noise_sigma_rad))
        .Set("noise_sigma_v", sg.noise_sigma_V)
        .Set("initial_angles_deg", Vec3Json(Eigen::Vector3d(initial[0], initial[1], initial[2]) * kRadToDeg))
        .Set("max_abs_yaw_deg", RadToDeg(g.max_abs_yaw_rad))
        .Set("dropped_rows", g.dropped_rows)
        .Set("spiked_values", g.spiked_values)
        .Set("stuck_values", g.stuck_values);
    if (gc.platform == GyroPlatform::kAcs) gyro_json.Set("acs_model", AcsModelName(gc.acs.model));
    gyro_series = std::move(g.series);
  }

  // ---- Truth rows. ----
  std::vector<double> truth_times;
  const auto truth_count = static_cast<std::size_t>(std::floor((B - A) * cfg.truth.rate_hz + 1e-9)) + 1;
  for (std::size_t k = 0; k < truth_count; ++k) truth_times.push_back(A + static_cast<double>(k) / cfg.truth.rate_hz);
  if (cfg.truth.include_readout_times) {
    for (const LunarReadout& r : result.true_readouts) truth_times.push_back(r.t_s);
    std::sort(truth_times.begin(), truth_times.end());
    std::vector<double> unique;
    for (double t : truth_times)
      if (unique.empty() || t - unique.back() > 1e-9) unique.push_back(t);
    truth_times.swap(unique);
  }
  std::vector<AttitudeSample> truth_rows;
  truth_rows.reserve(truth_times.size());
  for (double t : truth_times) truth_rows.push_back(AttitudeSampleFromRotation(t, truth.RotationNedFromBody(t)));

  // ---- Bundle. ----
  result.bundle.config = flight;
  result.bundle.magnetometer = std::move(samples);
  result.bundle.lunar_sensor = std::move(readouts);
  result.bundle.photometer = std::move(photometer);
  result.bundle.lunar_angles = std::move(lunar_angles);
  result.bundle.trajectory = std::move(table);
  result.bundle.truth = std::move(truth_rows);
  result.bundle.gyro = std::move(gyro_series);

  // ---- truth_parameters.json ----
  JsonValue tp = JsonValue::MakeObject();
  tp.Set("seed", seed).Set("span_s", JsonValue::NumberArray({A, B}));
  JsonValue att = JsonValue::MakeObject();
  const ConingParams<double>& c = result.reference_coning;
  const ElAz L_elaz = ElAzFromN(NeuFromNed<double>(c.L_NED));
  att.Set("model", a.model == SimAttitudeConfig::Model::kConing ? "coning" : "rigid_body")
      .Set("reference_time_s", c.t_ref_s)
      .Set("momentum_el_deg", RadToDeg(L_elaz.el_rad))
      .Set("momentum_az_deg", RadToDeg(L_elaz.az_rad))
      .Set("half_cone_deg", RadToDeg(c.half_cone_rad))
      .Set("precession_rate_deg_s", RadToDeg(c.precession_rate_rad_s))
      .Set("relative_spin_rate_deg_s", RadToDeg(c.relative_spin_rate_rad_s))
      .Set("axial_rate_deg_s", RadToDeg(omega_x))
      .Set("precession_phase_deg", RadToDeg(c.precession_phase_rad))
      .Set("spin_phase_deg", RadToDeg(c.spin_phase_rad))
      .Set("angular_momentum_kgm2_s", H);
  JsonValue inertia = JsonValue::MakeArray();
  for (int r = 0; r < 3; ++r)
    inertia.Push(Vec3Json(result.inertia_B_kgm2.row(r).transpose()));
  att.Set("inertia_B_kgm2", inertia);
  if (a.aero) {
    att.Set("aero_restoring_Nm_per_Pa_per_rad", a.aero->restoring_Nm_per_Pa_per_rad)
        .Set("aero_transverse_damping_Nm_s_per_Pa_rad", a.aero->transverse_damping_Nm_s_per_Pa_rad)
        .Set("aero_roll_damping_Nm_s_per_Pa_rad", a.aero->roll_damping_Nm_s_per_Pa_rad);
  }
  tp.Set("attitude", att);
  JsonValue mag_json = JsonValue::MakeObject();
  mag_json.Set("lambda_deg", JsonValue::NumberArray({RadToDeg(ms.lambda_rad[0]), RadToDeg(ms.lambda_rad[1]), RadToDeg(ms.lambda_rad[2])}))
      .Set("mu_deg", JsonValue::NumberArray({RadToDeg(ms.mu_rad[0]), RadToDeg(ms.mu_rad[1]), RadToDeg(ms.mu_rad[2])}));
  JsonValue induced = JsonValue::MakeArray();
  for (int r = 0; r < 3; ++r) induced.Push(Vec3Json(ms.induced.row(r).transpose()));
  mag_json.Set("induced_b1_b9_rows", induced)
      .Set("permanent_mG", Vec3Json(ms.permanent_mG))
      .Set("bias_c0_mG", Vec3Json(ms.c0_mG))
      .Set("bias_c1_mG_per_s", Vec3Json(ms.c1_mG_per_s))
      .Set("bias_c2_mG_per_s2", Vec3Json(ms.c2_mG_per_s2))
      .Set("bias_t_ref_s", ms.bias_t_ref_s)
      .Set("motor_frequency_hz", ms.motor_frequency_hz)
      .Set("motor_amplitude_mG", Vec3Json(ms.motor_amplitude_mG))
      .Set("motor_phase_deg", Vec3Json(ms.motor_phase_rad * kRadToDeg))
      .Set("motor_frequency_rate_hz_per_s", ms.motor_frequency_rate_hz_per_s)
      .Set("motor_wobble_amplitude_hz", ms.motor_wobble_amplitude_hz)
      .Set("motor_wobble_period_s", ms.motor_wobble_period_s)
      .Set("motor_wobble_phase_deg", RadToDeg(ms.motor_wobble_phase_rad))
      .Set("motor_t_ref_s", ms.motor_t_ref_s)
      .Set("noise_sigma_v", ms.noise_sigma_V)
      .Set("telemetry_bits", ms.telemetry_bits)
      .Set("jitter_sigma_s", ms.jitter_sigma_s)
      .Set("vendor_curve", mc.linear_vendor_curve ? "linear" : "flight")
      .Set("sensor_saturated_values", mag.sensor_saturated)
      .Set("telemetry_clipped_values", mag.telemetry_clipped);
  tp.Set("magnetometer", mag_json);
  JsonValue lun = JsonValue::MakeObject();
  lun.Set("timing_sigma_s", lc.timing_sigma_s)
      .Set("clock_offset_s", fc.lunar_clock_offset_s + clock_error_s)
      .Set("mu_true_deg", RadToDeg(lp.mu_rad))
      .Set("mu_error_deg", RadToDeg(mu_error_rad))
      .Set("angle_noise_sigma_deg", RadToDeg(lc.angle_noise_sigma_rad))
      .Set("true_readouts", result.true_readouts.size())
      .Set("readouts_with_angle", result.bundle.lunar_sensor.CountWithAngle());
  tp.Set("lunar_sensor", lun);
  JsonValue faults = JsonValue::MakeObject();
  faults.Set("dropped_rows", result.faults.dropped_rows)
      .Set("spiked_values", result.faults.spiked_values)
      .Set("stuck_values", result.faults.stuck_values)
      .Set("dropped_readouts", result.faults.dropped_readouts);
  tp.Set("faults", faults);
  if (!gyro_json.IsNull()) tp.Set("gyro", gyro_json);
  result.truth_parameters = tp;
  result.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

SimulationResult SimulateFile(const std::string& experiment_path, std::optional<std::uint64_t> seed) {
  const SimulationConfig config = LoadSimulationConfig(experiment_path);
  const FlightConfig flight = LoadFlightConfig(config.FlightPath());
  return Simulate(config, flight, seed);
}

void WriteSimulation(const SimulationResult& result, const std::string& dir_in) {
  fs::path dir(dir_in);
  while (!dir.empty() && dir.filename().empty()) dir = dir.parent_path();  // "out/" -> "out"
  if (dir.empty()) throw InputError("simulate: empty output folder name");
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::exists(dir / "simulation.yaml", ec)) {
    throw InputError("simulate: output folder " + dir.string() +
                     " exists and does not hold a previous simulation (no simulation.yaml); choose a new folder");
  }
  const fs::path tmp = dir.string() + ".tmp";
  fs::remove_all(tmp, ec);
  WriteBundle(result.bundle, tmp.string());
  SimulationConfig eff = result.config;
  eff.flight_file = kFlightYamlName;  // the bundle's own flight.yaml makes it self-contained
  WriteTextAtomic((tmp / "simulation.yaml").string(),
                  "# Original flight: " + result.config.FlightPath() + "\n" + SimulationConfigToYaml(eff));
  WriteSummaryJson((tmp / "truth_parameters.json").string(), result.truth_parameters);
  const fs::path old = dir.string() + ".old";
  if (fs::exists(dir, ec)) {
    fs::remove_all(old, ec);
    fs::rename(dir, old, ec);
    if (ec) throw InputError("simulate: cannot move the previous " + dir.string() + " aside: " + ec.message());
  }
  fs::rename(tmp, dir, ec);
  if (ec) throw InputError("simulate: cannot rename " + tmp.string() + " to " + dir.string() + ": " + ec.message());
  fs::remove_all(old, ec);
}

}  // namespace spinaxis

// \brief Parameter blocks of the joint estimator: their layout, units and conversion to models.
//
// One flight = one or more coning segments + one shared calibration. Every block is a plain
// double array owned by the estimator; Ceres sees the arrays below. Layouts are fixed here so
// that residual functors (problems/), initialisation and outputs (estimator/) agree.
//
// Segment (torque-free closed form, models/coning.h, about t_ref_s of the segment):
//   L_NED[3]      angular momentum direction, unit, NED components (ceres::SphereManifold<3>)
//   motion[5]     [0] half_cone_rad              alpha [rad]
//                 [1] precession_rate_rad_s      w_p [rad/s]
//                 [2] relative_spin_rate_rad_s   w_r [rad/s]
//                 [3] precession_phase_rad       phi0 [rad] at t_ref_s
//                 [4] spin_phase_rad             psi0 [rad] at t_ref_s
// Calibration (shared by all segments; models/magnetometer_model.h's chain):
//   bias[9]       [c0x c0y c0z] [mG], [c1x c1y c1z] [mG/s], [c2x c2y c2z] [mG/s^2] about
//                 bias_t_ref_s (the permanent field is c0: perm is not a separate parameter)
//   induced[9]    b1..b9 of Eq. (2.5-1), row-major, row i = magnetometer axis i [dimensionless]
//   motor[7]      [amp_x amp_y amp_z] [mG], [phase_x phase_y phase_z] [rad], [f0] [Hz]
//   clock[1]      lunar sensor clock minus magnetometer clock [s]: a readout stamped t was at
//                 t - clock on the magnetometer's time base
//   lunar_mu[1]   mounting azimuth of the lunar sensor about the axis [rad] (nominally 0 = body +y)
#pragma once

#include <array>

#include <Eigen/Core>

#include "models/coning.h"
#include "models/magnetometer_model.h"

namespace spinaxis {

inline constexpr int kConingLSize = 3;
inline constexpr int kConingMotionSize = 5;
inline constexpr int kBiasSize = 9;
inline constexpr int kInducedSize = 9;
inline constexpr int kMotorSize = 7;

/// Parameters of one coning segment.
struct SegmentBlocks {
  double t_begin_s = 0.0;  ///< segment start [s]
  double t_end_s = 0.0;    ///< segment end [s]
  double t_ref_s = 0.0;    ///< reference time of the phases [s] (constant)
  std::array<double, kConingLSize> L_NED{1.0, 0.0, 0.0};
  std::array<double, kConingMotionSize> motion{};
};

/// Calibration shared by all segments.
struct CalibrationBlocks {
  double bias_t_ref_s = 0.0;  ///< reference time of the bias polynomial [s] (constant)
  double motor_t_ref_s = 0.0;  ///< reference time of the motor phases [s] (constant)
  std::array<double, kBiasSize> bias{};
  std::array<double, kInducedSize> induced{};
  std::array<double, kMotorSize> motor{};
  std::array<double, 1> clock{};
  std::array<double, 1> lunar_mu{};
};

/// The closed-form parameters (models/coning.h) of a segment from its blocks.
template <typename T>
ConingParams<T> ConingFromBlocks(const T* L_NED, const T* motion, double t_ref_s) {
  ConingParams<T> p;
  p.L_NED = Eigen::Matrix<T, 3, 1>(L_NED[0], L_NED[1], L_NED[2]);
  p.half_cone_rad = motion[0];
  p.precession_rate_rad_s = motion[1];
  p.relative_spin_rate_rad_s = motion[2];
  p.precession_phase_rad = motion[3];
  p.spin_phase_rad = motion[4];
  p.t_ref_s = t_ref_s;
  return p;
}

}  // namespace spinaxis

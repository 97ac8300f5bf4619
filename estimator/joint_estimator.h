// \brief The joint estimator: the flight window as a chain of torque-free coning pieces (the
// anchor segment one piece, drifting segments many short ones) and the shared magnetometer
// calibration fitted jointly to raw magnetometer volts, lunar readout times and lunar angles in one
// Ceres problem, with covariance and the attitude time series with sigmas.
//
// Pipeline (SolveJoint):
//   1. environment (IGRF field, topocentric Moon) along the bundle's trajectory, tabulated;
//   2. magnetometer preprocessing: samples outside the vendor table or flagged as spikes (a robust
//      test against the median of their neighbours) get weight 0; the motor line (~50 Hz) is
//      removed by a zero-phase windowed-sinc low-pass (cutoff 35 Hz: the ~5.7 Hz spin and its first
//      five harmonics, which the vendor curve makes, stay in), decimated (default 3: 111/s), so
//      the motor block stays constant (amplitudes 0) in this version;
//   3. segmentation: the config's boundaries inside the window cut it into segments; the longest
//      is the anchor, modelled as one torque-free piece; every other segment "drifts" (section 4:
//      the precession axis is not constant on ascent and descent) and is cut into pieces of at
//      most drift_piece_s, each its own torque-free closed form (the osculating motion), tied to
//      its neighbours by attitude continuity at the join and a random-walk prior on L, alpha and
//      the rates (problems/continuity_residual.h);
//   4. initialisation of the anchor from the data alone (estimator/joint_init.h): ranked
//      hypotheses, each solved on a decimated subset; the best by cost is solved on all samples
//      (Levenberg-Marquardt, DENSE_NORMAL_CHOLESKY, residuals batched 16 per block);
//   5. outward continuation: each drifting piece starts as its neighbour's motion and is solved
//      alone, moving away from the anchor; then everything together (SPARSE_NORMAL_CHOLESKY);
//   6. per-axis noise re-estimated from the residuals, one more solve, then the covariance from
//      J^T J of the weighted residuals (tangent space of each L), rank and weakest directions;
//   7. attitude at output_rate_hz with the axis covariance propagated from its piece's block,
//      scaled by the piece's reduced chi-square where the model misfits (the noise is measured on
//      the anchor).
// With JointOptions::dynamics (the default) steps 5-7 are replaced by the dynamic stage
// (estimator/joint_dynamic.h): nodes every dynamic_node_s over the whole window, the motion between
// them integrated under the aerodynamic restoring torque (models/spin_dynamics.h), grown outward
// from the anchor and solved with the calibration; the torque-free pieces remain for --no-dynamics.
// An anchor whose every hypothesis misfits grossly (> 0.05 V) is initialised again on its halves.
// Not yet modelled (so reported, not hidden): the motor line inside the fit, the photometer
// intensity residual, rate jumps at events (the drift prior spans every join).
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "estimator/bundle.h"
#include "estimator/json.h"
#include "models/spin_dynamics.h"
#include "problems/joint_parameters.h"

namespace spinaxis {

/// Options of the joint estimator.
struct JointOptions {
  double t_begin_s = -1.0;       ///< fit window start [s]; < 0: the config's segments.window
  double t_end_s = -1.0;         ///< fit window end [s]; < 0: the config's segments.window
  double output_rate_hz = 50.0;  ///< attitude.csv rate [Hz]
  /// Keep every n-th low-passed magnetometer sample, >= 1; 0 (auto): every 9 ms, i.e. every 3rd
  /// at 333/s (EffectiveDecimation).
  int decimation = 0;
  double lowpass_cutoff_hz = 35.0;  ///< magnetometer low-pass cutoff [Hz] (the spin harmonics of the vendor curve stay in)
  /// FIR half length [samples at the raw rate]; 0 (auto): 0.3 s, i.e. 100 at 333/s (transition
  /// ~9 Hz: the 50 Hz motor line out) (EffectiveLowpassHalfTaps).
  int lowpass_half_taps = 0;
  bool use_readout_times = true;   ///< lunar readout-time residuals
  bool use_sensor_angles = true;   ///< unsaturated lunar sensor angles
  bool use_lunar_angles = true;    ///< lunar_angles.csv (photometer-derived)
  double readout_timing_sigma_s = 0.001;  ///< readout time sigma [s]
  double sensor_angle_sigma_deg = 1.0;    ///< unsaturated angle sigma [deg] (+-1 deg, 2 deg steps)
  int hypotheses = 3;            ///< initial hypotheses tried (coarse solve each), >= 1
  int hypotheses_full = 1;       ///< of those, the best by coarse cost solved on all samples, >= 1
  /// Drifting segments (every segment but the anchor, the longest) are split into pieces of at
  /// most this length [s], each a torque-free closed form, tied by attitude continuity and a
  /// random-walk prior on L, alpha and the rates (problems/continuity_residual.h).
  double drift_piece_s = 2.0;
  double drift_L_sigma_rad_per_sqrt_s = 0.05;          ///< random walk of L [rad/sqrt(s)]
  double drift_half_cone_sigma_rad_per_sqrt_s = 0.03;  ///< random walk of alpha [rad/sqrt(s)]
  double drift_rate_sigma_rad_s_per_sqrt_s = 0.05;     ///< of w_p, w_r [rad/s/sqrt(s)]
  double continuity_sigma_deg = 0.01;  ///< attitude continuity at each join [deg]
  /// The anchor's ends drift instead where blocks of anchor_block_s [s] misfit the torque-free
  /// model by more than anchor_trim_factor x the median block's RMS (0: never trim).
  double anchor_trim_factor = 1.5;
  double anchor_block_s = 5.0;
  /// A drifting piece whose magnetometer error RMS exceeds this x the anchor's noise [-] is a
  /// misfit: then the anchor and calibration are solved without the drifting pieces (see
  /// JointSolution::pieces_consistent).
  double misfit_limit = 1.5;
  /// Model the fast line the low-pass removed (amplitude from the removed band): the vendor
  /// curve averaged over its phase (problems/magnetometer_residual.h). Off: the curve alone.
  bool model_lowpassed_line = true;
  /// Dynamic model: compare the low-passed samples with the low-passed prediction (the
  /// prediction on the raw sample grid through the same FIR), not the prediction at the sample
  /// time, which still holds the vendor curve's spin harmonics above the cutoff.
  bool lowpass_prediction = true;
  /// The dynamic model over the whole window (estimator/joint_dynamic.h): nodes every
  /// dynamic_node_s [s], the motion between them integrated under the aerodynamic restoring
  /// torque (models/spin_dynamics.h). Off: the torque-free pieces above.
  bool dynamics = true;
  double dynamic_node_s = 2.0;        ///< node spacing [s]
  /// Integration step [s]: of every interval when dynamic_step_turn_rad is 0, else only where
  /// the motion is not known yet (the layout, before the growth reaches an interval).
  double dynamic_step_s = 0.05;
  /// The step of each interval adapted to its node's motion: at most this turn per step at the
  /// fastest rate in the non-rolling frame, |h| + sqrt(kappa) + kappa delta [rad] (0: the fixed
  /// dynamic_step_s), within [0.001, 0.5] s.
  double dynamic_step_turn_rad = 0.15;
  /// The Jacobians' integration (SpinTrackCache's SpinNodeJet track) at this many times each
  /// interval's step in the solves on a subset of the samples (in [1, 8]; each interval's steps
  /// are then a multiple of it); residuals, the all-sample solve and the covariance always at the
  /// interval's own step. 2: seed 1's growth and coarse solves ~25% faster, the benches the same
  /// to 3 digits.
  int dynamic_jacobian_step_factor = 2;
  /// Process noise of the node joins: a torque the model lacks moves h = H / I_t by this random
  /// walk [rad/s/sqrt(s)]; the spin rate by the second. With estimate_process_noise the first
  /// is only the start: each join's is then estimated from the data (variance components), and
  /// so is the photometer angles' sigma scale.
  double dynamic_h_sigma_rad_s_per_sqrt_s = 1e-4;
  bool estimate_process_noise = true;
  /// Dynamic model: a Cauchy loss on each interval's magnetometer block with scale^2 = this x its
  /// rows (0: none), so that an interval the model misfits grossly cannot drag the rest.
  double interval_loss_factor = 25.0;
  /// Dynamic model: the attitude sigmas from a cluster-robust ("sandwich") covariance
  /// (joint_detail::ClusterRobustCovariance): the magnetometer rows' scores summed over clusters
  /// of this length within each interval [s], so that residuals correlated within it (the
  /// low-pass's, a motion the model lacks) count as they scatter, and the joins' attitude
  /// continuity (a constraint the solver holds softly; exact for the truth) adds no error. 0:
  /// the model covariance (J^T J)^-1 scaled by each interval's misfit (its RMS / the anchor's)^2.
  double covariance_cluster_s = 0.25;
  double dynamic_n_sigma_rad_s_per_sqrt_s = 1e-5;
  int dynamic_grow_window = 4;        ///< intervals solved at each growth step
  int dynamic_grow_stride = 4;        ///< every n-th sample in the growth solves
  double aero_scale_prior_sigma = 0.5;      ///< prior sigma of a1 about log(10 km / 7.2 km) [-]
  double aero_curvature_prior_sigma = 0.3;  ///< prior sigma of a2 about 0 [1 / 10 km]
  /// Prior sigma of the pitch damping a3 about 0 [s] (models/spin_dynamics.h: the damping moment
  /// per transverse rate over the restoring moment per radian at 1 km/s; a slender rocket's
  /// C_mq / C_m_alpha of 10-100 with a 0.36 m reference length gives 0.002-0.02 s).
  double aero_damping_prior_sigma_s = 0.03;
  /// Prior sigma of each component of the transverse inertia asymmetry c = a (cos 2 phi0, sin 2
  /// phi0) about 0 [-] (models/spin_dynamics.h, SpinWobbleBasis: principal transverse inertias
  /// I_t (1 +- a), the larger at phi0 from body +y; in body axes c1 = (I_yy - I_zz) / (I_yy +
  /// I_zz), c2 = 2 I_yz / (I_yy + I_zz)): the dynamic model's wobble at twice the spin, free in
  /// the whole-window solves. 0.02: a slender body's few per cent (ASSUMED).
  double inertia_asymmetry_prior_sigma = 0.02;
  /// Each node's log torque offset: the torque over its interval is the model's times exp(d)
  /// (models/spin_dynamics.h), for an atmosphere or aerodynamics the model's form does not follow.
  /// Held at 0 through the growth, then free (false: held at 0 throughout), with a random walk
  /// between nodes [1/sqrt(s)] (the start of its estimate from the data, as the h process noise)
  /// and a prior sigma about 0 [-] where the torque matters (narrower where it does not).
  bool dynamic_log_torque = true;
  double dynamic_log_torque_sigma_per_sqrt_s = 0.05;
  double dynamic_log_torque_prior_sigma = 3.0;
  int max_iterations = 60;       ///< Levenberg-Marquardt iterations per solve
  double clock_prior_sigma_s = 0.001;      ///< prior sigma of the lunar clock offset [s]
  double lunar_mu_prior_sigma_deg = 0.25;  ///< prior sigma of the lunar sensor azimuth [deg]
  double induced_prior_sigma = 0.05;       ///< prior sigma of b1..b9 [-]
  double bias_rate_prior_sigma_mG_per_s = 0.05;     ///< prior sigma of c1 [mG/s]
  double bias_accel_prior_sigma_mG_per_s2 = 1e-3;   ///< prior sigma of c2 [mG/s^2]
  /// Throws InputError naming the bad option.
  void Check() const;
};

/// One estimated parameter with its 1-sigma.
struct EstimatedParameter {
  std::string name;   ///< e.g. "motion.half_cone_rad", "bias.c0_x_mG"
  double value = 0.0;
  double sigma = 0.0;  ///< NaN when not estimated or unobservable
};

/// Observability of the fitted problem.
struct Observability {
  int tangent_size = 0;     ///< free parameters (tangent space)
  int rank = 0;             ///< numerical rank of J^T J (relative threshold 1e-12)
  double condition = 0.0;   ///< largest / smallest eigenvalue of the scaled J^T J
  std::vector<std::string> weakest;  ///< the weakest directions, by their largest components
};

/// Result of a joint solve.
struct JointSolution {
  SegmentBlocks segment;               ///< the anchor piece (the longest segment)
  std::vector<SegmentBlocks> pieces;   ///< every piece in time order (the anchor among them)
  int anchor_piece = 0;                ///< index of the anchor in pieces
  std::array<double, 2> anchor_trimmed_s{0.0, 0.0};  ///< taken off the anchor's start, end [s]
  /// True when the model followed every piece and all were solved together; false when some
  /// piece misfit and the anchor and calibration were solved without the drifting pieces.
  bool pieces_consistent = true;
  /// Amplitude of the fast line the low-pass removed, per axis [mG] (0 when not modelled).
  Eigen::Vector3d lowpassed_line_amplitude_mG = Eigen::Vector3d::Zero();
  CalibrationBlocks calibration;
  std::vector<EstimatedParameter> parameters;
  Observability observability;
  AttitudeSolution attitude;           ///< at output_rate_hz over the window
  std::string hypothesis;              ///< label of the winning initial hypothesis
  int hypotheses_tried = 0;
  bool converged = false;
  std::string termination;             ///< Ceres's message
  int iterations = 0;
  double final_cost = 0.0;
  Eigen::Vector3d magnetometer_rms_v = Eigen::Vector3d::Zero();  ///< per axis, used samples [V]
  std::vector<Eigen::Vector3d> piece_magnetometer_rms_v;  ///< the same per piece [V]
  /// Per piece: its attitude covariance as reported over the model's [-]. With the dynamic
  /// model's cluster-robust covariance (JointOptions::covariance_cluster_s), the ratio of the
  /// axis variances at the interval's start; else the factor the model covariance was scaled by,
  /// the mean over axes of (piece RMS / anchor noise)^2, at least 1.
  std::vector<double> piece_covariance_inflation;
  /// The dynamic model: per interval, the process noise of h at its end join as estimated from
  /// the data (EstimateProcessNoise in estimator/joint_dynamic.cc) [rad/s/sqrt(s)]; large where the
  /// model lacks a torque. Empty for the torque-free pieces.
  std::vector<double> piece_process_noise_h;
  /// The dynamic model: per interval, its node's log torque offset [-] (the torque is the model's
  /// times exp of it) with its sigma, and the offsets' random walk at its end join as estimated
  /// from the data [1/sqrt(s)].
  std::vector<double> piece_log_torque, piece_log_torque_sigma, piece_process_noise_log_torque;
  /// The factor the photometer-derived angles' stated sigmas were scaled by, estimated from their
  /// residuals (the dynamic model; 1 otherwise) [-].
  double angle_sigma_scale = 1.0;
  /// Passes of the dynamic model's noise estimation (0: fixed process noise or torque-free).
  int noise_passes = 0;
  /// The dynamic model: empty when its growth's local solves fitted the torque model; else why
  /// that try failed (no usable solve, or a misfit), and the solution is the fallback's, with the
  /// torque model held in the local solves (estimator/joint_dynamic.h, step 3), unless the text
  /// ends "the first try kept" (the fallback failed or misfit more).
  std::string growth_fallback;
  /// The dynamic model: the torque-free anchor's magnetometer RMS per axis [V], which the dynamic
  /// solution's is compared with. fit_failed: the solution's is above 3x that on some axis (the
  /// dynamic model, after its fallback too) or leaves more than 1% of the data's spread
  /// unexplained (joint_detail::kFailedFitSignalFraction, either model), or the lunar readouts'
  /// out-of-plane RMS is above 1.5x readout_timing_sigma_s x the axial rate: the model did not
  /// follow the data, the attitude and its sigmas are not to be used (`reprocess` writes them
  /// for diagnosis and exits 1).
  Eigen::Vector3d anchor_noise_v = Eigen::Vector3d::Zero();
  bool fit_failed = false;
  double readout_rms_deg = 0.0;        ///< RMS out-of-plane angle at readouts [deg]
  double angle_rms_deg = 0.0;          ///< RMS lunar angle residual [deg]
  /// Counts of the data the fit used (the readouts and direct angles only with their use_* flags).
  size_t magnetometer_used = 0, magnetometer_rejected = 0, readouts_used = 0, angles_used = 0;
  size_t magnetometer_spikes = 0;  ///< spikes taken out of the raw magnetometer channels
  /// The dynamic model (JointOptions::dynamics): node times [s] and the torque model a0..a3
  /// (models/spin_dynamics.h); pieces then hold one osculating coning per interval (phases 0).
  bool dynamic = false;
  std::vector<double> node_times_s;
  std::array<double, kSpinAeroSize> aero{};
  double t_begin_s = 0.0, t_end_s = 0.0;
  /// The magnetometer's telemetry rate (from the median step) [Hz], and the decimation and
  /// low-pass half length used at it (JointOptions' values, or what auto gave).
  double magnetometer_rate_hz = 0.0;
  int decimation = 0, lowpass_half_taps = 0;
  double seconds_total = 0.0, seconds_solve = 0.0, seconds_covariance = 0.0;
  /// Wall time of each stage in order [s] (summary.json timing_s.stages), e.g. "preprocess",
  /// "anchor", "growth", "all_samples_solve".
  std::vector<std::pair<std::string, double>> stage_seconds;
};

/// The decimation and the low-pass half length SolveJoint uses at a telemetry rate [Hz]: the
/// option when set, else (0, auto) the lengths in time of 3 and 100 samples at 333/s.
int EffectiveDecimation(const JointOptions& options, double sample_rate_hz);
int EffectiveLowpassHalfTaps(const JointOptions& options, double sample_rate_hz);

/// Run the joint estimator on a bundle. Throws InputError (bad options, nothing to fit in the
/// window) or ComputationError (no hypothesis, no usable solve).
JointSolution SolveJoint(const FlightBundle& bundle, const JointOptions& options);

/// Write the solution folder: attitude.csv, angles.csv (lunar pitch, magnetic pitch, the
/// generated lunar sensor angle, angle of attack of the axis and of every probe), summary.json.
/// Writes into out_dir (created); each file atomically.
void WriteJointSolution(const FlightBundle& bundle, const JointSolution& solution,
                        const JointOptions& options, std::uint64_t seed, const std::string& out_dir);

/// The text a user reads after a run.
std::string JointSolutionText(const JointSolution& solution);

/// The estimated parameter of that name, or nullptr (not estimated in this solution's model).
const EstimatedParameter* FindParameter(const JointSolution& solution, const std::string& name);

}  // namespace spinaxis

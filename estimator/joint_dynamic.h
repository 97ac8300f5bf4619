// \brief Internal to the joint estimator: the dynamic stage. The whole window as nodes every
// dynamic_node_s whose motion in between is integrated under the aerodynamic restoring torque and
// pitch damping (models/spin_dynamics.h, problems/dynamic_residuals.h), each interval's torque
// scaled by exp of its node's log torque offset, grown outward from the torque-free anchor, then
// solved with the calibration in one sparse problem.
//
// Steps (SolveDynamicWindow):
//   1. nodes every dynamic_node_s over the window; those inside the anchor start on its closed form
//      (exact when kappa = 0); kappa starts at exp(0) (|v|/1 km/s)^2 at 50 km with a 7.2 km scale
//      height (ASSUMED: an order of magnitude for a sounding rocket; the data move it);
//   2. the anchor's nodes and the torque model solved with the calibration held;
//   3. outward growth, one interval at a time on each side, with at least 1e-4 rad/s/sqrt(s) of
//      h process noise: the new node is the current end integrated over the new interval (the
//      torque-free continuation where that diverges), then the last dynamic_grow_window
//      intervals and the torque model (bounded at 5 prior sigmas in every solve) are solved on
//      every dynamic_grow_stride-th sample (the rest held; all active nodes together first in
//      step 4); a solve that is unusable or leaves an implausible node (|h| >= 50 rad/s) is
//      rolled back; the log torque offsets held at 0. A try whose growth ends 20x above the
//      torque-free anchor's magnetometer RMS (or diverged), that has no usable solve, or whose
//      solution ends 3x above that RMS or leaves 1% of the data's spread, is run again with the
//      torque model held in the local solves and all active nodes solved every 5 steps
//      (JointSolution::growth_fallback says why; fit_failed if that misfits too);
//   4. everything free (nodes, torque model, calibration with its priors, clock, lunar azimuth)
//      on the growth's samples, SPARSE_NORMAL_CHOLESKY (each interval's magnetometer block as its
//      samples' normal equations: DynamicMagnetometerCost::Rows::kCompressed, in every solve
//      and, per cluster, in the covariance), from the option's process noise, the log
//      torque offsets free (with a prior about 0 where the torque matters, held where it does not:
//      that fixes the level they share with a0); the h process noise and the offsets' random walk
//      per join and the photometer angles' sigma estimated from the data by
//      variance components (until no join changes by 20%, at most 10 passes, each solved again): the process noise narrows where
//      the model describes the motion, widens where a torque is missing; then all samples; the
//      magnetometer noise re-estimated (RMS on the anchor), solved again;
//   5. covariance from J^T J (estimator/joint_data.h) and the axis sigma at each output epoch
//      through the integration from its node (finite differences in the tangent space).
#pragma once

#include "estimator/flight_config.h"
#include "estimator/joint_data.h"
#include "estimator/joint_estimator.h"
#include "models/trajectory.h"

namespace spinaxis::joint_detail {

/// The dynamic stage from a solved anchor (its closed form and the calibration). Fills *sol:
/// attitude, calibration, parameters, observability, residual statistics, pieces (one per
/// interval: the osculating coning of its node) and the dynamic fields. Throws ComputationError
/// when no solve is usable.
void SolveDynamicWindow(const FitData& data, const FlightConfig& config, const Trajectory& trajectory,
                        const JointOptions& o, const SegmentBlocks& anchor, const CalibrationBlocks& cal,
                        JointSolution* sol);

}  // namespace spinaxis::joint_detail

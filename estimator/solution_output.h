// \brief Files every method writes into a solution folder (DESIGN.md "Interfaces"): the derived
// angles table angles.csv, shared by the joint, legacy and gyro pipelines so that their solutions
// compare column for column.
#pragma once

#include <string>

#include "estimator/bundle.h"

namespace spinaxis {

/// File name of the derived angles table inside a solution folder.
inline constexpr const char* kAnglesCsvName = "angles.csv";

/// Write `path` (atomically): t, lunar_pitch_deg (axis-Moon angle), magnetic_pitch_deg (axis-field
/// angle), lunar_sensor_angle_deg (90 - lunar pitch), aoa_axis_deg (axis-velocity angle) and
/// aoa_<probe>_deg for every probe of the config, at every row of `attitude`. The environment is
/// the bundle's (its trajectory.csv when present, else the config's trajectory). Throws InputError
/// when the file cannot be written or a time lies outside the trajectory.
void WriteSolutionAngles(const FlightBundle& bundle, const AttitudeSolution& attitude,
                         const std::string& path);

}  // namespace spinaxis

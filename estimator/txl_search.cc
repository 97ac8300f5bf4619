// \brief Section 3.5's TxL search (see txl_search.h).
#include "estimator/txl_search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "models/errors.h"

namespace spinaxis {
namespace {

bool Increasing(const std::vector<double>& v) {
  for (size_t i = 1; i < v.size(); ++i)
    if (!(v[i] > v[i - 1])) return false;
  return true;
}

// Measured axial maximum nearest t [s] (the list is non-empty).
double NearestMaximum(const std::vector<double>& maxima, double t) {
  auto it = std::lower_bound(maxima.begin(), maxima.end(), t);
  if (it == maxima.end()) return maxima.back();
  if (it == maxima.begin()) return *it;
  return (t - *(it - 1) < *it - t) ? *(it - 1) : *it;
}

}  // namespace

void TxlProblem::Check() const {
  auto fail = [](const std::string& what) { throw InputError("TxL search: " + what); };
  if (!field_N || !moon_N) fail("the field and Moon functions are required");
  if (readouts.empty()) fail("no lunar readout times");
  if (lunar_angles.empty()) fail("no photometer lunar angles (lunar_angles.csv) to search around");
  if (pitch_t_s.size() != measured_pitch_rad.size() || pitch_t_s.empty())
    fail("the comparison series is empty or its lengths differ");
  if (axial_maxima_t_s.empty()) fail("no measured axial maximum (needed for the phase chi)");
  if (!(omega0_rad_s != 0.0) || !std::isfinite(omega0_rad_s)) fail("omega_0 must be nonzero");
  if (!(alpha_rad > 0.0 && alpha_rad <= kPi / 2)) fail("alpha must be in (0, 90] deg");
  if (!(beta_H_rad >= 0.0 && beta_H_rad <= kPi)) fail("beta_H must be in [0, 180] deg");
  std::vector<double> t;
  for (const TxlReadout& r : readouts) t.push_back(r.t_s);
  if (!Increasing(t)) fail("readout times are not increasing");
  if (!Increasing(axial_maxima_t_s)) fail("axial maxima are not increasing");
}

void TxlOptions::Check() const {
  auto fail = [](const std::string& what) { throw InputError("TxL options: " + what); };
  if (!(time_half_width_s > 0.0)) fail("the time half width T must be > 0 s");
  if (!(angle_half_width_rad >= 0.0 && angle_half_width_rad < kPi / 4))
    fail("the angle half width L must be in [0, 45) deg");
  if (!(angle_step_rad > 0.0)) fail("the angle step must be > 0 deg");
  if (angle_half_width_rad / angle_step_rad > 1000.0) fail("the angle step is too small (> 2001 angles)");
  if (!(max_phase_lag_rad > 0.0)) fail("max_phase_lag must be > 0");
  if (!(lunar_tolerance_rad > 0.0)) fail("lunar_tolerance must be > 0");
  if (!(pitch_tie_rad >= 0.0)) fail("pitch_tie must be >= 0");
  if (!(min_lunar_fraction >= 0.0 && min_lunar_fraction <= 1.0))
    fail("min_lunar_fraction must be in [0, 1]");
}

TxlResult TxlSearch(const TxlProblem& p, const TxlOptions& o) {
  p.Check();
  o.Check();
  TxlResult result;

  // Unit field along the comparison series and at the checks' times.
  std::vector<Eigen::Vector3d> h_pitch(p.pitch_t_s.size());
  for (size_t i = 0; i < p.pitch_t_s.size(); ++i) h_pitch[i] = p.field_N(p.pitch_t_s[i]).normalized();
  std::vector<Eigen::Vector3d> h_max(p.axial_maxima_t_s.size());
  for (size_t i = 0; i < h_max.size(); ++i) h_max[i] = p.field_N(p.axial_maxima_t_s[i]).normalized();
  std::vector<Eigen::Vector3d> m_lunar(p.lunar_angles.size());
  for (size_t i = 0; i < m_lunar.size(); ++i) m_lunar[i] = p.moon_N(p.lunar_angles[i].t_s).normalized();

  const int n_half = static_cast<int>(std::floor(o.angle_half_width_rad / o.angle_step_rad + 1e-9));
  constexpr int kLunarTimes = 11;  // times tried within +-T for the lunar check

  for (const TxlLunarAngle& ph : p.lunar_angles) {
    bool any = false;
    for (const TxlReadout& r : p.readouts) {
      if (std::abs(r.t_s - ph.t_s) > o.time_half_width_s) continue;
      any = true;
      const Eigen::Vector3d field = p.field_N(r.t_s);
      const Eigen::Vector3d moon = p.moon_N(r.t_s);
      for (int j = -n_half; j <= n_half; ++j) {
        TxlCandidate c;
        c.t_photometer_s = ph.t_s;
        c.l_pk_rad = ph.angle_rad;
        c.t_readout_s = r.t_s;
        c.lunar_angle_rad = ph.angle_rad + j * o.angle_step_rad;
        try {
          const legacy::MoonInSensorPlane mp = legacy::MoonFromLunarSensorAngle(c.lunar_angle_rad);
          legacy::LunarReadoutReadings rd;
          rd.h_x = std::clamp(r.h_x, -1.0, 1.0);
          rd.m_x = mp.m_x;
          rd.m_u = mp.m_u;
          rd.h_u = r.h_u;
          const legacy::ReadoutAxisSolution axis = legacy::AxisAtLunarReadout(field, moon, rd);
          c.axis = axis.ForMeasuredHw(r.h_w).axis;
          const legacy::PrecessionAxisSolution prec =
              legacy::PrecessionAxis(field, c.axis, p.alpha_rad, p.beta_H_rad);
          // At an axial extremum the slope is 0 and both roots coincide: either will do.
          const double slope = r.axial_slope_per_s != 0.0 ? r.axial_slope_per_s : 1e-12;
          c.model.precession_axis = prec.ForAxialSlope(slope, p.omega0_rad_s).axis;
          c.model.alpha_rad = p.alpha_rad;
          c.model.omega0_rad_s = p.omega0_rad_s;
          const double t0 = NearestMaximum(p.axial_maxima_t_s, r.t_s);
          c.model.chi_rad = legacy::PhaseChiFromAxialMaximum(p.field_N(t0), c.model.precession_axis,
                                                             p.omega0_rad_s, t0);
          c.geometry_ok = true;
        } catch (const std::exception& e) {
          c.failure = std::string("geometry: ") + e.what();
          ++result.n_geometry_failures;
          result.candidates.push_back(c);
          continue;
        }
        // Magnetic pitch RMS (section 1.3.3.1).
        double s2 = 0.0;
        for (size_t i = 0; i < p.pitch_t_s.size(); ++i) {
          const double g = std::acos(std::clamp(
              legacy::SimulatedMagneticCosine(c.model, h_pitch[i], p.pitch_t_s[i]), -1.0, 1.0));
          s2 += (g - p.measured_pitch_rad[i]) * (g - p.measured_pitch_rad[i]);
        }
        c.pitch_rms_rad = std::sqrt(s2 / p.pitch_t_s.size());
        // Check 2: section 1.4's phase shift of each measured axial maximum against the
        // generated one next to it, evaluated with the field at that maximum.
        const legacy::PrecessionFrame f = legacy::MakePrecessionFrame(c.model.precession_axis);
        double lag_sum = 0.0;
        for (size_t i = 0; i < h_max.size(); ++i) {
          const double psi_max = std::atan2(h_max[i].dot(f.e_phi_N), h_max[i].dot(f.e_theta_N));
          lag_sum += std::abs(
              WrapPi(c.model.omega0_rad_s * p.axial_maxima_t_s[i] + c.model.chi_rad - psi_max));
        }
        c.mean_abs_lag_rad = lag_sum / h_max.size();
        // Check 3: the lunar criteria at every photometer time.
        size_t ok = 0;
        double miss2 = 0.0, nominal2 = 0.0;
        for (size_t k = 0; k < p.lunar_angles.size(); ++k) {
          double best = INFINITY;
          for (int q = 0; q < kLunarTimes; ++q) {
            const double tau = p.lunar_angles[k].t_s +
                               o.time_half_width_s * (2.0 * q / (kLunarTimes - 1) - 1.0);
            const double pitch = std::acos(
                std::clamp(legacy::SimulatedLunarCosine(c.model, m_lunar[k], tau), -1.0, 1.0));
            best = std::min(best, std::abs(kPi / 2 - pitch - p.lunar_angles[k].angle_rad));
          }
          const double nominal = kPi / 2 - std::acos(std::clamp(
              legacy::SimulatedLunarCosine(c.model, m_lunar[k], p.lunar_angles[k].t_s), -1.0, 1.0));
          nominal2 += std::pow(nominal - p.lunar_angles[k].angle_rad, 2);
          if (best <= o.lunar_tolerance_rad) ++ok;
          miss2 += best * best;
        }
        c.lunar_fraction = static_cast<double>(ok) / p.lunar_angles.size();
        c.lunar_rms_rad = std::sqrt(miss2 / p.lunar_angles.size());
        c.lunar_rms_nominal_rad = std::sqrt(nominal2 / p.lunar_angles.size());
        const bool phase_ok = c.mean_abs_lag_rad <= o.max_phase_lag_rad;
        const bool lunar_ok = c.lunar_fraction >= o.min_lunar_fraction;
        c.passes = phase_ok && lunar_ok;
        if (!phase_ok) c.failure = "phase";
        if (!lunar_ok) c.failure += c.failure.empty() ? "lunar" : "+lunar";
        result.candidates.push_back(c);
      }
    }
    if (any) ++result.n_photometer_times;
  }
  if (result.candidates.empty()) {
    throw ComputationError("TxL search: no lunar readout lies within +-" +
                           std::to_string(o.time_half_width_s) +
                           " s of any photometer time: no pair to try");
  }
  if (result.n_geometry_failures == result.candidates.size()) {
    throw ComputationError("TxL search: none of the " + std::to_string(result.candidates.size()) +
                           " pairs has a solution of Eqs. 3.1-8/9 and 3.2 (first failure: " +
                           result.candidates.front().failure + ")");
  }
  std::stable_sort(result.candidates.begin(), result.candidates.end(),
                   [](const TxlCandidate& a, const TxlCandidate& b) {
                     if (a.geometry_ok != b.geometry_ok) return a.geometry_ok;
                     return a.pitch_rms_rad < b.pitch_rms_rad;
                   });
  result.chosen_index = 0;  // least RMS overall (geometry_ok sorts first)
  for (size_t i = 0; i < result.candidates.size(); ++i) {
    if (result.candidates[i].passes) {
      ++result.n_passing;
      if (result.n_passing == 1) result.chosen_index = i;
    }
  }
  {  // Ties in pitch RMS (the cone's azimuth about H is invisible to it): least lunar RMS.
    const TxlCandidate& first = result.candidates[result.chosen_index];
    const bool need_pass = result.n_passing > 0;
    for (size_t i = 0; i < result.candidates.size(); ++i) {
      const TxlCandidate& c = result.candidates[i];
      if (!c.geometry_ok || (need_pass && !c.passes)) continue;
      if (c.pitch_rms_rad > first.pitch_rms_rad + o.pitch_tie_rad) break;  // sorted by RMS
      if (c.lunar_rms_nominal_rad < result.candidates[result.chosen_index].lunar_rms_nominal_rad)
        result.chosen_index = i;
    }
  }
  result.all_checks_passed = result.n_passing > 0;
  result.candidates[result.chosen_index].chosen = true;
  return result;
}

std::string TxlTable(const TxlResult& r, size_t top_n) {
  std::ostringstream out;
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "TxL search (section 3.5): %zu pairs around %zu photometer times, %zu pass every "
                "check, %zu without a geometric solution%s\n",
                r.candidates.size(), r.n_photometer_times, r.n_passing, r.n_geometry_failures,
                r.all_checks_passed ? "" : "; NONE passes: least RMS taken");
  out << buf;
  out << "    t_ph[s]  L_pk  t_k[s]      L  axis_el  axis_az   prec_el  prec_az  pitchRMS  "
         "|lag|  lunar  lunRMS  verdict\n";
  auto row = [&](const TxlCandidate& c) {
    if (!c.geometry_ok) {
      std::snprintf(buf, sizeof buf, "  %c %8.3f %5.1f %8.3f %5.1f  %s\n", c.chosen ? '*' : ' ',
                    c.t_photometer_s, RadToDeg(c.l_pk_rad), c.t_readout_s,
                    RadToDeg(c.lunar_angle_rad), c.failure.c_str());
    } else {
      std::snprintf(buf, sizeof buf,
                    "  %c %8.3f %5.1f %8.3f %5.1f %8.2f %8.2f  %8.2f %8.2f  %8.3f %6.1f  %5.2f  %6.2f  %s\n",
                    c.chosen ? '*' : ' ', c.t_photometer_s, RadToDeg(c.l_pk_rad), c.t_readout_s,
                    RadToDeg(c.lunar_angle_rad), RadToDeg(c.axis.el_rad), RadToDeg(c.axis.az_rad),
                    RadToDeg(c.model.precession_axis.el_rad),
                    RadToDeg(c.model.precession_axis.az_rad), RadToDeg(c.pitch_rms_rad),
                    RadToDeg(c.mean_abs_lag_rad), c.lunar_fraction, RadToDeg(c.lunar_rms_nominal_rad),
                    c.passes ? "ok" : c.failure.c_str());
    }
    out << buf;
  };
  const size_t n = std::min(top_n, r.candidates.size());
  for (size_t i = 0; i < n; ++i) row(r.candidates[i]);
  if (r.chosen_index >= n && !r.candidates.empty()) {
    out << "  ...\n";
    row(r.candidates[r.chosen_index]);
  }
  return out.str();
}

}  // namespace spinaxis

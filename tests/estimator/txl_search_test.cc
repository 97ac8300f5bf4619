// \brief Tests of section 3.5's TxL search on a synthetic cone whose right pair is known.
#include "estimator/txl_search.h"

#include <algorithm>
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "models/errors.h"

namespace spinaxis {
namespace {

using legacy::LegacyConeModel;

double AngleBetweenForTest(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
}

// A constant cone, a constant field and Moon; readouts every 0.175 s with readings consistent
// with the geometry (U = the Moon's direction perpendicular to the axis, so the Moon lies in the
// X-U half plane); photometer times whose L grid holds the true angle of exactly one readout.
struct SyntheticCone {
  LegacyConeModel truth;
  Eigen::Vector3d field_N, moon_N;
  TxlProblem problem;
  double right_t_s = 0.0, right_angle_rad = 0.0;
  size_t pairs_expected = 0;

  /// l_pk_offset_rad: L_pk minus the true angle at the first photometer time.
  explicit SyntheticCone(double l_pk_offset_rad = 0.0) {
    truth.precession_axis = {DegToRad(70.0), DegToRad(106.0)};
    truth.alpha_rad = DegToRad(26.0);
    truth.omega0_rad_s = DegToRad(41.5);
    truth.chi_rad = DegToRad(30.0);
    field_N = 500.0 * UnitNFromElAz(DegToRad(-60.0), DegToRad(11.6));
    moon_N = UnitNFromElAz(DegToRad(7.0), DegToRad(252.0));
    const Eigen::Vector3d H = field_N.normalized();
    const legacy::PrecessionFrame f = legacy::MakePrecessionFrame(truth.precession_axis);
    problem.field_N = [this](double) { return field_N; };
    problem.moon_N = [this](double) { return moon_N; };
    problem.alpha_rad = truth.alpha_rad;
    problem.beta_H_rad = std::acos(H.dot(f.e_r_N));
    problem.omega0_rad_s = truth.omega0_rad_s;
    for (const legacy::CriticalValue& c : legacy::CriticalValues(truth, H, 0.0, 60.0))
      if (c.is_maximum) problem.axial_maxima_t_s.push_back(c.t_s);
    for (double t = 0.0; t <= 60.0; t += 0.25) {
      problem.pitch_t_s.push_back(t);
      problem.measured_pitch_rad.push_back(std::acos(legacy::SimulatedMagneticCosine(truth, H, t)));
    }
    for (double t = 10.03; t < 50.0; t += 0.175) {
      const Eigen::Vector3d X = legacy::GeneratedAxisN(truth, t);
      const Eigen::Vector3d U = (moon_N - moon_N.dot(X) * X).normalized();
      const Eigen::Vector3d W = CrossN<double>(X, U);
      TxlReadout r;
      r.t_s = t;
      r.h_x = H.dot(X);
      r.h_u = H.dot(U);
      r.h_w = H.dot(W);
      const double dt = 1e-4;
      r.axial_slope_per_s = (H.dot(legacy::GeneratedAxisN(truth, t + dt)) -
                             H.dot(legacy::GeneratedAxisN(truth, t - dt))) / (2 * dt);
      problem.readouts.push_back(r);
    }
    // Photometer times at readouts; the L grid (L_pk - 4 .. L_pk + 4 deg, 1 deg) holds the true
    // angle (L_pk + offset) while the other readouts in T have non-integer offsets.
    const TxlReadout& right = problem.readouts[57];
    right_t_s = right.t_s;
    right_angle_rad = std::asin(moon_N.dot(legacy::GeneratedAxisN(truth, right_t_s)));
    problem.lunar_angles.push_back({right_t_s, right_angle_rad + l_pk_offset_rad});
    // The magnetic pitch cannot see where the cone lies about H (txl_search.h): the lunar
    // criteria at other photometer times, with their true angles, decide.
    for (size_t k : {20u, 95u, 140u, 180u, 215u}) {
      const double t = problem.readouts[k].t_s;
      problem.lunar_angles.push_back({t, std::asin(moon_N.dot(legacy::GeneratedAxisN(truth, t)))});
    }
    for (const TxlLunarAngle& ph : problem.lunar_angles)
      for (const TxlReadout& r : problem.readouts)
        if (std::abs(r.t_s - ph.t_s) <= 0.5) pairs_expected += 9;
  }
  // A pair whose angle is the true one at its readout time (it generates the true cone).
  bool IsRightPair(const TxlCandidate& c) const {
    return std::abs(c.lunar_angle_rad - std::asin(moon_N.dot(legacy::GeneratedAxisN(truth, c.t_readout_s)))) < 1e-9;
  }
};

TEST(TxlSearch, ChoosesTheRightPairOnASyntheticCone) {
  SyntheticCone s;
  const TxlResult r = TxlSearch(s.problem, TxlOptions{});
  ASSERT_EQ(r.candidates.size(), s.pairs_expected);
  const TxlCandidate& c = r.chosen();
  EXPECT_TRUE(c.chosen);
  EXPECT_TRUE(s.IsRightPair(c)) << "chose readout " << c.t_readout_s << " s, L " << RadToDeg(c.lunar_angle_rad);
  EXPECT_LT(c.pitch_rms_rad, 1e-6);
  EXPECT_LT(c.lunar_rms_nominal_rad, 1e-6);
  EXPECT_TRUE(r.all_checks_passed);
  // The generated cone is the true one.
  EXPECT_NEAR(c.model.precession_axis.el_rad, s.truth.precession_axis.el_rad, 1e-6);
  EXPECT_NEAR(WrapPi(c.model.precession_axis.az_rad - s.truth.precession_axis.az_rad), 0.0, 1e-6);
  for (double t : {12.0, 31.0, 47.0}) {
    EXPECT_LT((legacy::GeneratedAxisN(c.model, t) - legacy::GeneratedAxisN(s.truth, t)).norm(), 1e-5);
  }
  // Sorted by RMS; wrong pairs are measurably worse.
  for (size_t i = 1; i < r.candidates.size(); ++i) {
    if (r.candidates[i].geometry_ok) {
      EXPECT_GE(r.candidates[i].pitch_rms_rad, r.candidates[i - 1].pitch_rms_rad);
    }
  }
  // Pairs whose angle is 1 deg off the truth fail or rank below on the lunar criteria.
  size_t wrong_better = 0;
  for (const TxlCandidate& w : r.candidates)
    if (w.geometry_ok && !s.IsRightPair(w) && w.passes && w.lunar_rms_nominal_rad < c.lunar_rms_nominal_rad) ++wrong_better;
  EXPECT_EQ(wrong_better, 0u);
  EXPECT_LT(r.n_passing, r.candidates.size());
}

TEST(TxlSearch, TableHasEveryPairAndMarksTheChosenOne) {
  SyntheticCone s;
  const TxlResult r = TxlSearch(s.problem, TxlOptions{});
  const std::string all = TxlTable(r, r.candidates.size());
  size_t lines = 0, marks = 0;
  for (char ch : all) lines += ch == '\n';
  for (size_t p = all.find("  * "); p != std::string::npos; p = all.find("  * ", p + 1)) ++marks;
  EXPECT_EQ(lines, r.candidates.size() + 2);  // summary line + column header + one per pair
  EXPECT_EQ(marks, 1u);
  const std::string head = TxlTable(r, 3);
  lines = 0;
  for (char ch : head) lines += ch == '\n';
  EXPECT_EQ(lines, r.chosen_index < 3 ? 5u : 7u);  // "..." and the chosen row when below
}

TEST(TxlSearch, FindsTheTrueAngleOffTheCentreOfL) {
  SyntheticCone s(DegToRad(-2.0));  // the truth is L_pk + 2 deg at the first photometer time
  const TxlResult r = TxlSearch(s.problem, TxlOptions{});
  const TxlCandidate& c = r.chosen();
  EXPECT_LT(c.pitch_rms_rad, DegToRad(0.1));
  for (double t : {12.0, 31.0, 47.0}) {
    EXPECT_LT(AngleBetweenForTest(legacy::GeneratedAxisN(c.model, t), legacy::GeneratedAxisN(s.truth, t)),
              DegToRad(0.5));
  }
  // The true pair is among the candidates, with an exact pitch.
  bool found = false;
  for (const TxlCandidate& w : r.candidates)
    found = found || (s.IsRightPair(w) && std::abs(w.t_readout_s - s.right_t_s) < 1e-12 && w.pitch_rms_rad < 1e-6);
  EXPECT_TRUE(found);
}

TEST(TxlSearch, AngleStepControlsTheSetL) {
  SyntheticCone s(DegToRad(-2.0));
  TxlOptions o;
  o.angle_step_rad = DegToRad(2.0);  // L_pk +- 4 deg in 2 deg steps: 5 angles
  const TxlResult r = TxlSearch(s.problem, o);
  EXPECT_EQ(r.candidates.size(), s.pairs_expected / 9 * 5);
  // The true angle (L_pk + 2 deg) is still on the grid.
  bool found = false;
  for (const TxlCandidate& w : r.candidates)
    found = found || (std::abs(w.t_readout_s - s.right_t_s) < 1e-12 && std::abs(w.lunar_angle_rad - s.right_angle_rad) < 1e-9);
  EXPECT_TRUE(found);
}

TEST(TxlSearch, RejectsBadOptionsAndEmptyProblems) {
  SyntheticCone s;
  TxlOptions o;
  o.angle_step_rad = 0.0;
  EXPECT_THROW(TxlSearch(s.problem, o), InputError);
  TxlProblem p = s.problem;
  p.lunar_angles.clear();
  EXPECT_THROW(TxlSearch(p, TxlOptions{}), InputError);
  p = s.problem;
  p.lunar_angles = {{500.0, 0.1}};  // no readout within +-0.5 s
  EXPECT_THROW(TxlSearch(p, TxlOptions{}), ComputationError);
}

}  // namespace
}  // namespace spinaxis

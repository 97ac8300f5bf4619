// LSQMAG (report section 2.5): recovery of known gains and offsets on a synthetic rotating field,
// the O(1) power-sum normal equations against the sample-by-sample sums, the vanishing
// determinant, and the refinement beside the grid search.
#include "estimator/lsqmag.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

const Eigen::Vector3d kTrueGain(1.03, 0.98, 1.01);  // sqrt(A_i)
const Eigen::Vector3d kTrueAlpha(12.0, -8.0, 5.0);  // [mG]

struct Synthetic {
  std::vector<double> x, y, z, h;  // measured [mG], theoretical |H| [mG]
};

// A field of slowly decreasing magnitude whose direction cones (axial angle 30..110 deg, so that X
// changes sign: with X of one sign only, alpha_1 and A_1 are nearly interchangeable) and spins
// in the body; the measurements are (H_i / sqrt(A_i)) - alpha_i + noise, so that
// sqrt(A_i) (X_i + alpha_i) = H_i exactly without noise.
Synthetic MakeSynthetic(size_t n, double noise_mG, unsigned seed = 3) {
  Synthetic s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, noise_mG);
  for (size_t k = 0; k < n; ++k) {
    const double t = 0.05 * static_cast<double>(k);
    const double mag = 512.0 - 0.08 * t;
    const double beta = DegToRad(70.0 + 40.0 * std::sin(2.0 * kPi * t / 17.0));
    const double phase = 2.0 * kPi * t / 0.175 + 0.3 * std::sin(t);
    const Eigen::Vector3d h_B(mag * std::cos(beta), mag * std::sin(beta) * std::cos(phase),
                              mag * std::sin(beta) * std::sin(phase));
    s.h.push_back(mag);
    s.x.push_back(h_B(0) / kTrueGain(0) - kTrueAlpha(0) + noise(rng));
    s.y.push_back(h_B(1) / kTrueGain(1) - kTrueAlpha(1) + noise(rng));
    s.z.push_back(h_B(2) / kTrueGain(2) - kTrueAlpha(2) + noise(rng));
  }
  return s;
}

LsqmagGrid GridAround(const Eigen::Vector3d& centre, double half_width, double step,
                      double shift = 0.0) {
  LsqmagGrid g;
  g.alpha_min_mG = (centre.array() - half_width + shift).matrix();
  g.alpha_max_mG = (centre.array() + half_width + shift).matrix();
  g.alpha_step_mG = Eigen::Vector3d::Constant(step);
  return g;
}

TEST(Lsqmag, GridSearchRecoversKnownGainsAndOffsets) {
  const Synthetic s = MakeSynthetic(6000, 1.0);
  LsqmagOptions o;
  o.grid = GridAround(kTrueAlpha, 12.0, 1.0);  // 25^3 = 15625 trials
  const auto t0 = std::chrono::steady_clock::now();
  const LsqmagResult r = LsqmagGridSearch(s.x, s.y, s.z, s.h, o);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.n_trials, 15625u);
  EXPECT_EQ(r.n_singular, 0u);
  EXPECT_FALSE(r.optimum_on_grid_edge);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.correction.offset_mG(i), kTrueAlpha(i), 1e-9) << i;  // the grid point of truth
    EXPECT_NEAR(r.correction.sqrt_gain(i), kTrueGain(i), 1e-3) << i;
  }
  EXPECT_NEAR(r.A(0), r.correction.sqrt_gain(0) * r.correction.sqrt_gain(0), 1e-15);
  EXPECT_GT(r.rms_mG, 0.8);  // about the 1 mG noise
  EXPECT_LT(r.rms_mG, 1.2);
  std::printf(
      "[lsqmag] 15625 trials x 6000 samples (fast): %.1f ms, rms %.3f mG, sqrt(A) = %.5f "
      "%.5f %.5f\n",
      ms, r.rms_mG, r.correction.sqrt_gain(0), r.correction.sqrt_gain(1),
      r.correction.sqrt_gain(2));
}

TEST(Lsqmag, PowerSumsEqualTheDirectSums) {
  const Synthetic s = MakeSynthetic(3000, 1.0);
  const LsqmagPowerSums sums(s.x, s.y, s.z, s.h);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> a(-40.0, 40.0);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d alpha(a(rng), a(rng), a(rng));
    const LsqmagNormalEquations fast = sums.At(alpha);
    const LsqmagNormalEquations naive = LsqmagNormalEquationsDirect(s.x, s.y, s.z, s.h, alpha);
    EXPECT_EQ(fast.n, naive.n);
    EXPECT_LT((fast.N - naive.N).cwiseAbs().maxCoeff(), 1e-11 * naive.N.cwiseAbs().maxCoeff());
    EXPECT_LT((fast.r - naive.r).cwiseAbs().maxCoeff(), 1e-11 * naive.r.cwiseAbs().maxCoeff());
    EXPECT_DOUBLE_EQ(fast.sum_h4, naive.sum_h4);
    const LsqmagSolution sf = SolveLsqmagNormalEquations(fast);
    const LsqmagSolution sn = SolveLsqmagNormalEquations(naive);
    ASSERT_FALSE(sf.singular);
    EXPECT_LT((sf.A - sn.A).norm(), 1e-9);
    // The objective I from the power sums, against the sample-by-sample residuals.
    double direct_i = 0.0;
    for (size_t k = 0; k < s.x.size(); ++k) {
      const double ux = s.x[k] + alpha(0), uy = s.y[k] + alpha(1), uz = s.z[k] + alpha(2);
      const double e =
          s.h[k] * s.h[k] - (sn.A(0) * ux * ux + sn.A(1) * uy * uy + sn.A(2) * uz * uz);
      direct_i += e * e;
    }
    EXPECT_NEAR(fast.Objective(sf.A), direct_i, 1e-7 * direct_i);
    // The linearised RMS against the exact one.
    const double exact = LsqmagRms(s.x, s.y, s.z, s.h, alpha, sf.A);
    // (second order: relative error about (H - M) / (2 H), i.e. the RMS over 2 |H|)
    EXPECT_NEAR(sums.LinearisedRms(alpha, sf.A), exact, (0.002 + exact / 500.0) * exact) << trial;
  }
}

TEST(Lsqmag, FastScoringPicksTheSameOptimumAsExactScoring) {
  const Synthetic s = MakeSynthetic(2000, 2.0, 9);
  LsqmagOptions o;
  o.grid = GridAround(kTrueAlpha, 3.0, 1.0, 0.4);  // 7^3 trials, truth between grid points
  o.keep_trials = true;
  o.scoring = LsqmagScoring::kExact;
  const LsqmagResult exact = LsqmagGridSearch(s.x, s.y, s.z, s.h, o);
  o.scoring = LsqmagScoring::kFast;
  const LsqmagResult fast = LsqmagGridSearch(s.x, s.y, s.z, s.h, o);
  EXPECT_LT((fast.correction.offset_mG - exact.correction.offset_mG).norm(), 1e-12);
  EXPECT_NEAR(fast.rms_mG, exact.rms_mG, 1e-9);
  ASSERT_EQ(exact.trials.size(), 343u);
  ASSERT_EQ(fast.trials.size(), 343u);
  for (const LsqmagTrial& t : exact.trials) EXPECT_GE(t.rms_mG, exact.rms_mG);
  // The table is in grid order, axis 0 fastest.
  EXPECT_NEAR(exact.trials[1].alpha_mG(0) - exact.trials[0].alpha_mG(0), 1.0, 1e-12);
  EXPECT_NEAR(exact.trials[7].alpha_mG(1) - exact.trials[0].alpha_mG(1), 1.0, 1e-12);
  EXPECT_NEAR(exact.trials[49].alpha_mG(2) - exact.trials[0].alpha_mG(2), 1.0, 1e-12);
}

TEST(Lsqmag, RefinementFromACoarseGridReachesTheTruth) {
  const Synthetic s = MakeSynthetic(6000, 1.0);
  LsqmagOptions o;
  o.grid = GridAround(kTrueAlpha, 10.0, 2.0, 0.7);  // truth 0.7 mG off every grid line
  const LsqmagResult grid = LsqmagGridSearch(s.x, s.y, s.z, s.h, o);
  const LsqmagResult fine =
      LsqmagRefine(s.x, s.y, s.z, s.h, grid.correction.offset_mG, RefineOptionsFromGrid(o.grid));
  EXPECT_LE(fine.rms_mG, grid.rms_mG);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(fine.correction.offset_mG(i), kTrueAlpha(i), 0.2) << i;
    EXPECT_NEAR(fine.correction.sqrt_gain(i), kTrueGain(i), 1e-3) << i;
  }
  std::printf(
      "[lsqmag] grid rms %.4f mG at alpha (%.2f %.2f %.2f); refined rms %.4f mG at "
      "(%.3f %.3f %.3f) in %zu evaluations\n",
      grid.rms_mG, grid.correction.offset_mG(0), grid.correction.offset_mG(1),
      grid.correction.offset_mG(2), fine.rms_mG, fine.correction.offset_mG(0),
      fine.correction.offset_mG(1), fine.correction.offset_mG(2), fine.n_trials);
  // A fixed axis stays fixed.
  LsqmagRefineOptions ro = RefineOptionsFromGrid(o.grid);
  ro.initial_step_mG(2) = 0.0;
  const LsqmagResult fixed = LsqmagRefine(s.x, s.y, s.z, s.h, Eigen::Vector3d(10.0, -6.0, 3.0), ro);
  EXPECT_EQ(fixed.correction.offset_mG(2), 3.0);
}

TEST(Lsqmag, VanishingDeterminantIsDetected) {
  Synthetic s = MakeSynthetic(500, 1.0);
  std::fill(s.z.begin(), s.z.end(), 0.0);  // a dead Z channel
  LsqmagNormalEquations eq =
      LsqmagNormalEquationsDirect(s.x, s.y, s.z, s.h, Eigen::Vector3d(12, -8, 0));
  const LsqmagSolution sol = SolveLsqmagNormalEquations(eq);
  EXPECT_TRUE(sol.singular);
  EXPECT_TRUE(std::isnan(sol.A(0)));
  // Every trial singular: the search says so.
  LsqmagOptions o;
  o.grid = GridAround(kTrueAlpha, 2.0, 1.0);
  o.grid.alpha_min_mG(2) = o.grid.alpha_max_mG(2) = 0.0;
  try {
    LsqmagGridSearch(s.x, s.y, s.z, s.h, o);
    FAIL() << "expected ComputationError";
  } catch (const ComputationError& e) {
    EXPECT_NE(std::string(e.what()).find("vanishing determinant"), std::string::npos) << e.what();
  }
  // The test is specific: with alpha_3 = 1 the dead channel's column u_3^2 = 1 is constant but
  // independent of the others, and the determinant is clearly non-zero.
  const LsqmagSolution shifted = SolveLsqmagNormalEquations(
      LsqmagNormalEquationsDirect(s.x, s.y, s.z, s.h, Eigen::Vector3d(12, -8, 1)));
  EXPECT_FALSE(shifted.singular);
  EXPECT_GT(shifted.scaled_determinant, 1e-6);
  EXPECT_EQ(sol.scaled_determinant, 0.0);
  // A nearly collinear pair of columns: a scaled determinant far below 1.
  Synthetic c = MakeSynthetic(500, 0.0);
  c.z = c.y;
  const LsqmagSolution near = SolveLsqmagNormalEquations(
      LsqmagNormalEquationsDirect(c.x, c.y, c.z, c.h, Eigen::Vector3d(1, 2, 2)));
  EXPECT_TRUE(near.singular);
}

TEST(Lsqmag, InputAndOptionErrors) {
  const Synthetic s = MakeSynthetic(100, 1.0);
  LsqmagOptions o;
  o.grid = GridAround(kTrueAlpha, 1.0, 1.0);
  o.grid.alpha_max_mG(0) = o.grid.alpha_min_mG(0) - 1.0;
  EXPECT_THROW(LsqmagGridSearch(s.x, s.y, s.z, s.h, o), InputError);
  o.grid = GridAround(kTrueAlpha, 1.0, 0.0);
  EXPECT_THROW(LsqmagGridSearch(s.x, s.y, s.z, s.h, o), InputError);
  o.grid = GridAround(kTrueAlpha, 1.0, 1.0);
  std::vector<double> h = s.h;
  h[3] = 0.0;
  EXPECT_THROW(LsqmagGridSearch(s.x, s.y, s.z, h, o), InputError);
  std::vector<double> shorter = s.x;
  shorter.pop_back();
  EXPECT_THROW(LsqmagPowerSums(shorter, s.y, s.z, s.h), InputError);
  EXPECT_EQ(o.grid.Count(), 27u);
}

TEST(Lsqmag, CorrectionApply) {
  const LsqmagCorrection c{Eigen::Vector3d(1.03, 0.98, 1.01), Eigen::Vector3d(12.0, -8.0, 5.0)};
  const std::vector<double> y = c.Apply(1, {0.0, 8.0, 108.0});
  EXPECT_NEAR(y[0], -7.84, 1e-12);
  EXPECT_NEAR(y[1], 0.0, 1e-12);
  EXPECT_NEAR(y[2], 98.0, 1e-12);
  EXPECT_THROW(c.Apply(3, {1.0}), InputError);
}

}  // namespace
}  // namespace spinaxis

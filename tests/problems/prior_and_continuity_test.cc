// \brief Tests of the prior residuals (problems/prior_residuals.h) and the attitude continuity residual
// (problems/continuity_residual.h): zero at truth, closed-form values, NaN prefill, finite Jets at the
// singular points (identity rotation, the prior's mean), gradient checks, double == Jet, bad input.
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <ceres/gradient_checker.h>
#include <ceres/jet.h>
#include <ceres/sphere_manifold.h>
#include <gtest/gtest.h>

#include "models/coning.h"
#include "problems/continuity_residual.h"
#include "problems/prior_residuals.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Evaluate any cost function at `params` with NaN-prefilled residuals and Jacobians; asserts finiteness.
struct Evaluation {
  Eigen::VectorXd r;
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J;
};
Evaluation Evaluate(const ceres::CostFunction& cost, const std::vector<double*>& params) {
  Evaluation e;
  e.r = Eigen::VectorXd::Constant(cost.num_residuals(), kNaN);
  std::vector<double*> jac;
  for (int size : cost.parameter_block_sizes()) {
    e.J.emplace_back(cost.num_residuals(), size);
    e.J.back().setConstant(kNaN);
  }
  for (auto& j : e.J) jac.push_back(j.data());
  EXPECT_TRUE(cost.Evaluate(params.data(), e.r.data(), jac.data()));
  EXPECT_TRUE(e.r.allFinite());
  for (const auto& J : e.J) EXPECT_TRUE(J.allFinite());
  return e;
}

// ---- GaussianPrior ----

TEST(GaussianPrior, ZeroAtMeanAndSqrtInformationTimesOffset) {
  const Eigen::Vector3d mean(1.0, -2.0, 0.5);
  Eigen::Matrix3d S;
  S << 2.0, 0.5, 0.0, 0.0, 3.0, -1.0, 0.0, 0.0, 4.0;
  std::unique_ptr<ceres::CostFunction> prior(GaussianPrior<3>::Create(mean, S));
  std::array<double, 3> x{mean(0), mean(1), mean(2)};
  Evaluation e = Evaluate(*prior, {x.data()});
  EXPECT_EQ(e.r.norm(), 0.0);
  EXPECT_TRUE(e.J[0].isApprox(S, 1e-15));
  x = {1.3, -2.5, 0.1};
  e = Evaluate(*prior, {x.data()});
  const Eigen::Vector3d expected = S * (Eigen::Vector3d(1.3, -2.5, 0.1) - mean);
  EXPECT_TRUE(e.r.isApprox(expected, 1e-14)) << e.r.transpose();
  // cost = 1/2 (x - mean)^T S^T S (x - mean)
  double cost = kNaN;
  const double* p[1] = {x.data()};
  Eigen::Vector3d r;
  prior->Evaluate(p, r.data(), nullptr);
  cost = 0.5 * r.squaredNorm();
  const Eigen::Vector3d d = Eigen::Vector3d(1.3, -2.5, 0.1) - mean;
  EXPECT_NEAR(cost, 0.5 * d.dot(S.transpose() * S * d), 1e-12);
}

TEST(GaussianPrior, DiagonalSigmasAndGradientChecker) {
  const Eigen::Matrix<double, 9, 1> mean = Eigen::Matrix<double, 9, 1>::LinSpaced(-4.0, 4.0);
  const Eigen::Matrix<double, 9, 1> sigma = Eigen::Matrix<double, 9, 1>::LinSpaced(0.5, 2.5);
  std::unique_ptr<ceres::CostFunction> prior(GaussianPrior<9>::CreateDiagonal(mean, sigma));
  std::mt19937_64 rng(99);
  std::normal_distribution<double> n(0.0, 1.0);
  const std::vector<const ceres::Manifold*> manifolds{nullptr};
  const ceres::GradientChecker checker(prior.get(), &manifolds, ceres::NumericDiffOptions());
  for (int trial = 0; trial < 4; ++trial) {
    std::array<double, 9> x;
    for (int i = 0; i < 9; ++i) x[static_cast<std::size_t>(i)] = mean(i) + 3.0 * n(rng);
    const Evaluation e = Evaluate(*prior, {x.data()});
    for (int i = 0; i < 9; ++i) EXPECT_NEAR(e.r(i), (x[static_cast<std::size_t>(i)] - mean(i)) / sigma(i), 1e-14);
    const double* p[1] = {x.data()};
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(p, 1e-8, &results)) << results.error_log;
  }
  Eigen::Matrix<double, 9, 1> bad = sigma;
  bad(4) = 0.0;
  EXPECT_THROW(GaussianPrior<9>::CreateDiagonal(mean, bad), InputError);
  Eigen::Matrix<double, 9, 1> nan_mean = mean;
  nan_mean(0) = kNaN;
  EXPECT_THROW(GaussianPrior<9>::CreateDiagonal(nan_mean, sigma), InputError);
  Eigen::Matrix<double, 9, 9> S = Eigen::Matrix<double, 9, 9>::Identity();
  S(2, 3) = kNaN;
  EXPECT_THROW(GaussianPrior<9>::Create(mean, S), InputError);
}

// ---- UnitVectorPrior ----

TEST(UnitVectorPrior, TangentOffsetIsTwoTanHalfAngleAlongTheBasis) {
  const Eigen::Vector3d L0 = Eigen::Vector3d(0.2, -0.5, -0.8).normalized();
  const Eigen::Matrix<double, 3, 2> basis = UnitVectorPrior::TangentBasis(L0);
  EXPECT_NEAR(basis.col(0).dot(L0), 0.0, 1e-15);
  EXPECT_NEAR(basis.col(1).dot(L0), 0.0, 1e-15);
  EXPECT_NEAR(basis.col(0).dot(basis.col(1)), 0.0, 1e-15);
  const double sigma = 0.01;
  std::unique_ptr<ceres::CostFunction> prior(UnitVectorPrior::Create(L0, sigma));
  std::array<double, 3> L{L0(0), L0(1), L0(2)};
  Evaluation e = Evaluate(*prior, {L.data()});  // Jets at the mean: finite (no acos, no sqrt(0))
  EXPECT_LT(e.r.norm(), 1e-12);
  for (double theta : {1e-6, 0.01, 0.3, 2.5}) {
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3d l = std::cos(theta) * L0 + std::sin(theta) * basis.col(k);
      // Any length: the prior normalises (the SphereManifold keeps it unit in a solve anyway).
      L = {3.0 * l(0), 3.0 * l(1), 3.0 * l(2)};
      e = Evaluate(*prior, {L.data()});
      EXPECT_NEAR(e.r(k), 2.0 * std::tan(theta / 2.0) / sigma, 1e-9 * (1.0 + std::abs(e.r(k))));
      EXPECT_NEAR(e.r(1 - k), 0.0, 1e-9);
    }
  }
  // Near the antipode the residual is huge (no false minimum there).
  const Eigen::Vector3d nearly_antipode = (-L0 + 1e-3 * basis.col(0)).normalized();
  L = {nearly_antipode(0), nearly_antipode(1), nearly_antipode(2)};
  EXPECT_GT(Evaluate(*prior, {L.data()}).r.norm(), 1e3 / sigma);
}

TEST(UnitVectorPrior, GradientCheckerOnTheSphereAndSqrtInformation) {
  const Eigen::Vector3d L0 = Eigen::Vector3d(0.0, 0.1, -1.0).normalized();
  Eigen::Matrix2d S;
  S << 100.0, 20.0, 0.0, 50.0;
  std::unique_ptr<ceres::CostFunction> prior(UnitVectorPrior::Create(L0, S));
  ceres::SphereManifold<3> sphere;
  const std::vector<const ceres::Manifold*> manifolds{&sphere};
  const ceres::GradientChecker checker(prior.get(), &manifolds, ceres::NumericDiffOptions());
  std::mt19937_64 rng(8);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::Vector3d l = L0 + 0.2 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    l.normalize();
    std::array<double, 3> L{l(0), l(1), l(2)};
    const double* p[1] = {L.data()};
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(p, 1e-7, &results)) << results.error_log;
    // r = S e with e from the unweighted functor (double path).
    const UnitVectorPrior raw(L0);
    Eigen::Vector2d err(kNaN, kNaN);
    ASSERT_TRUE(raw(L.data(), err.data()));
    EXPECT_TRUE(results.residuals.isApprox(S * err, 1e-12));
  }
  EXPECT_THROW(UnitVectorPrior(Eigen::Vector3d::Zero()), InputError);
  EXPECT_THROW(UnitVectorPrior::Create(L0, 0.0), InputError);
}

// ---- AttitudeContinuityResidual ----

struct Segments {
  double t_ref_a = 100.0, t_ref_b = 160.0, t_split = 130.0;
  std::array<double, 3> L_a, L_b;
  std::array<double, 5> motion_a{10.0 * kDegToRad, 0.3, 35.6, 0.5, -1.2}, motion_b;
  Segments() {
    const Eigen::Vector3d L = Eigen::Vector3d(0.4, 0.3, -0.85).normalized();
    L_a = {L(0), L(1), L(2)};
    L_b = L_a;
    // The same motion referred to t_ref_b: phases advanced by rate * (t_ref_b - t_ref_a).
    motion_b = motion_a;
    motion_b[3] += motion_a[1] * (t_ref_b - t_ref_a);
    motion_b[4] += motion_a[2] * (t_ref_b - t_ref_a);
  }
  std::vector<double*> Pointers() { return {L_a.data(), motion_a.data(), L_b.data(), motion_b.data()}; }
};

TEST(AttitudeContinuity, ZeroForTheSameMotionWithFiniteJetsAtIdentity) {
  Segments s;
  const double sigma = 1e-3;
  std::unique_ptr<ceres::CostFunction> cost(AttitudeContinuityResidual::Create(s.t_split, s.t_ref_a, s.t_ref_b, sigma));
  const Evaluation e = Evaluate(*cost, s.Pointers());
  EXPECT_LT(e.r.norm(), 1e-9 / sigma);
  // The residual sees a spin-phase jump one-for-one (body x component), and nothing else.
  EXPECT_NEAR(e.J[3](0, 4), 1.0 / sigma, 1e-6 / sigma);
  EXPECT_NEAR(e.J[1](0, 4), -1.0 / sigma, 1e-6 / sigma);
  // Exactly identical attitudes (same t_ref, same blocks): the exact D = I branch is finite too.
  Segments same;
  same.t_ref_b = same.t_ref_a;
  same.motion_b = same.motion_a;
  std::unique_ptr<ceres::CostFunction> exact(AttitudeContinuityResidual::Create(same.t_split, same.t_ref_a, same.t_ref_b, sigma));
  const Evaluation e2 = Evaluate(*exact, same.Pointers());
  EXPECT_EQ(e2.r.norm(), 0.0);
  EXPECT_NEAR(e2.J[3](0, 4), 1.0 / sigma, 1e-9 / sigma);
}

TEST(AttitudeContinuity, RotationDifferenceInRadiansForKnownJumps) {
  for (double delta : {1e-7, 0.01, 0.5, 3.0}) {
    Segments s;
    s.motion_b[4] += delta;  // R_b = R_a Rot_x(delta): D = Rot_x(delta), Log(D) = (delta, 0, 0)
    std::unique_ptr<ceres::CostFunction> cost(AttitudeContinuityResidual::CreateUnweighted(s.t_split, s.t_ref_a, s.t_ref_b));
    Evaluation e = Evaluate(*cost, s.Pointers());
    EXPECT_NEAR(e.r(0), delta, 1e-9);
    EXPECT_NEAR(e.r(1), 0.0, 1e-9);
    EXPECT_NEAR(e.r(2), 0.0, 1e-9);
    // A jump of the cone angle: D = Rot_x(psi)^T Rot_z(delta) Rot_x(psi), |Log D| = delta.
    Segments c;
    c.motion_b[0] += delta;
    std::unique_ptr<ceres::CostFunction> cost_c(AttitudeContinuityResidual::CreateUnweighted(c.t_split, c.t_ref_a, c.t_ref_b));
    e = Evaluate(*cost_c, c.Pointers());
    EXPECT_NEAR(e.r.norm(), delta, 1e-9);
    EXPECT_NEAR(e.r(0), 0.0, 1e-9);
  }
}

TEST(AttitudeContinuity, GradientCheckerAtSeededRandomPointsAndDoubleEqualsJet) {
  std::mt19937_64 rng(31337);
  std::normal_distribution<double> n(0.0, 1.0);
  std::unique_ptr<ceres::CostFunction> cost(AttitudeContinuityResidual::Create(130.0, 100.0, 160.0, 0.01));
  ceres::SphereManifold<3> sphere_a, sphere_b;
  const std::vector<const ceres::Manifold*> manifolds{&sphere_a, nullptr, &sphere_b, nullptr};
  ceres::NumericDiffOptions options;
  // Ridders' default first step (1% of the spin rate) turns the body by ~10 rad over the 30 s from
  // t_ref to the split time and aliases; start at 1e-6 relative.
  options.ridders_relative_initial_step_size = 1e-6;
  const ceres::GradientChecker checker(cost.get(), &manifolds, options);
  for (int trial = 0; trial < 6; ++trial) {
    Segments s;
    const double scale = trial < 3 ? 1e-4 : 0.1;  // near continuity and well away from it
    Eigen::Vector3d Lb(s.L_b[0] + scale * n(rng), s.L_b[1] + scale * n(rng), s.L_b[2] + scale * n(rng));
    Lb.normalize();
    s.L_b = {Lb(0), Lb(1), Lb(2)};
    for (int i = 0; i < 5; ++i) s.motion_b[static_cast<std::size_t>(i)] += scale * n(rng) * (i == 1 || i == 2 ? 0.01 : 1.0);
    const std::vector<double*> p = s.Pointers();
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(p.data(), 1e-6, &results)) << results.error_log;
    const AttitudeContinuityResidual raw(130.0, 100.0, 160.0);
    Eigen::Vector3d err = Eigen::Vector3d::Constant(kNaN);
    ASSERT_TRUE(raw(s.L_a.data(), s.motion_a.data(), s.L_b.data(), s.motion_b.data(), err.data()));
    EXPECT_TRUE(results.residuals.isApprox(err / 0.01, 1e-10));
    // Independent value: the angle between the two attitudes.
    const Eigen::Matrix3d Ra = RotationNedFromBody(ConingFromBlocks(s.L_a.data(), s.motion_a.data(), 100.0), 130.0);
    const Eigen::Matrix3d Rb = RotationNedFromBody(ConingFromBlocks(s.L_b.data(), s.motion_b.data(), 160.0), 130.0);
    EXPECT_NEAR(err.norm(), Eigen::AngleAxisd(Ra.transpose() * Rb).angle(), 1e-9);
  }
  EXPECT_THROW(AttitudeContinuityResidual(kNaN, 0.0, 0.0), InputError);
  EXPECT_THROW(AttitudeContinuityResidual::Create(1.0, 0.0, 0.0, -1.0), InputError);
}

// ---- ConingDriftResidual ----

TEST(ConingDrift, ZeroForEqualMotionAndWeightedDifferencesOtherwise) {
  Segments s;
  ConingDriftResidual::Densities d;
  d.L_rad_per_sqrt_s = 0.02;
  d.half_cone_rad_per_sqrt_s = 0.01;
  d.rate_rad_s_per_sqrt_s = 0.005;
  const double dt = 4.0;  // sqrt = 2
  std::unique_ptr<ceres::CostFunction> cost(ConingDriftResidual::Create(dt, d));
  Evaluation e = Evaluate(*cost, s.Pointers());
  EXPECT_LT(e.r.norm(), 1e-12);  // the phases differ (other t_ref) but are not tied here
  // Known differences: L turned by 0.01 rad, alpha +0.002 rad, w_p +0.001, w_r -0.003 rad/s.
  const Eigen::Vector3d La(s.L_a[0], s.L_a[1], s.L_a[2]);
  const Eigen::Vector3d axis = La.unitOrthogonal();
  const Eigen::Vector3d Lb = Eigen::AngleAxisd(0.01, axis) * La;
  s.L_b = {Lb(0), Lb(1), Lb(2)};
  s.motion_b[0] += 0.002;
  s.motion_b[1] += 0.001;
  s.motion_b[2] -= 0.003;
  e = Evaluate(*cost, s.Pointers());
  EXPECT_NEAR(e.r.head<3>().norm(), 2.0 * std::sin(0.005) / (0.02 * 2.0), 1e-9);  // chord / (sigma sqrt dt)
  EXPECT_NEAR(e.r(3), 0.002 / (0.01 * 2.0), 1e-9);
  EXPECT_NEAR(e.r(4), 0.001 / (0.005 * 2.0), 1e-9);
  EXPECT_NEAR(e.r(5), -0.003 / (0.005 * 2.0), 1e-9);
  // Phases have no weight in this residual.
  for (int i = 3; i < 5; ++i) {
    EXPECT_EQ(e.J[1](0, i), 0.0);
    EXPECT_EQ(e.J[3](5, i), 0.0);
  }
}

TEST(ConingDrift, GradientCheckerOnTheSphereAndBadInput) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  std::unique_ptr<ceres::CostFunction> cost(ConingDriftResidual::Create(2.0, {}));
  ceres::SphereManifold<3> sphere_a, sphere_b;
  const std::vector<const ceres::Manifold*> manifolds{&sphere_a, nullptr, &sphere_b, nullptr};
  const ceres::GradientChecker checker(cost.get(), &manifolds, ceres::NumericDiffOptions());
  for (int trial = 0; trial < 4; ++trial) {
    Segments s;
    Eigen::Vector3d Lb(s.L_b[0] + 0.1 * n(rng), s.L_b[1] + 0.1 * n(rng), s.L_b[2] + 0.1 * n(rng));
    Lb.normalize();
    s.L_b = {Lb(0), Lb(1), Lb(2)};
    for (int i = 0; i < 3; ++i) s.motion_b[static_cast<std::size_t>(i)] += 0.01 * n(rng);
    const std::vector<double*> p = s.Pointers();
    ceres::GradientChecker::ProbeResults results;
    EXPECT_TRUE(checker.Probe(p.data(), 1e-6, &results)) << results.error_log;
  }
  EXPECT_THROW(ConingDriftResidual::Create(0.0, {}), InputError);
  ConingDriftResidual::Densities bad;
  bad.rate_rad_s_per_sqrt_s = -1.0;
  EXPECT_THROW(ConingDriftResidual::Create(1.0, bad), InputError);
}

}  // namespace
}  // namespace spinaxis

// \brief Tests of the dynamic model's residuals (problems/dynamic_residuals.h): zero at a truth made
// with the models, the analytic-chain cost equal to autodiff (values and Jacobians), the node
// defect zero for a node integrated from its neighbour, the costs on a shared track cache equal
// to the autodiff functors at points visited in any order (no stale track), bad input rejected.
#include "problems/dynamic_residuals.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "models/coning.h"
#include "models/frames.h"
#include "models/lunar_sensor.h"
#include "models/magnetometer_model.h"
#include "models/spin_dynamics.h"

namespace spinaxis {
namespace {

// A torqued flow: the velocity direction turns slowly, kappa of order 1 1/s^2.
SpinAeroSample Flow(double t) {
  SpinAeroSample s;
  s.v_hat_NED = Eigen::Vector3d(0.3 * std::cos(0.01 * t), 0.2, -0.93).normalized();
  s.speed_factor = 1.0;
  s.damping_factor = 1.0;
  s.x = -0.05 * (t - 60.0);
  return s;
}

struct Fixture {
  std::shared_ptr<const SpinGrid> grid;
  std::array<double, 4> q{};
  std::array<double, kSpinNodeRateSize> rate{};
  std::array<double, kSpinAeroSize> aero{0.0, 0.3285, -0.02, 0.05};  // damping: kappa delta ~ 0.05 1/s
  CalibrationBlocks cal;
  std::array<double, kSpinWobbleSize> wobble{0.008, -0.003};  // the inertia asymmetry (0.85%)
  MagnetometerChainConstants constants;
  std::vector<MagnetometerResidualSample> samples;

  Fixture() {
    grid = std::make_shared<const SpinGrid>(SpinGrid::Make(60.0, 62.0, 0.05, Flow));
    ConingParams<double> c;
    c.L_NED = NedFromNeu<double>(Eigen::Vector3d(0.3, -0.2, 0.93)).normalized();
    c.half_cone_rad = DegToRad(20.0);
    c.precession_rate_rad_s = 0.72;
    c.relative_spin_rate_rad_s = 35.0;
    c.precession_phase_rad = 0.4;
    c.spin_phase_rad = 1.1;
    c.t_ref_s = 60.0;
    NodeFromConing(c, 60.0, q.data(), rate.data());
    rate[4] = 0.2;  // the torque 1.22x the model's: its derivative is checked too
    const double bias[9] = {15, -22, 9, 0.004, -0.006, 0.003, 2e-5, 1e-5, -1.5e-5};
    const double induced[9] = {0.01, 0.004, -0.003, 0.002, -0.008, 0.005, -0.004, 0.003, 0.012};
    std::copy(bias, bias + 9, cal.bias.begin());
    std::copy(induced, induced + 9, cal.induced.begin());
    cal.bias_t_ref_s = 200.0;
    constants = MagnetometerChainConstants::FromParams(MagnetometerParams::A09209_1(), 0.0,
                                                       Eigen::Vector3d(0.002, 0.003, 0.004));
    constants.bias_t_ref_s = cal.bias_t_ref_s;
    // The truth: the track integrated independently here, through the magnetometer model chain.
    const SpinTrack<double> track(*grid, SpinStateFromNode(q.data(), rate.data()), rate[3], aero.data(), rate[4]);
    const MagnetometerChain<double> chain(constants, cal.bias.data(), cal.induced.data(), cal.motor.data());
    for (int i = 0; i < 150; ++i) {
      MagnetometerResidualSample s;
      s.t_s = 60.0 + 0.0133 * i;
      s.field_NED_mG = NedFromNeu<double>(Eigen::Vector3d(200.0, -30.0 + 0.1 * i, -330.0));
      const Eigen::Vector3d b = track.RotationAt(s.t_s, wobble.data()).transpose() * s.field_NED_mG;
      const Eigen::Vector3d m = chain.gain_axes() * b + chain.OffsetMg(s.t_s);
      for (int j = 0; j < 3; ++j) s.measured(j) = (*constants.curves)[static_cast<size_t>(j)].VoltsFromField(m(j));
      s.weight = i % 17 == 0 ? 0.5 : 1.0;
      samples.push_back(s);
    }
  }
};

TEST(DynamicMagnetometer, ZeroAtTheTruthAndAnalyticEqualsAutodiff) {
  Fixture su;
  auto analytic = std::make_unique<DynamicMagnetometerCost>(su.grid, su.samples, su.constants, su.cal.motor);
  std::unique_ptr<ceres::CostFunction> autodiff(
      DynamicMagnetometerResidual::Create(su.grid, su.samples, su.constants, su.cal.motor));
  ASSERT_EQ(analytic->num_residuals(), autodiff->num_residuals());
  const int n = analytic->num_residuals();
  // Zero at the truth.
  {
    const double* p[6] = {su.q.data(),         su.rate.data(),          su.aero.data(),
                          su.cal.bias.data(), su.cal.induced.data(), su.wobble.data()};
    std::vector<double> r(static_cast<size_t>(n));
    ASSERT_TRUE(analytic->Evaluate(p, r.data(), nullptr));
    for (double v : r) EXPECT_NEAR(v, 0.0, 1e-8);
    // Without the wobble the samples are off by its turn, ~3e-5 rad of a ~400 mG field.
    const std::array<double, kSpinWobbleSize> none{};
    p[5] = none.data();
    ASSERT_TRUE(analytic->Evaluate(p, r.data(), nullptr));
    double worst = 0.0;
    for (double v : r) worst = std::max(worst, std::abs(v));
    EXPECT_GT(worst, 1e-3);
  }
  // Away from the truth: equal residuals and Jacobians.
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::array<double, 4> q = su.q;
  std::array<double, kSpinNodeRateSize> rate = su.rate;
  std::array<double, kSpinAeroSize> aero = su.aero;
  for (double& v : q) v += 0.01 * g(rng);
  for (int k = 0; k < 3; ++k) rate[static_cast<size_t>(k)] += 0.01 * g(rng);
  rate[3] += 0.05;
  rate[4] -= 0.1;
  aero[0] += 0.3;
  aero[3] += 0.02;
  CalibrationBlocks cal = su.cal;
  for (int k = 0; k < 9; ++k)  // c0 [mG], c1 [mG/s], c2 [mG/s^2] about t_ref 200 s (tau ~ -140 s)
    cal.bias[static_cast<size_t>(k)] += (k < 3 ? 0.5 : k < 6 ? 0.003 : 2e-5) * g(rng);
  for (double& v : cal.induced) v += 0.01 * g(rng);
  // Per block, relative to its largest entry: the calibration's Jacobian is exact, the motion's
  // interpolates the tangents between grid points (SpinTrackTangents). With a wobble the motion's
  // columns also leave out the wobble's own dependence on the motion (measured 1.0e-4, 4.8e-5 and
  // 6.4e-5 of their scale at c = (0.005, 0.002)), and the wobble's columns are the first-order
  // turn of its rotation (7.6e-6).
  for (const std::array<double, kSpinWobbleSize>& wobble :
       {std::array<double, kSpinWobbleSize>{}, std::array<double, kSpinWobbleSize>{0.005, 0.002}}) {
    const bool wobbled = wobble[0] != 0.0;
    const double* p[6] = {q.data(), rate.data(), aero.data(), cal.bias.data(), cal.induced.data(), wobble.data()};
    const int sizes[6] = {kSpinNodeQSize, kSpinNodeRateSize, kSpinAeroSize, 9, 9, kSpinWobbleSize};
    std::vector<std::vector<double>> ja(6), jd(6);
    double* pa[6];
    double* pd[6];
    for (int b = 0; b < 6; ++b) {
      ja[b].assign(static_cast<size_t>(n * sizes[b]), 0.0);
      jd[b].assign(static_cast<size_t>(n * sizes[b]), 0.0);
      pa[b] = ja[b].data();
      pd[b] = jd[b].data();
    }
    std::vector<double> ra(static_cast<size_t>(n)), rd(static_cast<size_t>(n));
    ASSERT_TRUE(analytic->Evaluate(p, ra.data(), pa));
    ASSERT_TRUE(autodiff->Evaluate(p, rd.data(), pd));
    double worst_r = 0.0;
    for (int i = 0; i < n; ++i) worst_r = std::max(worst_r, std::abs(ra[i] - rd[i]));
    EXPECT_LT(worst_r, 1e-9);  // the residuals are the functor's exactly
    for (int b = 0; b < 6; ++b) {
      double worst = 0.0, scale = 0.0;
      for (size_t k = 0; k < ja[b].size(); ++k) {
        worst = std::max(worst, std::abs(ja[b][k] - jd[b][k]));
        scale = std::max(scale, std::abs(jd[b][k]));
      }
      std::printf("wobble %d, block %d: worst |analytic - autodiff| %.3g of %.3g\n", wobbled, b, worst, scale);
      EXPECT_GT(scale, b == 5 ? 1e-3 : 1.0) << "block " << b;  // the Jacobian is not trivially zero
      const double tol = b < 3 ? (wobbled ? 3e-4 : 1e-5) : b == 5 ? 3e-5 : 1e-8;
      EXPECT_LT(worst, tol * scale) << "block " << b << (wobbled ? " with" : " without") << " the wobble";
    }
  }
}

TEST(DynamicMagnetometer, RejectsADitherAmplitudeAndEmptyInput) {
  Fixture su;
  MagnetometerChainConstants c = su.constants;
  c.dither_amplitude_mG = Eigen::Vector3d(27.0, 0.0, 0.0);
  EXPECT_THROW(DynamicMagnetometerCost(su.grid, su.samples, c, su.cal.motor), InputError);
  EXPECT_THROW(DynamicMagnetometerResidual(su.grid, {}, su.constants, su.cal.motor), InputError);
  std::vector<MagnetometerResidualSample> bad = su.samples;
  bad[3].measured(1) = std::nan("");
  EXPECT_THROW(DynamicMagnetometerResidual(su.grid, bad, su.constants, su.cal.motor), InputError);
}

// J^T J, J^T r and |r|^2 of a cost's rows at p, over the blocks not in `held` (their Jacobians
// not asked for), in the blocks' order.
struct Normal {
  Eigen::MatrixXd A;
  Eigen::VectorXd g;
  double r2 = 0.0, r2_without_jacobians = 0.0;
};
Normal NormalOf(const ceres::CostFunction& f, const double* const* p, const std::vector<int>& held) {
  const int n = f.num_residuals();
  const std::vector<int32_t>& sizes = f.parameter_block_sizes();
  int cols = 0;
  for (int32_t s : sizes) cols += s;
  std::vector<std::vector<double>> jac(sizes.size());
  std::vector<double*> ptr(sizes.size(), nullptr);
  for (size_t b = 0; b < sizes.size(); ++b) {
    if (std::find(held.begin(), held.end(), static_cast<int>(b)) != held.end()) continue;
    jac[b].assign(static_cast<size_t>(n * sizes[b]), std::nan(""));  // every entry must be written
    ptr[b] = jac[b].data();
  }
  std::vector<double> r(static_cast<size_t>(n));
  EXPECT_TRUE(f.Evaluate(p, r.data(), ptr.data()));
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(n, cols);
  int c0 = 0;
  for (size_t b = 0; b < sizes.size(); ++b) {
    for (int i = 0; i < n && ptr[b]; ++i)
      for (int c = 0; c < sizes[b]; ++c) J(i, c0 + c) = jac[b][static_cast<size_t>(i * sizes[b] + c)];
    c0 += sizes[b];
  }
  const Eigen::Map<const Eigen::VectorXd> rv(r.data(), n);
  Normal out;
  out.A = J.transpose() * J;
  out.g = J.transpose() * rv;
  out.r2 = rv.squaredNorm();
  EXPECT_TRUE(f.Evaluate(p, r.data(), nullptr));
  out.r2_without_jacobians = rv.squaredNorm();
  return out;
}

TEST(DynamicMagnetometer, CompressedRowsGiveTheSamplesNormalEquations) {
  Fixture su;
  using Rows = DynamicMagnetometerCost::Rows;
  const DynamicMagnetometerCost samples(su.grid, su.samples, su.constants, su.cal.motor, Rows::kSamples);
  const DynamicMagnetometerCost compressed(su.grid, su.samples, su.constants, su.cal.motor, Rows::kCompressed);
  EXPECT_FALSE(samples.compressed());
  ASSERT_TRUE(compressed.compressed());
  EXPECT_EQ(samples.num_residuals(), 3 * static_cast<int>(su.samples.size()));
  EXPECT_EQ(compressed.num_residuals(), DynamicMagnetometerCost::kCompressedRows);
  // Away from the truth (residuals of many sigmas), with and without the wobble, every block
  // free, the calibration held (as in the growth), the wobble held.
  std::array<double, kSpinNodeRateSize> rate = su.rate;
  rate[1] += 0.01;
  CalibrationBlocks cal = su.cal;
  cal.bias[0] += 3.0;
  cal.induced[4] += 0.01;
  for (const std::array<double, kSpinWobbleSize>& wobble :
       {std::array<double, kSpinWobbleSize>{}, std::array<double, kSpinWobbleSize>{0.005, 0.002}}) {
    const double* p[6] = {su.q.data(), rate.data(), su.aero.data(), cal.bias.data(), cal.induced.data(), wobble.data()};
    for (const std::vector<int>& held : {std::vector<int>{}, std::vector<int>{3, 4, 5}, std::vector<int>{5}}) {
      const Normal a = NormalOf(samples, p, held), b = NormalOf(compressed, p, held);
      ASSERT_TRUE(a.A.allFinite() && b.A.allFinite() && b.g.allFinite());
      EXPECT_GT(a.r2, 1e3);  // far from the optimum: the gradient is not trivially zero
      EXPECT_GT(a.g.norm(), 1.0);
      EXPECT_NEAR(b.r2, a.r2, 1e-10 * a.r2);
      EXPECT_NEAR(b.r2_without_jacobians, a.r2, 1e-10 * a.r2);
      // Relative to each entry's column scales (J^T J spans ~20 orders: tau^2 ~ 2e4 s^2 against
      // radians).
      const Eigen::VectorXd d = a.A.diagonal().cwiseMax(1e-300).cwiseSqrt();
      double worst_A = 0.0, worst_g = 0.0;
      for (int i = 0; i < a.A.rows(); ++i) {
        worst_g = std::max(worst_g, std::abs(a.g(i) - b.g(i)) / (d(i) * std::sqrt(a.r2)));
        for (int j = 0; j < a.A.cols(); ++j) worst_A = std::max(worst_A, std::abs(a.A(i, j) - b.A(i, j)) / (d(i) * d(j)));
      }
      std::printf("wobble %d, %zu held: worst scaled |J^T J - R^T R| %.2g, |J^T r - R^T r~| %.2g\n",
                  wobble[0] != 0.0, held.size(), worst_A, worst_g);
      EXPECT_LT(worst_A, 1e-12);
      EXPECT_LT(worst_g, 1e-9);
    }
  }
}

TEST(DynamicMagnetometer, CompressedGroupsKeepEachGroupsSums) {
  // Groups of 40, 5 (its own rows: 15 < 34), 55 and 50 samples: each group's J_g^T J_g and
  // J_g^T r_g from its rows equal the samples'.
  Fixture su;
  using Rows = DynamicMagnetometerCost::Rows;
  const std::vector<size_t> ends = {40, 45, 100, 150};
  ASSERT_EQ(su.samples.size(), 150u);
  const DynamicMagnetometerCost grouped(su.grid, su.samples, su.constants, su.cal.motor, Rows::kCompressed, ends);
  const int C = DynamicMagnetometerCost::kCompressedRows;
  EXPECT_EQ(grouped.GroupRows(), (std::vector<int>{C, 15, C, C}));
  EXPECT_EQ(grouped.num_residuals(), 3 * C + 15);
  std::array<double, kSpinNodeRateSize> rate = su.rate;
  rate[1] += 0.01;
  const double* p[6] = {su.q.data(), rate.data(), su.aero.data(), su.cal.bias.data(), su.cal.induced.data(),
                        su.wobble.data()};
  size_t begin = 0;
  int row0 = 0;
  const std::vector<int> group_rows = grouped.GroupRows();
  for (size_t g = 0; g < ends.size(); ++g) {
    const std::vector<MagnetometerResidualSample> part(su.samples.begin() + static_cast<long>(begin),
                                                       su.samples.begin() + static_cast<long>(ends[g]));
    const DynamicMagnetometerCost alone(su.grid, part, su.constants, su.cal.motor, Rows::kSamples);
    const Normal a = NormalOf(alone, p, {});
    // The grouped cost's rows [row0, row0 + rows of g).
    const int n = grouped.num_residuals();
    std::vector<std::vector<double>> jac(6);
    std::vector<double*> ptr(6);
    int cols = 0;
    for (int b = 0; b < 6; ++b) {
      jac[b].assign(static_cast<size_t>(n * grouped.parameter_block_sizes()[b]), 0.0);
      ptr[b] = jac[b].data();
      cols += grouped.parameter_block_sizes()[b];
    }
    std::vector<double> r(static_cast<size_t>(n)), r0(static_cast<size_t>(n));
    ASSERT_TRUE(grouped.Evaluate(p, r.data(), ptr.data()));
    ASSERT_TRUE(grouped.Evaluate(p, r0.data(), nullptr));
    const int m = group_rows[g];
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(m, cols);
    Eigen::VectorXd rv(m), rv0(m);
    for (int i = 0; i < m; ++i) {
      rv(i) = r[static_cast<size_t>(row0 + i)];
      rv0(i) = r0[static_cast<size_t>(row0 + i)];
      int c0 = 0;
      for (int b = 0; b < 6; ++b) {
        const int size = grouped.parameter_block_sizes()[b];
        for (int c = 0; c < size; ++c) J(i, c0 + c) = jac[b][static_cast<size_t>((row0 + i) * size + c)];
        c0 += size;
      }
    }
    const Eigen::MatrixXd A = J.transpose() * J;
    const Eigen::VectorXd gv = J.transpose() * rv;
    const Eigen::VectorXd d = a.A.diagonal().cwiseMax(1e-300).cwiseSqrt();
    double worst_A = 0.0, worst_g = 0.0;
    for (int i = 0; i < A.rows(); ++i) {
      worst_g = std::max(worst_g, std::abs(a.g(i) - gv(i)) / (d(i) * std::sqrt(a.r2)));
      for (int j = 0; j < A.cols(); ++j) worst_A = std::max(worst_A, std::abs(a.A(i, j) - A(i, j)) / (d(i) * d(j)));
    }
    EXPECT_GT(a.r2, 10.0);
    EXPECT_NEAR(rv.squaredNorm(), a.r2, 1e-10 * a.r2) << "group " << g;
    EXPECT_NEAR(rv0.squaredNorm(), a.r2, 1e-10 * a.r2) << "group " << g;
    EXPECT_LT(worst_A, 1e-12) << "group " << g;
    EXPECT_LT(worst_g, 1e-9) << "group " << g;
    begin = ends[g];
    row0 += m;
  }
  EXPECT_THROW(DynamicMagnetometerCost(su.grid, su.samples, su.constants, su.cal.motor, Rows::kCompressed, {40, 40, 150}),
               InputError);
  EXPECT_THROW(DynamicMagnetometerCost(su.grid, su.samples, su.constants, su.cal.motor, Rows::kCompressed, {40, 100}),
               InputError);
}

TEST(DynamicMagnetometer, CompressedRowsSolveToTheSamplesSolution) {
  // One interval's node from a perturbed start, under a Cauchy loss on the block, both ways.
  Fixture su;
  using Rows = DynamicMagnetometerCost::Rows;
  std::array<std::array<double, kSpinNodeRateSize>, 2> rate;
  std::array<std::array<double, 4>, 2> q;
  std::array<ceres::Solver::Summary, 2> summary;
  for (int k = 0; k < 2; ++k) {
    q[k] = su.q;
    rate[k] = su.rate;
    q[k][2] += 3e-3;
    rate[k][0] += 4e-3;
    rate[k][3] += 0.01;
    ceres::Problem problem;
    problem.AddResidualBlock(new DynamicMagnetometerCost(su.grid, su.samples, su.constants, su.cal.motor,
                                                         k == 0 ? Rows::kSamples : Rows::kCompressed),
                             new ceres::CauchyLoss(30.0), q[k].data(), rate[k].data(), su.aero.data(),
                             su.cal.bias.data(), su.cal.induced.data(), su.wobble.data());
    problem.SetManifold(q[k].data(), new ceres::EigenQuaternionManifold());
    for (double* b : {su.aero.data(), su.cal.bias.data(), su.cal.induced.data(), su.wobble.data()})
      problem.SetParameterBlockConstant(b);
    problem.SetParameterBlockConstant(su.aero.data());
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::DENSE_QR;  // on J itself: the compression holds for it too
    so.function_tolerance = 1e-14;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-14;
    ceres::Solve(so, &problem, &summary[k]);
    ASSERT_TRUE(summary[k].IsSolutionUsable()) << summary[k].BriefReport();
  }
  EXPECT_GT(summary[0].initial_cost, 100.0);  // under the loss: 1/2 rho(|r|^2)
  EXPECT_NEAR(summary[1].initial_cost, summary[0].initial_cost, 1e-9 * summary[0].initial_cost);
  EXPECT_LT(summary[0].final_cost, 1e-6);  // the fixture's truth
  EXPECT_LT(summary[1].final_cost, 1e-6);
  for (int c = 0; c < 4; ++c) EXPECT_NEAR(q[1][c], q[0][c], 1e-9);
  for (int c = 0; c < kSpinNodeRateSize; ++c) EXPECT_NEAR(rate[1][c], rate[0][c], 1e-9);
  EXPECT_NEAR(rate[1][0], su.rate[0], 1e-7);
}

TEST(SpinNodeDefect, ZeroForTheIntegratedNeighbourAndSeesAJump) {
  Fixture su;
  const SpinTrack<double> track(*su.grid, SpinStateFromNode(su.q.data(), su.rate.data()), su.rate[3],
                                su.aero.data(), su.rate[4]);
  std::array<double, 4> q1{};
  std::array<double, kSpinNodeRateSize> rate1{};
  NodeFromTrack(track, su.grid->EndTime(), q1.data(), rate1.data());
  std::unique_ptr<ceres::CostFunction> f(SpinNodeDefectResidual::Create(su.grid, 1e-5, 1e-4, 1e-5, 0.01));
  const double* p[5] = {su.q.data(), su.rate.data(), su.aero.data(), q1.data(), rate1.data()};
  double r[kSpinDefectRows];
  ASSERT_TRUE(f->Evaluate(p, r, nullptr));
  for (double v : r) EXPECT_NEAR(v, 0.0, 1e-6);
  rate1[1] += 1e-3;  // a 1e-3 rad/s jump of h: 10 sigma
  ASSERT_TRUE(f->Evaluate(p, r, nullptr));
  EXPECT_NEAR(r[4], -10.0, 1e-6);
  rate1[4] += 0.02;  // a jump of the log torque offset: 2 sigma
  ASSERT_TRUE(f->Evaluate(p, r, nullptr));
  EXPECT_NEAR(r[7], -2.0, 1e-9);
  EXPECT_THROW(SpinNodeDefectResidual(su.grid, 0.0, 1e-4, 1e-5, 0.01), InputError);
  EXPECT_THROW(SpinNodeDefectResidual(su.grid, 1e-5, 1e-4, 1e-5, 0.0), InputError);
}

TEST(DynamicLunar, ReadoutAndAngleZeroAtTheTruth) {
  Fixture su;
  const SpinTrack<double> track(*su.grid, SpinStateFromNode(su.q.data(), su.rate.data()), su.rate[3],
                                su.aero.data(), su.rate[4]);
  const double lambda = DegToRad(60.0), mu = DegToRad(2.0), clock = 0.004;
  const Eigen::Vector3d moon_NED = NedFromNeu<double>(Eigen::Vector3d(-0.4, -0.9, 0.12)).normalized();
  // Angle items at the truth, stamped on the lunar clock (t_mag + clock).
  std::vector<DynamicLunarItem> items;
  for (int i = 0; i < 10; ++i) {
    const double t_mag = 60.1 + 0.17 * i;
    const Eigen::Vector3d m_B = track.RotationAt(t_mag).transpose() * moon_NED;
    const LunarGeometryT<double> geo = LunarSensorGeometry(lambda, mu, m_B);
    items.push_back({t_mag + clock, moon_NED, true, geo.angle_rad, 0.01});
  }
  std::unique_ptr<ceres::CostFunction> f(DynamicLunarResidual::Create(su.grid, items, lambda));
  const double clock_b[1] = {clock}, mu_b[1] = {mu};
  const double* p[5] = {su.q.data(), su.rate.data(), su.aero.data(), clock_b, mu_b};
  std::vector<double> r(items.size());
  ASSERT_TRUE(f->Evaluate(p, r.data(), nullptr));
  for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9);
  // A readout: g changes sign within one spin; at the bisected crossing the residual is zero.
  auto g_at = [&](double t) {
    return LunarSensorGeometry(lambda, mu, Eigen::Vector3d(track.RotationAt(t).transpose() * moon_NED)).plane_residual;
  };
  double a = 60.5, b = 60.5;
  while (g_at(a) * g_at(b + 0.005) > 0.0 && b < 60.8) b += 0.005;
  b += 0.005;
  ASSERT_LT(g_at(a) * g_at(b), 0.0);
  for (int it = 0; it < 60; ++it) {
    const double m = 0.5 * (a + b);
    (g_at(a) * g_at(m) <= 0.0 ? b : a) = m;
  }
  std::unique_ptr<ceres::CostFunction> fr(
      DynamicLunarResidual::Create(su.grid, {{0.5 * (a + b) + clock, moon_NED, false, 0.0, 1e-3}}, lambda));
  double rr = 1.0;
  ASSERT_TRUE(fr->Evaluate(p, &rr, nullptr));
  EXPECT_NEAR(rr, 0.0, 1e-6);
  EXPECT_THROW(DynamicLunarResidual(su.grid, {{60.5, moon_NED, false, 0.0, 0.0}}, lambda), InputError);
}

// Worst |difference| of residuals and Jacobians of two cost functions at p, and the Jacobians' scale.
struct Difference {
  double residual = 0.0, jacobian = 0.0, scale = 0.0;
};
Difference Compare(const ceres::CostFunction& a, const ceres::CostFunction& b, const double* const* p) {
  const int n = a.num_residuals();
  EXPECT_EQ(n, b.num_residuals());
  const std::vector<int32_t>& sizes = a.parameter_block_sizes();
  std::vector<std::vector<double>> ja(sizes.size()), jb(sizes.size());
  std::vector<double*> pa, pb;
  for (size_t k = 0; k < sizes.size(); ++k) {
    ja[k].assign(static_cast<size_t>(n * sizes[k]), 0.0);
    jb[k].assign(static_cast<size_t>(n * sizes[k]), 0.0);
    pa.push_back(ja[k].data());
    pb.push_back(jb[k].data());
  }
  std::vector<double> ra(static_cast<size_t>(n)), rb(static_cast<size_t>(n)), r0(static_cast<size_t>(n));
  EXPECT_TRUE(a.Evaluate(p, r0.data(), nullptr));
  EXPECT_TRUE(a.Evaluate(p, ra.data(), pa.data()));
  EXPECT_TRUE(b.Evaluate(p, rb.data(), pb.data()));
  Difference d;
  for (int i = 0; i < n; ++i)
    d.residual = std::max({d.residual, std::abs(ra[i] - rb[i]), std::abs(r0[i] - rb[i])});
  for (size_t k = 0; k < sizes.size(); ++k)
    for (size_t j = 0; j < ja[k].size(); ++j) {
      d.jacobian = std::max(d.jacobian, std::abs(ja[k][j] - jb[k][j]));
      d.scale = std::max(d.scale, std::abs(jb[k][j]));
    }
  return d;
}

// The interval's three costs on a cache and their autodiff references; the next node near the
// integrated end of the fixture's (q1 off by 1e-4).
struct CacheCosts {
  std::unique_ptr<ceres::CostFunction> mag, mag_ref, lunar, lunar_ref, defect, defect_ref;
  std::array<double, 4> q1{};
  std::array<double, kSpinNodeRateSize> rate1{};
  CacheCosts(const Fixture& su, const std::shared_ptr<SpinTrackCache>& cache) {
    const double lambda = DegToRad(60.0);
    const Eigen::Vector3d moon_NED = NedFromNeu<double>(Eigen::Vector3d(-0.4, -0.9, 0.12)).normalized();
    std::vector<DynamicLunarItem> items;
    for (int i = 0; i < 8; ++i) items.push_back({60.1 + 0.2 * i, moon_NED, i % 2 == 0, 0.3 * i - 1.0, 0.01 + 0.001 * i});
    mag.reset(new DynamicMagnetometerCost(cache, su.samples, su.constants, su.cal.motor));
    mag_ref.reset(DynamicMagnetometerResidual::Create(su.grid, su.samples, su.constants, su.cal.motor));
    lunar.reset(new DynamicLunarCost(cache, items, lambda));
    lunar_ref.reset(DynamicLunarResidual::Create(su.grid, items, lambda));
    defect.reset(new SpinNodeDefectCost(cache, 1e-5, 1e-4, 1e-5, 0.01));
    defect_ref.reset(SpinNodeDefectResidual::Create(su.grid, 1e-5, 1e-4, 1e-5, 0.01));
    const SpinTrack<double> track(*su.grid, SpinStateFromNode(su.q.data(), su.rate.data()), su.rate[3],
                                  su.aero.data(), su.rate[4]);
    NodeFromTrack(track, su.grid->EndTime(), q1.data(), rate1.data());
    q1[0] += 1e-4;
  }
};

TEST(SpinTrackCache, SharedCostsEqualAutodiffWhereverTheyAreEvaluated) {
  Fixture su;
  auto cache = std::make_shared<SpinTrackCache>(su.grid);
  CacheCosts cc(su, cache);
  auto& [mag, mag_ref, lunar, lunar_ref, defect, defect_ref, q1, rate1] = cc;
  // Two points A, B; the next node near the integrated end of A.
  rate1[2] -= 2e-4;
  std::array<double, 4> qb = su.q;
  std::array<double, kSpinNodeRateSize> rb = su.rate;
  std::array<double, kSpinAeroSize> ab = su.aero;
  qb[1] += 0.01;
  rb[0] += 0.005;
  rb[3] += 0.04;
  rb[4] += 0.15;
  ab[0] += 0.2;
  ab[3] -= 0.03;
  const double clock[1] = {0.003}, mu[1] = {DegToRad(1.5)};
  // The wobble at 0: the motion's columns exact to the tangents' interpolation (the first test
  // checks them with a wobble).
  const std::array<double, kSpinWobbleSize> no_wobble{};
  const double* A[5] = {su.q.data(), su.rate.data(), su.aero.data(), nullptr, nullptr};
  const double* B[5] = {qb.data(), rb.data(), ab.data(), nullptr, nullptr};
  for (const double* const* point : {A, B, A, B}) {
    const double* pm[6] = {point[0], point[1], point[2], su.cal.bias.data(), su.cal.induced.data(), no_wobble.data()};
    const double* pl[5] = {point[0], point[1], point[2], clock, mu};
    const double* pd[5] = {point[0], point[1], point[2], q1.data(), rate1.data()};
    // Each cost after another has filled the cache at this point, or at the other one.
    const Difference dl = Compare(*lunar, *lunar_ref, pl);
    const Difference dm = Compare(*mag, *mag_ref, pm);
    const Difference dd = Compare(*defect, *defect_ref, pd);
    EXPECT_LT(dm.residual, 1e-9);
    EXPECT_LT(dm.jacobian, 1e-7 * dm.scale);  // the motion's columns ~1e-6 of theirs (test above)
    EXPECT_LT(dl.residual, 1e-9);
    EXPECT_GT(dl.scale, 1.0);
    EXPECT_LT(dl.jacobian, 1e-6 * dl.scale);  // the clock column by central differences
    EXPECT_LT(dd.residual, 1e-7);
    EXPECT_GT(dd.scale, 1.0);
    EXPECT_LT(dd.jacobian, 1e-9 * dd.scale);
  }
  EXPECT_THROW(SpinTrackCache(nullptr), InputError);
  EXPECT_THROW(SpinTrackCache(su.grid, 0), InputError);
}

TEST(SpinTrackCache, ADivergedTrackOrAReadoutBeyondItIsAFailedEvaluation) {
  // A torque model 1e13 times the fixture's: the integration at its step leaves the finite
  // numbers; a trial clock of 0.5 s puts the readouts before the grid. Each is false for Ceres
  // (a step it shortens), neither NaN residuals nor StateAt's InputError.
  Fixture su;
  auto cache = std::make_shared<SpinTrackCache>(su.grid);
  CacheCosts cc(su, cache);
  std::array<double, kSpinAeroSize> wild = su.aero;
  wild[0] += 30.0;
  const double clock[1] = {0.003}, far_clock[1] = {0.5}, mu[1] = {0.0};
  const int n_mag = cc.mag->num_residuals(), n_lunar = cc.lunar->num_residuals();
  std::vector<double> r(static_cast<size_t>(std::max(n_mag, n_lunar)));
  std::vector<std::vector<double>> jac(6, std::vector<double>(static_cast<size_t>(std::max(n_mag, n_lunar)) * 9));
  double* J[6] = {jac[0].data(), jac[1].data(), jac[2].data(), jac[3].data(), jac[4].data(), jac[5].data()};
  const double* pm[6] = {su.q.data(),         su.rate.data(),          wild.data(),
                         su.cal.bias.data(), su.cal.induced.data(), su.wobble.data()};
  const double* pl[5] = {su.q.data(), su.rate.data(), wild.data(), clock, mu};
  const double* pd[5] = {su.q.data(), su.rate.data(), wild.data(), cc.q1.data(), cc.rate1.data()};
  for (double** jacobians : {static_cast<double**>(nullptr), J}) {
    EXPECT_FALSE(cc.mag->Evaluate(pm, r.data(), jacobians));
    EXPECT_FALSE(cc.lunar->Evaluate(pl, r.data(), jacobians));
    EXPECT_FALSE(cc.defect->Evaluate(pd, r.data(), jacobians));
  }
  const double* near[5] = {su.q.data(), su.rate.data(), su.aero.data(), clock, mu};
  const double* far[5] = {su.q.data(), su.rate.data(), su.aero.data(), far_clock, mu};
  for (double** jacobians : {static_cast<double**>(nullptr), J}) {
    EXPECT_TRUE(cc.lunar->Evaluate(near, r.data(), jacobians));
    EXPECT_FALSE(cc.lunar->Evaluate(far, r.data(), jacobians));
  }
}

// The Jacobians from a SpinNodeJet track at twice the step: the residuals exactly the fine
// grid's, the Jacobians within 1e-4 of the exact ones (measured 3e-7, 2e-7 and 5e-6 of their scale
// for the magnetometer, lunar and defect costs: the printed ratios); a factor
// that does not divide the grid's steps falls back to the grid itself.
TEST(SpinTrackCache, CoarseJacobianTrackKeepsTheResidualsAndNearlyTheJacobians) {
  Fixture su;  // 40 steps of 0.05 s
  auto cache = std::make_shared<SpinTrackCache>(su.grid, 2);
  ASSERT_EQ(cache->jacobian_grid()->steps, 20);
  EXPECT_EQ(SpinTrackCache(su.grid, 3).jacobian_grid(), su.grid);
  CacheCosts cc(su, cache);
  auto& [mag, mag_ref, lunar, lunar_ref, defect, defect_ref, q1, rate1] = cc;
  const double clock[1] = {0.003}, mu[1] = {DegToRad(1.5)};
  const std::array<double, kSpinWobbleSize> no_wobble{};  // as in the test above
  const double* pm[6] = {su.q.data(),         su.rate.data(),          su.aero.data(),
                         su.cal.bias.data(), su.cal.induced.data(), no_wobble.data()};
  const double* pl[5] = {su.q.data(), su.rate.data(), su.aero.data(), clock, mu};
  const double* pd[5] = {su.q.data(), su.rate.data(), su.aero.data(), q1.data(), rate1.data()};
  const Difference dm = Compare(*mag, *mag_ref, pm);
  const Difference dl = Compare(*lunar, *lunar_ref, pl);
  const Difference dd = Compare(*defect, *defect_ref, pd);
  std::printf("coarse Jacobian track: worst Jacobian difference / scale: magnetometer %.2e, lunar %.2e, defect %.2e\n",
              dm.jacobian / dm.scale, dl.jacobian / dl.scale, dd.jacobian / dd.scale);
  EXPECT_LT(dm.residual, 1e-9);
  EXPECT_LT(dl.residual, 1e-9);
  EXPECT_LT(dd.residual, 1e-7);
  for (const Difference& d : {dm, dl, dd}) {
    EXPECT_GT(d.scale, 1.0);
    EXPECT_LT(d.jacobian, 1e-4 * d.scale);
  }
  // Not the same as the exact Jacobian: the coarse track is really used.
  EXPECT_GT(dm.jacobian, 1e-9 * dm.scale);
}

}  // namespace
}  // namespace spinaxis

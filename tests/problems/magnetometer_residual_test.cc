// \brief Tests of the magnetometer residual (problems/magnetometer_residual.h): zero at a truth made with the
// models, NaN-prefilled buffers, gradient checks, batch == singles, weight 0, double == Jet, timing,
// and an end-to-end solve (magnetometer volts + lunar readouts) that recovers a perturbed segment.
#include "problems/magnetometer_residual.h"

#include <ctime>
#include <cmath>
#include <iostream>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <ceres/ceres.h>
#include <ceres/gradient_checker.h>
#include <ceres/sphere_manifold.h>
#include <gtest/gtest.h>

#include "models/coning.h"
#include "models/lunar_sensor.h"
#include "models/magnetometer_model.h"
#include "problems/lunar_residuals.h"

namespace spinaxis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kSampleRateHz = 333.0;

// A closed-form coning truth and a calibrated magnetometer (independent of the residual code).
struct Truth {
  double t_ref_s = 100.0;
  std::array<double, 3> L_NED;
  std::array<double, 5> motion;
  MagnetometerParams mag = MagnetometerParams::A09209_1();
  CalibrationBlocks cal;
  Eigen::Vector3d field_NED_mG = NedFromNeu<double>(Eigen::Vector3d(200.0, -30.0, -330.0));

  Truth() {
    const Eigen::Vector3d L = Eigen::Vector3d(0.3, -0.2, -0.93).normalized();
    L_NED = {L(0), L(1), L(2)};
    motion = {12.0 * kDegToRad, 0.35, 35.5, 0.4, 1.3};
    mag.bias.t_ref_s = 95.0;
    mag.bias.c0_mG = Eigen::Vector3d(20.0, -15.0, 30.0);
    mag.bias.c1_mG_per_s = Eigen::Vector3d(0.1, -0.05, 0.02);
    mag.bias.c2_mG_per_s2 = Eigen::Vector3d(1e-3, 2e-3, -1e-3);
    mag.induced << 0.01, -0.004, 0.002, 0.003, -0.008, 0.005, -0.002, 0.004, 0.012;
    mag.motor.phase_rad = Eigen::Vector3d(0.1, 0.2, 0.3);
    mag.motor.t_ref_s = 90.0;
    cal.bias_t_ref_s = mag.bias.t_ref_s;
    cal.motor_t_ref_s = mag.motor.t_ref_s;
    for (int i = 0; i < 3; ++i) {
      cal.bias[i] = mag.bias.c0_mG(i);
      cal.bias[3 + i] = mag.bias.c1_mG_per_s(i);
      cal.bias[6 + i] = mag.bias.c2_mG_per_s2(i);
      cal.motor[i] = mag.motor.amplitude_mG(i);
      cal.motor[3 + i] = mag.motor.phase_rad(i);
    }
    for (int k = 0; k < 9; ++k) cal.induced[k] = mag.induced(k / 3, k % 3);
    cal.motor[6] = mag.motor.frequency_hz;
  }
  ConingParams<double> Coning() const {
    return ConingFromBlocks(L_NED.data(), motion.data(), t_ref_s);
  }
  MagnetometerChainConstants Constants(MagnetometerOutput output) const {
    const Eigen::Vector3d sigma =
        output == MagnetometerOutput::kVolts ? Eigen::Vector3d(0.002, 0.003, 0.0025) : Eigen::Vector3d(0.5, 0.6, 0.7);
    return MagnetometerChainConstants::FromParams(mag, t_ref_s, sigma);
  }
  // Noise-free sample at t made with the models directly.
  MagnetometerResidualSample Sample(double t_s, MagnetometerOutput output) const {
    const Eigen::Matrix3d R_NED_B = RotationNedFromBody(Coning(), t_s);
    const Eigen::Vector3d field_B = R_NED_B.transpose() * field_NED_mG;
    MagnetometerResidualSample s;
    s.t_s = t_s;
    s.field_NED_mG = field_NED_mG;
    if (output == MagnetometerOutput::kVolts) {
      std::array<bool, 3> saturated{};
      const std::array<VendorCurve, 3> curves{VendorCurve::Figure19(), VendorCurve::Figure19(),
                                              VendorCurve::Figure19()};
      s.measured = MagnetometerVolts(mag, curves, field_B, t_s, &saturated);
      EXPECT_FALSE(saturated[0] || saturated[1] || saturated[2]) << "test truth saturates at " << t_s;
    } else {
      s.measured = MagnetometerFieldMg(mag, field_B, t_s);
    }
    return s;
  }
  template <int K>
  std::array<MagnetometerResidualSample, K> Samples(double t0_s, MagnetometerOutput output) const {
    std::array<MagnetometerResidualSample, K> out;
    for (int i = 0; i < K; ++i) out[static_cast<std::size_t>(i)] = Sample(t0_s + i / kSampleRateHz, output);
    return out;
  }
};

struct Blocks {
  std::array<double, 3> L_NED;
  std::array<double, 5> motion;
  std::array<double, 9> bias, induced;
  std::array<double, 7> motor;
  std::vector<double*> Pointers() { return {L_NED.data(), motion.data(), bias.data(), induced.data(), motor.data()}; }
};

Blocks TruthBlocks(const Truth& truth) {
  return Blocks{truth.L_NED, truth.motion, truth.cal.bias, truth.cal.induced, truth.cal.motor};
}

// A random point near the truth (L stays unit: it lives on the sphere).
Blocks RandomBlocks(const Truth& truth, std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Blocks b = TruthBlocks(truth);
  Eigen::Vector3d L(b.L_NED[0] + 0.05 * n(rng), b.L_NED[1] + 0.05 * n(rng), b.L_NED[2] + 0.05 * n(rng));
  L.normalize();
  b.L_NED = {L(0), L(1), L(2)};
  b.motion[0] += 0.02 * n(rng);
  b.motion[1] *= 1.0 + 0.01 * n(rng);
  b.motion[2] *= 1.0 + 0.001 * n(rng);
  b.motion[3] += 0.1 * n(rng);
  b.motion[4] += 0.1 * n(rng);
  for (double& v : b.bias) v += 1.0 * n(rng) * 1e-2 * (std::abs(v) + 1.0);
  for (double& v : b.induced) v += 0.003 * n(rng);
  for (int i = 0; i < 3; ++i) b.motor[i] += 2.0 * n(rng);
  for (int i = 3; i < 6; ++i) b.motor[i] += 0.2 * n(rng);
  b.motor[6] += 0.1 * n(rng);
  return b;
}

// Evaluate with residuals and Jacobians pre-filled with NaN (row-major Jacobians).
struct Evaluation {
  Eigen::VectorXd r;
  std::vector<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J;
};
Evaluation Evaluate(const ceres::CostFunction& cost, Blocks& blocks) {
  Evaluation e;
  e.r = Eigen::VectorXd::Constant(cost.num_residuals(), kNaN);
  std::vector<double*> jac;
  for (int size : cost.parameter_block_sizes()) {
    e.J.emplace_back(cost.num_residuals(), size);
    e.J.back().setConstant(kNaN);
  }
  for (auto& j : e.J) jac.push_back(j.data());
  const std::vector<double*> params = blocks.Pointers();
  EXPECT_TRUE(cost.Evaluate(params.data(), e.r.data(), jac.data()));
  return e;
}

template <MagnetometerOutput kOutput>
struct OutputTag {
  static constexpr MagnetometerOutput value = kOutput;
};
template <typename Tag>
class MagnetometerResidualTest : public ::testing::Test {};
using Outputs = ::testing::Types<OutputTag<MagnetometerOutput::kVolts>, OutputTag<MagnetometerOutput::kFieldMg>>;
TYPED_TEST_SUITE(MagnetometerResidualTest, Outputs);

TYPED_TEST(MagnetometerResidualTest, ZeroAtTruthWithFiniteJacobians) {
  constexpr MagnetometerOutput out = TypeParam::value;
  const Truth truth;
  const auto constants = truth.Constants(out);
  for (double t0 : {98.0, 100.0, 101.7}) {
    const auto samples = truth.Samples<16>(t0, out);
    std::unique_ptr<ceres::CostFunction> cost(MagnetometerBatchResidual<16, out>::CreateWeighted(samples, constants));
    Blocks blocks = TruthBlocks(truth);
    const Evaluation e = Evaluate(*cost, blocks);
    ASSERT_EQ(e.r.size(), 48);
    EXPECT_LT(e.r.cwiseAbs().maxCoeff(), 1e-7) << "t0 = " << t0;
    for (const auto& J : e.J) EXPECT_TRUE(J.allFinite());
    // The residual is not blind: the spin-phase column is large (tens of sigma per rad).
    EXPECT_GT(e.J[1].col(4).norm(), 100.0);
  }
}

TYPED_TEST(MagnetometerResidualTest, GradientCheckerAtSeededRandomPoints) {
  constexpr MagnetometerOutput out = TypeParam::value;
  const Truth truth;
  std::mt19937_64 rng(20240611);
  const auto samples = truth.Samples<4>(99.3, out);
  std::unique_ptr<ceres::CostFunction> cost(
      MagnetometerBatchResidual<4, out>::CreateWeighted(samples, truth.Constants(out)));
  ceres::SphereManifold<3> sphere;
  const std::vector<const ceres::Manifold*> manifolds{&sphere, nullptr, nullptr, nullptr, nullptr};
  ceres::NumericDiffOptions options;
  // The checker uses Ridders' method; its default first step (1% of f0 = 0.5 Hz) turns the motor
  // phase by ~30 rad over the 10 s lever arm and aliases. Start at 1e-5 relative instead.
  options.ridders_relative_initial_step_size = 1e-5;
  const ceres::GradientChecker checker(cost.get(), &manifolds, options);
  for (int trial = 0; trial < 5; ++trial) {
    Blocks b = RandomBlocks(truth, rng);
    const std::vector<double*> params = b.Pointers();
    ceres::GradientChecker::ProbeResults results;
    // The vendor curve is C1 only (PCHIP: the second derivative jumps at the table nodes), which
    // limits the numeric reference to ~1e-5 relative; the smooth mG chain is held to 1e-6.
    const double precision = out == MagnetometerOutput::kVolts ? 1e-4 : 1e-6;
    EXPECT_TRUE(checker.Probe(params.data(), precision, &results)) << results.error_log;
  }
}

TYPED_TEST(MagnetometerResidualTest, BatchOfSixteenEqualsSixteenSingles) {
  constexpr MagnetometerOutput out = TypeParam::value;
  const Truth truth;
  const auto constants = truth.Constants(out);
  auto samples = truth.Samples<16>(100.2, out);
  samples[3].weight = 0.7;  // IRLS weight
  std::unique_ptr<ceres::CostFunction> batch(MagnetometerBatchResidual<16, out>::CreateWeighted(samples, constants));
  std::mt19937_64 rng(7);
  Blocks b = RandomBlocks(truth, rng);
  const Evaluation eb = Evaluate(*batch, b);
  EXPECT_GT(eb.r.norm(), 1.0);  // away from the truth
  for (int i = 0; i < 16; ++i) {
    const std::array<MagnetometerResidualSample, 1> one{samples[static_cast<std::size_t>(i)]};
    std::unique_ptr<ceres::CostFunction> single(MagnetometerBatchResidual<1, out>::CreateWeighted(one, constants));
    const Evaluation es = Evaluate(*single, b);
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(eb.r(3 * i + j), es.r(j), 1e-12 * (1.0 + std::abs(es.r(j))));
      for (std::size_t k = 0; k < eb.J.size(); ++k) {
        EXPECT_TRUE((eb.J[k].row(3 * i + j) - es.J[k].row(j)).norm() <= 1e-10 * (1.0 + es.J[k].row(j).norm()))
            << "sample " << i << " axis " << j << " block " << k;
      }
    }
  }
}

TYPED_TEST(MagnetometerResidualTest, WeightZeroRemovesTheSample) {
  constexpr MagnetometerOutput out = TypeParam::value;
  const Truth truth;
  const auto constants = truth.Constants(out);
  auto samples = truth.Samples<16>(100.5, out);
  std::unique_ptr<ceres::CostFunction> full(MagnetometerBatchResidual<16, out>::CreateWeighted(samples, constants));
  samples[5].weight = 0.0;
  samples[5].measured = Eigen::Vector3d(kNaN, 99.0, kNaN);  // a spike / dropped word: ignored
  std::unique_ptr<ceres::CostFunction> cut(MagnetometerBatchResidual<16, out>::CreateWeighted(samples, constants));
  std::mt19937_64 rng(11);
  Blocks b = RandomBlocks(truth, rng);
  const Evaluation ef = Evaluate(*full, b), ec = Evaluate(*cut, b);
  for (int row = 0; row < 48; ++row) {
    if (row / 3 == 5) {
      EXPECT_EQ(ec.r(row), 0.0);
      EXPECT_NE(ef.r(row), 0.0);
      for (const auto& J : ec.J) EXPECT_EQ(J.row(row).norm(), 0.0);
    } else {
      EXPECT_EQ(ec.r(row), ef.r(row));
      for (std::size_t k = 0; k < ec.J.size(); ++k) EXPECT_EQ((ec.J[k].row(row) - ef.J[k].row(row)).norm(), 0.0);
    }
  }
  // A NaN with weight > 0 is an input error, not a silent NaN cost.
  samples[5].weight = 1.0;
  EXPECT_THROW((MagnetometerBatchResidual<16, out>::CreateWeighted(samples, constants)), InputError);
}

TYPED_TEST(MagnetometerResidualTest, DoubleEqualsJetValueAndSigmaScales) {
  constexpr MagnetometerOutput out = TypeParam::value;
  const Truth truth;
  const auto constants = truth.Constants(out);
  const auto samples = truth.Samples<3>(101.0, out);
  std::mt19937_64 rng(3);
  Blocks b = RandomBlocks(truth, rng);
  const MagnetometerBatchResidual<3, out> functor(samples, constants);
  std::array<double, 9> error_double;
  error_double.fill(kNaN);
  ASSERT_TRUE(functor(b.L_NED.data(), b.motion.data(), b.bias.data(), b.induced.data(), b.motor.data(),
                      error_double.data()));
  std::unique_ptr<ceres::CostFunction> cost(MagnetometerBatchResidual<3, out>::CreateWeighted(samples, constants));
  const Evaluation e = Evaluate(*cost, b);  // Jets inside
  for (int row = 0; row < 9; ++row) {
    ASSERT_TRUE(std::isfinite(error_double[static_cast<std::size_t>(row)]));
    EXPECT_NEAR(e.r(row), error_double[static_cast<std::size_t>(row)] / constants.sigma(row % 3),
                1e-12 * (1.0 + std::abs(e.r(row))));
  }
}

// Independent check of the batched rotation: the volts of a random point computed directly with the
// models (RotationNedFromBody, MagnetometerVolts) equal the functor's prediction.
TEST(MagnetometerResidual, PredictionEqualsModelChainAtRandomPoint) {
  const Truth truth;
  std::mt19937_64 rng(5);
  Blocks b = RandomBlocks(truth, rng);
  Truth other = truth;  // the same truth but with the random point's parameters
  other.L_NED = b.L_NED;
  other.motion = b.motion;
  for (int i = 0; i < 3; ++i) {
    other.mag.bias.c0_mG(i) = b.bias[i];
    other.mag.bias.c1_mG_per_s(i) = b.bias[3 + i];
    other.mag.bias.c2_mG_per_s2(i) = b.bias[6 + i];
    other.mag.motor.amplitude_mG(i) = b.motor[i];
    other.mag.motor.phase_rad(i) = b.motor[3 + i];
  }
  for (int k = 0; k < 9; ++k) other.mag.induced(k / 3, k % 3) = b.induced[k];
  other.mag.motor.frequency_hz = b.motor[6];
  const auto samples_other = other.Samples<8>(98.9, MagnetometerOutput::kVolts);
  auto samples = samples_other;
  for (auto& s : samples) s.measured.setZero();  // error = prediction
  const MagnetometerVoltsResidual<8> functor(samples, truth.Constants(MagnetometerOutput::kVolts));
  std::array<double, 24> error;
  error.fill(kNaN);
  functor(b.L_NED.data(), b.motion.data(), b.bias.data(), b.induced.data(), b.motor.data(), error.data());
  for (int i = 0; i < 8; ++i)
    for (int j = 0; j < 3; ++j)
      EXPECT_NEAR(error[static_cast<std::size_t>(3 * i + j)], samples_other[static_cast<std::size_t>(i)].measured(j),
                  1e-12);
}

TEST(MagnetometerResidual, BadInputThrows) {
  const Truth truth;
  auto constants = truth.Constants(MagnetometerOutput::kVolts);
  auto samples = truth.Samples<2>(100.0, MagnetometerOutput::kVolts);
  samples[1].weight = -1.0;
  EXPECT_THROW(MagnetometerVoltsResidual<2>::CreateWeighted(samples, constants), InputError);
  samples[1].weight = 1.0;
  constants.sigma(1) = 0.0;
  EXPECT_THROW(MagnetometerVoltsResidual<2>::CreateWeighted(samples, constants), InputError);
  constants = truth.Constants(MagnetometerOutput::kVolts);
  constants.curves.reset();
  EXPECT_THROW(MagnetometerVoltsResidual<2>::CreateWeighted(samples, constants), InputError);
  EXPECT_NO_THROW(delete MagnetometerFieldResidual<2>::CreateWeighted(samples, constants));
}

// Cost of one residual + Jacobian evaluation per sample, K = 1 versus K = 16 (autodiff). Asserts the
// two give the same cost; prints the timing (recorded as test properties).
TEST(MagnetometerResidual, TimingPerSampleK1VersusK16) {
  const Truth truth;
  const auto constants = truth.Constants(MagnetometerOutput::kVolts);
  const auto samples = truth.Samples<16>(100.0, MagnetometerOutput::kVolts);
  std::unique_ptr<ceres::CostFunction> batch(MagnetometerVoltsResidual<16>::CreateWeighted(samples, constants));
  std::vector<std::unique_ptr<ceres::CostFunction>> singles;
  for (const auto& s : samples)
    singles.emplace_back(MagnetometerVoltsResidual<1>::CreateWeighted(std::array<MagnetometerResidualSample, 1>{s}, constants));
  std::mt19937_64 rng(1);
  Blocks b = RandomBlocks(truth, rng);
  const std::vector<double*> params = b.Pointers();
  std::vector<double> r(48), j0(48 * 3), j1(48 * 5), j2(48 * 9), j3(48 * 9), j4(48 * 7);
  double* jac[5] = {j0.data(), j1.data(), j2.data(), j3.data(), j4.data()};
  // Process CPU time, not wall time: the machine is shared, and a descheduled test should not look slow.
  auto cpu_ns = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return 1e9 * static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec);
  };
  const int repeats = 300;
  double sum_batch = 0.0, sum_single = 0.0;
  const double t0 = cpu_ns();
  for (int k = 0; k < repeats; ++k) {
    batch->Evaluate(params.data(), r.data(), jac);
    for (int i = 0; i < 48; ++i) sum_batch += r[static_cast<std::size_t>(i)] * r[static_cast<std::size_t>(i)];
  }
  const double t1 = cpu_ns();
  for (int k = 0; k < repeats; ++k) {
    for (const auto& c : singles) {
      c->Evaluate(params.data(), r.data(), jac);
      for (int i = 0; i < 3; ++i) sum_single += r[static_cast<std::size_t>(i)] * r[static_cast<std::size_t>(i)];
    }
  }
  const double t2 = cpu_ns();
  const double ns_batch = (t1 - t0) / (repeats * 16.0);
  const double ns_single = (t2 - t1) / (repeats * 16.0);
  std::cout << "magnetometer residual + Jacobian per sample: K=16 " << ns_batch << " ns, K=1 " << ns_single
            << " ns CPU (ratio " << ns_single / ns_batch << ")\n";
  ::testing::Test::RecordProperty("ns_per_sample_K16", std::to_string(ns_batch));
  ::testing::Test::RecordProperty("ns_per_sample_K1", std::to_string(ns_single));
  EXPECT_NEAR(sum_batch, sum_single, 1e-9 * sum_single);
  EXPECT_GT(sum_single, 0.0);
}

// The analytic-chain cost (MagnetometerBatchCost) against autodiff through the weighted functor,
// at random points: volts plain and dithered, calibrated mG; a weight-0 and a half-weight sample.
template <MagnetometerOutput kOutput>
void CompareAnalyticWithAutodiff(double dither_mG, std::uint64_t seed) {
  const Truth truth;
  auto constants = truth.Constants(kOutput);
  constants.dither_amplitude_mG = Eigen::Vector3d(dither_mG, 0.7 * dither_mG, 1.3 * dither_mG);
  auto samples = truth.Samples<8>(100.0, kOutput);
  samples[2].weight = 0.0;
  samples[2].measured.setConstant(kNaN);  // ignored at weight 0
  samples[5].weight = 0.5;
  MagnetometerBatchCost<8, kOutput> analytic(samples, constants);
  std::unique_ptr<ceres::CostFunction> autodiff(MagnetometerBatchResidual<8, kOutput>::CreateWeighted(samples, constants));
  std::mt19937_64 rng(seed);
  for (int trial = 0; trial < 5; ++trial) {
    Blocks b = RandomBlocks(truth, rng);
    const std::vector<double*> params = b.Pointers();
    const int sizes[5] = {3, 5, 9, 9, 7};
    std::vector<std::vector<double>> ja(5), jd(5);
    double* pa[5];
    double* pd[5];
    for (int k = 0; k < 5; ++k) {
      ja[k].assign(static_cast<size_t>(24 * sizes[k]), kNaN);
      jd[k].assign(static_cast<size_t>(24 * sizes[k]), kNaN);
      pa[k] = ja[k].data();
      pd[k] = jd[k].data();
    }
    std::vector<double> ra(24, kNaN), rd(24, kNaN), r0(24, kNaN);
    ASSERT_TRUE(analytic.Evaluate(params.data(), r0.data(), nullptr));
    ASSERT_TRUE(analytic.Evaluate(params.data(), ra.data(), pa));
    ASSERT_TRUE(autodiff->Evaluate(params.data(), rd.data(), pd));
    double scale = 0.0;
    for (int i = 0; i < 24; ++i) {
      EXPECT_NEAR(ra[i], rd[i], 1e-12 * (1.0 + std::abs(rd[i]))) << "row " << i;
      EXPECT_NEAR(r0[i], ra[i], 1e-12 * (1.0 + std::abs(ra[i]))) << "row " << i;  // the same but for rounding
      scale = std::max(scale, std::abs(rd[i]));
    }
    EXPECT_GT(scale, 1.0);  // away from the truth
    for (int k = 0; k < 5; ++k) {
      double jscale = 0.0;
      for (double v : jd[k]) jscale = std::max(jscale, std::abs(v));
      EXPECT_GT(jscale, 0.0) << "block " << k;
      for (size_t j = 0; j < jd[k].size(); ++j)
        EXPECT_NEAR(ja[k][j], jd[k][j], 1e-10 * jscale) << "block " << k << " entry " << j;
    }
    for (int k = 0; k < 5; ++k)  // the weight-0 sample's rows
      for (int row = 6; row < 9; ++row)
        for (int c = 0; c < sizes[k]; ++c) EXPECT_EQ(ja[k][static_cast<size_t>(row * sizes[k] + c)], 0.0);
  }
}

TEST(MagnetometerBatchCost, EqualsAutodiffVolts) { CompareAnalyticWithAutodiff<MagnetometerOutput::kVolts>(0.0, 11); }
TEST(MagnetometerBatchCost, EqualsAutodiffDitheredVolts) {
  CompareAnalyticWithAutodiff<MagnetometerOutput::kVolts>(4.0, 12);
}
TEST(MagnetometerBatchCost, EqualsAutodiffFieldMg) { CompareAnalyticWithAutodiff<MagnetometerOutput::kFieldMg>(0.0, 13); }

TEST(MagnetometerBatchCost, BadInputThrows) {
  const Truth truth;
  auto constants = truth.Constants(MagnetometerOutput::kVolts);
  auto samples = truth.Samples<2>(100.0, MagnetometerOutput::kVolts);
  samples[1].weight = -1.0;
  EXPECT_THROW((MagnetometerBatchCost<2>(samples, constants)), InputError);
  samples[1].weight = 1.0;
  constants.sigma(1) = 0.0;
  EXPECT_THROW((MagnetometerBatchCost<2>(samples, constants)), InputError);
}

// ---- End to end: 4 s of noiseless volts + lunar readouts, perturbed motion and L, solved. ----

TEST(JointSolve, RecoversPerturbedSegmentFromVoltsAndReadouts) {
  const Truth truth;
  const double t_begin = 98.0, t_end = 102.0;
  const auto constants = truth.Constants(MagnetometerOutput::kVolts);
  // Lunar sensor: lambda 90 deg, mu 0; the Moon at elevation 25 deg, azimuth 130 deg (NEU).
  const Eigen::Vector3d moon_N = UnitNFromElAz(25.0 * kDegToRad, 130.0 * kDegToRad);
  const Eigen::Vector3d moon_NED = NedFromNeu<double>(moon_N);
  const double clock_true_s = 0.002;
  const LunarSensor sensor;
  LunarEventOptions options;
  options.spin_period_s = 2.0 * kPi / (truth.motion[2] + truth.motion[1] * std::cos(truth.motion[0]));
  const auto readouts = sensor.FindReadouts([&](double t) { return RotationNedFromBody(truth.Coning(), t); },
                                            [&](double) { return moon_N; }, t_begin, t_end, options);
  ASSERT_GE(readouts.size(), 20u);

  Blocks b = TruthBlocks(truth);
  std::array<double, 1> clock{clock_true_s}, lunar_mu{0.0};
  // Perturb: 0.1% rates, 1 deg phases and cone, L by 1 deg, clock by 1 ms.
  b.motion[0] += 1.0 * kDegToRad;
  b.motion[1] *= 1.001;
  b.motion[2] *= 1.001;
  b.motion[3] += 1.0 * kDegToRad;
  b.motion[4] += 1.0 * kDegToRad;
  const Eigen::Vector3d L0(truth.L_NED[0], truth.L_NED[1], truth.L_NED[2]);
  const Eigen::Vector3d L_start =
      Eigen::AngleAxisd(1.0 * kDegToRad, L0.cross(Eigen::Vector3d::UnitX()).normalized()) * L0;
  b.L_NED = {L_start(0), L_start(1), L_start(2)};
  clock[0] += 0.001;

  ceres::Problem problem;
  const int n = static_cast<int>(std::round((t_end - t_begin) * kSampleRateHz));
  int batches = 0;
  for (int k = 0; k + 16 <= n; k += 16, ++batches) {
    const auto samples = truth.Samples<16>(t_begin + k / kSampleRateHz, MagnetometerOutput::kVolts);
    problem.AddResidualBlock(MagnetometerVoltsResidual<16>::CreateWeighted(samples, constants), nullptr,
                             b.L_NED.data(), b.motion.data(), b.bias.data(), b.induced.data(), b.motor.data());
  }
  const double sigma_g = LunarReadoutResidual::SigmaG(truth.motion[2], 1e-3, 1e-3);
  for (const LunarReadout& r : readouts) {
    problem.AddResidualBlock(LunarReadoutResidual::Create(DiagonalNoise<1>::FromSigma(sigma_g),
                                                          r.t_s + clock_true_s, moon_NED, sensor.Params().lambda_rad,
                                                          truth.t_ref_s),
                             nullptr, b.L_NED.data(), b.motion.data(), clock.data(), lunar_mu.data());
  }
  problem.SetManifold(b.L_NED.data(), new ceres::SphereManifold<3>());
  for (double* p : {b.bias.data(), b.induced.data(), b.motor.data(), lunar_mu.data()})
    problem.SetParameterBlockConstant(p);

  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  solver.max_num_iterations = 50;
  solver.function_tolerance = 1e-14;
  solver.gradient_tolerance = 1e-14;
  solver.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  ASSERT_TRUE(summary.IsSolutionUsable()) << summary.FullReport();
  EXPECT_GT(batches, 80);

  const Eigen::Vector3d L_fit(b.L_NED[0], b.L_NED[1], b.L_NED[2]);
  EXPECT_LT(std::acos(std::min(1.0, L_fit.normalized().dot(L0))), 1e-6) << summary.BriefReport();
  EXPECT_NEAR(b.motion[0], truth.motion[0], 1e-7);
  EXPECT_NEAR(b.motion[1], truth.motion[1], 1e-7);
  EXPECT_NEAR(b.motion[2], truth.motion[2], 1e-7);
  EXPECT_NEAR(b.motion[3], truth.motion[3], 1e-6);
  EXPECT_NEAR(b.motion[4], truth.motion[4], 1e-6);
  EXPECT_NEAR(clock[0], clock_true_s, 1e-7);
  EXPECT_LT(summary.final_cost, 1e-12);
}

}  // namespace
}  // namespace spinaxis

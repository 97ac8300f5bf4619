// \brief Tests of `spinaxis eval`'s error statistics on a simulated truth and a known offset.
#include "estimator/evaluation.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "estimator/bundle.h"
#include "estimator/simulator.h"
#include "models/errors.h"
#include "models/frames.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

// A truth bundle (the clean cone preset, 30 s) written once for the whole suite.
class EvaluationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    truth_dir_ = (fs::temp_directory_path() / ("spinaxis_eval_truth_" + std::to_string(::getpid())))
                     .string();
    const SimulationResult sim =
        SimulateFile(std::string(SPINAXIS_SOURCE_DIR) + "/configs/sim/clean_cone.yaml", 5);
    WriteSimulation(sim, truth_dir_);
    truth_ = ReadTruthCsv(truth_dir_ + "/truth.csv");
  }
  static void TearDownTestSuite() { fs::remove_all(truth_dir_); }

  // A solution equal to the truth with the axis moved by d_el [rad] in elevation, and a
  // diagonal covariance sigma_each^2 per tangent component.
  std::string WriteOffsetSolution(const std::string& name, double d_el, double sigma_each) {
    const std::string dir = truth_dir_ + "_" + name;
    fs::create_directories(dir);
    AttitudeSolution sol;
    for (size_t i = 0; i < truth_.size(); i += 10) {
      const AttitudeSample& a = truth_[i];
      const Eigen::Matrix3d R =
          RotationNedFromAxisRoll(a.axis_el_rad + d_el, a.axis_az_rad, a.roll_rad);
      SolutionAttitudeRow row;
      row.attitude = AttitudeSampleFromRotation(a.t_s, R);
      row.cov_ee_rad2 = row.cov_aa_rad2 = sigma_each * sigma_each;
      row.cov_ea_rad2 = 0.0;
      row.sigma_axis_rad = std::sqrt(2.0) * sigma_each;
      sol.rows.push_back(row);
    }
    WriteAttitudeCsv(dir + "/attitude.csv", sol);
    return dir;
  }

  static std::string truth_dir_;
  static std::vector<AttitudeSample> truth_;
};
std::string EvaluationTest::truth_dir_;
std::vector<AttitudeSample> EvaluationTest::truth_;

TEST_F(EvaluationTest, TruthAgainstItselfHasZeroError) {
  const std::string dir = WriteOffsetSolution("zero", 0.0, DegToRad(0.1));
  const Evaluation ev = EvaluateSolution(truth_dir_, dir);
  EXPECT_GT(ev.window.epochs, 100u);
  EXPECT_LT(ev.window.axis_rms_deg, 1e-6);
  EXPECT_LT(ev.window.roll_rms_deg, 1e-6);
  EXPECT_NEAR(ev.window.chi2_below_95, 1.0, 1e-12);
  fs::remove_all(dir);
}

TEST_F(EvaluationTest, KnownOffsetIsMeasuredAndJudgedAgainstSigma) {
  const double d = DegToRad(0.2);
  // Honest sigma: the error is along elevation only, e^T P^-1 e = (0.2/0.2)^2 = 1 < 5.99.
  const std::string honest = WriteOffsetSolution("honest", d, DegToRad(0.2));
  const Evaluation ev = EvaluateSolution(truth_dir_, honest);
  EXPECT_NEAR(ev.window.axis_rms_deg, 0.2, 1e-3);
  EXPECT_NEAR(ev.window.axis_p95_deg, 0.2, 1e-3);
  EXPECT_NEAR(ev.window.sigma_rms_deg, 0.2 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(ev.window.chi2_below_95, 1.0, 1e-12);
  // Overconfident sigma (10x too small): chi2 = 100 everywhere.
  const std::string overconfident = WriteOffsetSolution("overconfident", d, DegToRad(0.02));
  const Evaluation bad = EvaluateSolution(truth_dir_, overconfident);
  EXPECT_NEAR(bad.window.chi2_below_95, 0.0, 1e-12);
  EXPECT_NEAR(bad.window.error_over_sigma, 0.2 / (0.02 * std::sqrt(2.0)), 1e-2);
  // The lunar pitch angle changes by at most the axis offset.
  EXPECT_LE(ev.window.lunar_pitch_max_deg, 0.2 + 1e-6);
  fs::remove_all(honest);
  fs::remove_all(overconfident);
}

TEST_F(EvaluationTest, MissingSolutionIsAnInputError) {
  EXPECT_THROW(EvaluateSolution(truth_dir_, truth_dir_ + "_nothing_here"), InputError);
}

}  // namespace
}  // namespace spinaxis

// \brief Tests of joint_detail::TangentCovariance (estimator/joint_data.h) on linear problems
// r = A x - b with a chosen A: the covariance (A^T A)^-1, the rank, the condition and the weakest
// directions against a dense eigendecomposition computed here from A, on dense, sparse,
// rank-deficient and large block-banded problems.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>
#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "estimator/joint_data.h"
#include "models/errors.h"

namespace spinaxis {
namespace {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// r = sum_k A_k x_k - b over its parameter blocks x_k (A_k: rows x size of block k).
class LinearCost : public ceres::CostFunction {
 public:
  LinearCost(std::vector<Eigen::MatrixXd> A, Eigen::VectorXd b) : A_(std::move(A)), b_(std::move(b)) {
    set_num_residuals(static_cast<int>(b_.size()));
    for (const Eigen::MatrixXd& a : A_) mutable_parameter_block_sizes()->push_back(static_cast<int>(a.cols()));
  }
  bool Evaluate(double const* const* x, double* residuals, double** jacobians) const override {
    const Eigen::Index m = b_.size();
    Eigen::Map<Eigen::VectorXd> r(residuals, m);
    r = -b_;
    for (size_t k = 0; k < A_.size(); ++k) {
      r += A_[k] * Eigen::Map<const Eigen::VectorXd>(x[k], A_[k].cols());
      if (jacobians != nullptr && jacobians[k] != nullptr)
        Eigen::Map<RowMatrix>(jacobians[k], m, A_[k].cols()) = A_[k];
    }
    return true;
  }

 private:
  std::vector<Eigen::MatrixXd> A_;
  Eigen::VectorXd b_;
};

// A linear least-squares problem assembled block by block, with the global Jacobian A (rows x
// all ambient columns) kept for the reference.
struct LinearProblem {
  std::vector<int> block_size;           // ambient sizes
  std::vector<int> block_col;            // first ambient column of each block in A
  std::vector<std::vector<double>> x;    // parameter values
  std::vector<std::vector<int>> residual_blocks;  // blocks of each residual
  std::vector<Eigen::MatrixXd> residual_A;        // rows x sum of its blocks' sizes
  int rows = 0, cols = 0;

  int AddBlock(int size) {
    block_size.push_back(size);
    block_col.push_back(cols);
    cols += size;
    x.emplace_back(size, 0.1);
    return static_cast<int>(block_size.size()) - 1;
  }
  void AddResidual(const std::vector<int>& blocks, const Eigen::MatrixXd& A) {
    residual_blocks.push_back(blocks);
    residual_A.push_back(A);
    rows += static_cast<int>(A.rows());
  }
  Eigen::MatrixXd GlobalA() const {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, cols);
    int r = 0;
    for (size_t i = 0; i < residual_A.size(); ++i) {
      int c = 0;
      for (int b : residual_blocks[i]) {
        A.block(r, block_col[b], residual_A[i].rows(), block_size[b]) += residual_A[i].middleCols(c, block_size[b]);
        c += block_size[b];
      }
      r += static_cast<int>(residual_A[i].rows());
    }
    return A;
  }
  // Builds the Ceres problem (x owned here; the problem must not outlive this object).
  std::unique_ptr<ceres::Problem> Build() {
    auto problem = std::make_unique<ceres::Problem>();
    for (size_t i = 0; i < residual_A.size(); ++i) {
      std::vector<Eigen::MatrixXd> parts;
      std::vector<double*> params;
      int c = 0;
      for (int b : residual_blocks[i]) {
        parts.push_back(residual_A[i].middleCols(c, block_size[b]));
        params.push_back(x[b].data());
        c += block_size[b];
      }
      problem->AddResidualBlock(new LinearCost(parts, Eigen::VectorXd::Ones(residual_A[i].rows())), nullptr,
                                params);
    }
    return problem;
  }
  double* Data(int b) { return x[b].data(); }
};

Eigen::MatrixXd RandomMatrix(std::mt19937* gen, int rows, int cols) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd A(rows, cols);
  for (int j = 0; j < cols; ++j)
    for (int i = 0; i < rows; ++i) A(i, j) = n(*gen);
  return A;
}

// The reference, from the free columns' Jacobian Af: eigendecomposition of the unit-diagonal
// S = D Af^T Af D, its pseudo-inverse (threshold 1e-12 relative), rank, condition, weakest text.
struct Reference {
  Eigen::MatrixXd covariance;
  int rank = 0;
  double condition = 0.0;
  Eigen::VectorXd lambda;  // ascending
  std::vector<std::string> weakest;
};

std::string WeakText(double lambda, Eigen::VectorXd v, const std::vector<std::string>& names) {
  int i1 = 0, i2 = 0;
  v.cwiseAbs().maxCoeff(&i1);
  if (v(i1) < 0) v = -v;  // the convention of TangentCovariance: largest component positive
  Eigen::VectorXd w = v.cwiseAbs();
  w(i1) = 0.0;
  w.maxCoeff(&i2);
  auto name = [&](int i) { return i < static_cast<int>(names.size()) ? names[i] : "column " + std::to_string(i); };
  char buf[200];
  std::snprintf(buf, sizeof buf, "eigenvalue %.3g: %s (%.2f), %s (%.2f)", lambda, name(i1).c_str(), v(i1),
                name(i2).c_str(), v(i2));
  return buf;
}

Reference ReferenceFromJacobian(const Eigen::MatrixXd& Af, const std::vector<std::string>& names) {
  const Eigen::SparseMatrix<double> As = Af.sparseView();
  const Eigen::MatrixXd JtJ = Eigen::MatrixXd(Eigen::SparseMatrix<double>(As.transpose() * As));
  const Eigen::VectorXd d = JtJ.diagonal().cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd S = d.asDiagonal() * JtJ * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(S);
  Reference ref;
  ref.lambda = eig.eigenvalues();
  const double lmax = ref.lambda.maxCoeff();
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(S.rows());
  for (int i = 0; i < S.rows(); ++i)
    if (ref.lambda(i) > 1e-12 * lmax) {
      inv(i) = 1.0 / ref.lambda(i);
      ++ref.rank;
    }
  ref.condition = lmax / std::max(ref.lambda(0), 1e-300);
  ref.covariance = d.asDiagonal() * eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose() *
                   d.asDiagonal();
  for (int i = 0; i < std::min<int>(3, S.rows()); ++i)
    ref.weakest.push_back(WeakText(ref.lambda(i), eig.eigenvectors().col(i), names));
  return ref;
}

// (Af^T Af)^-1 to about machine precision from an approximation X0: one step of iterative
// refinement X1 = X0 + X0 (I - N X0) with N = Af^T Af and the residual in long double (forming N
// in double alone costs about cond(S) x 1e-16 relative, which is 1e-8 here).
Eigen::MatrixXd RefinedInverse(const Eigen::MatrixXd& Af, const Eigen::MatrixXd& X0) {
  using MatrixL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  const Eigen::SparseMatrix<long double> Al = Eigen::SparseMatrix<double>(Af.sparseView()).cast<long double>();
  const Eigen::SparseMatrix<long double> N = Al.transpose() * Al;
  const MatrixL R = MatrixL::Identity(X0.rows(), X0.cols()) - N * X0.cast<long double>();
  return X0 + X0 * R.cast<double>();
}

// Largest |C(i,j) - R(i,j)| / sqrt(R(i,i) R(j,j)) (error relative to the sigmas).
double RelativeCovarianceError(const Eigen::MatrixXd& C, const Eigen::MatrixXd& R) {
  double e = 0.0;
  for (int j = 0; j < R.cols(); ++j)
    for (int i = 0; i < R.rows(); ++i)
      e = std::max(e, std::abs(C(i, j) - R(i, j)) / std::sqrt(R(i, i) * R(j, j)));
  return e;
}

std::vector<std::string> ColumnNames(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back(std::string("p").append(std::to_string(i)));
  return names;
}

// True when text names column `name` with a component of +-0.71 (an equal pair).
bool NamesHalfPair(const std::string& text, const std::string& name) {
  return text.find(name + " (0.71)") != std::string::npos || text.find(name + " (-0.71)") != std::string::npos;
}

// A dense problem: 40 rows, free blocks of 3, 3 (second ambient coordinate held by a
// SubsetManifold: tangent 2) and 4, one constant block of 2 that the covariance must ignore;
// column scales from 1e-3 to 1e3.
struct DenseCase {
  LinearProblem lp;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<double*> free_blocks, constant_blocks;
  Eigen::MatrixXd Af;  // tangent Jacobian of the free blocks
};

void MakeDense(DenseCase* c, bool duplicate_column) {
  std::mt19937 gen(7);
  const int a = c->lp.AddBlock(3), m = c->lp.AddBlock(3), e = c->lp.AddBlock(4), k = c->lp.AddBlock(2);
  Eigen::MatrixXd A = RandomMatrix(&gen, 40, 12);
  const double scales[12] = {1e-3, 1.0, 30.0, 1e3, 0.2, 5.0, 1.0, 1e-2, 7.0, 0.5, 1.0, 2.0};
  for (int j = 0; j < 12; ++j) A.col(j) *= scales[j];
  if (duplicate_column) A.col(8) = A.col(1);  // e's third column equals a's second
  c->lp.AddResidual({a, m, e, k}, A);
  c->problem = c->lp.Build();
  c->problem->SetManifold(c->lp.Data(m), new ceres::SubsetManifold(3, {1}));
  c->free_blocks = {c->lp.Data(a), c->lp.Data(m), c->lp.Data(e)};
  c->constant_blocks = {c->lp.Data(k)};
  const Eigen::MatrixXd G = c->lp.GlobalA();
  c->Af.resize(G.rows(), 9);
  c->Af << G.leftCols(3), G.col(3), G.col(5), G.middleCols(6, 4);
}

// A full-rank problem of global Jacobian Af: the covariance is (Af^T Af)^-1 and the
// observability (rank, condition, weakest directions) the dense reference's.
void ExpectInverseAndReferenceObservability(const Eigen::MatrixXd& cov, const Observability& obs,
                                            const Eigen::MatrixXd& Af, const std::vector<std::string>& names) {
  const int n = static_cast<int>(Af.cols());
  ASSERT_EQ(cov.rows(), n);
  EXPECT_LT(RelativeCovarianceError(cov, (Af.transpose() * Af).inverse()), 1e-9);
  const Reference ref = ReferenceFromJacobian(Af, names);
  EXPECT_EQ(obs.tangent_size, n);
  EXPECT_EQ(obs.rank, n);
  EXPECT_NEAR(obs.condition, ref.condition, 1e-8 * ref.condition);
  EXPECT_EQ(obs.weakest, ref.weakest);
}

TEST(TangentCovariance, DenseProblemGivesTheInverseOfAtAAndTheReferenceObservability) {
  DenseCase c;
  MakeDense(&c, false);
  const std::vector<std::string> names = ColumnNames(9);
  Observability obs;
  const Eigen::MatrixXd cov =
      joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, c.constant_blocks, names, &obs);
  ExpectInverseAndReferenceObservability(cov, obs, c.Af, names);
}

TEST(TangentCovariance, DuplicatedColumnGivesRankNMinusOneAndTheEigenPseudoInverse) {
  DenseCase c;
  MakeDense(&c, true);
  const std::vector<std::string> names = ColumnNames(9);
  Observability obs;
  const Eigen::MatrixXd cov =
      joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, c.constant_blocks, names, &obs);
  const Reference ref = ReferenceFromJacobian(c.Af, names);
  ASSERT_EQ(ref.rank, 8);
  EXPECT_EQ(obs.rank, 8);
  EXPECT_TRUE(cov.allFinite());
  EXPECT_TRUE(std::isfinite(obs.condition));
  EXPECT_GT(obs.condition, 1e12);
  EXPECT_LT(RelativeCovarianceError(cov, ref.covariance), 1e-9);
  // The unobservable direction is the duplicated pair: a's second (p1) against e's third (p7).
  ASSERT_EQ(obs.weakest.size(), 3u);
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p1")) << obs.weakest[0];
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p7")) << obs.weakest[0];
  EXPECT_EQ(obs.weakest[1], ref.weakest[1]);
  EXPECT_EQ(obs.weakest[2], ref.weakest[2]);
}

// A sparse problem: 15 blocks of 3 each seen by their own residual with a shared border block of
// 2 (block diagonal plus a dense border, as the pieces and the calibration of the joint problem).
struct SparseCase {
  LinearProblem lp;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<double*> free_blocks;
  Eigen::MatrixXd Af;
};

// duplicate_column: block 6's third column is its second plus duplicate_noise x N(0, 1).
void MakeSparse(SparseCase* c, bool duplicate_column, double duplicate_noise = 0.0) {
  std::mt19937 gen(11);
  std::vector<int> blocks;
  for (int i = 0; i < 15; ++i) blocks.push_back(c->lp.AddBlock(3));
  const int border = c->lp.AddBlock(2);
  for (int i = 0; i < 15; ++i) {
    Eigen::MatrixXd A = RandomMatrix(&gen, 8, 5);
    A.col(0) *= std::pow(10.0, (i % 5) - 2);  // scales 1e-2 .. 1e2
    A.rightCols(2) *= 0.3;
    if (duplicate_column && i == 6) A.col(2) = A.col(1) + duplicate_noise * RandomMatrix(&gen, 8, 1);
    c->lp.AddResidual({blocks[i], border}, A);
  }
  c->problem = c->lp.Build();
  for (int b : blocks) c->free_blocks.push_back(c->lp.Data(b));
  c->free_blocks.push_back(c->lp.Data(border));
  c->Af = c->lp.GlobalA();
}

TEST(TangentCovariance, SparseProblemGivesTheInverseOfAtAAndTheReferenceObservability) {
  SparseCase c;
  MakeSparse(&c, false);
  const std::vector<std::string> names = ColumnNames(40);  // fewer than 47: "column i" past them
  Observability obs;
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, names, &obs);
  ASSERT_EQ(cov.rows(), 47);
  EXPECT_LT((cov - cov.transpose()).cwiseAbs().maxCoeff(), 1e-12 * cov.cwiseAbs().maxCoeff());
  ExpectInverseAndReferenceObservability(cov, obs, c.Af, names);
}

TEST(TangentCovariance, SparseDuplicatedColumnFallsBackToThePseudoInverse) {
  SparseCase c;
  MakeSparse(&c, true);
  const std::vector<std::string> names = ColumnNames(47);
  Observability obs;
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, names, &obs);
  const Reference ref = ReferenceFromJacobian(c.Af, names);
  ASSERT_EQ(ref.rank, 46);
  EXPECT_EQ(obs.rank, 46);
  EXPECT_TRUE(cov.allFinite());
  EXPECT_LT(RelativeCovarianceError(cov, ref.covariance), 1e-9);
  ASSERT_EQ(obs.weakest.size(), 3u);
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p19")) << obs.weakest[0];  // block 6, columns 1, 2
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p20")) << obs.weakest[0];
}

TEST(TangentCovariance, NearlyDuplicatedColumnBelowTheThresholdIsRankDeficient) {
  // The Cholesky succeeds (lambda_min about 1e-14 lambda_max), the rank test sends it to the
  // eigendecomposition: rank n - 1 and the pseudo-inverse without that direction.
  SparseCase c;
  MakeSparse(&c, true, 1e-7);
  const std::vector<std::string> names = ColumnNames(47);
  Observability obs;
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, names, &obs);
  const Reference ref = ReferenceFromJacobian(c.Af, names);
  ASSERT_EQ(ref.rank, 46);
  EXPECT_GT(ref.lambda(0), 0.0);
  EXPECT_EQ(obs.rank, 46);
  EXPECT_TRUE(cov.allFinite());
  EXPECT_LT(RelativeCovarianceError(cov, ref.covariance), 1e-9);
  EXPECT_GT(obs.condition, 1e12);  // lambda_min is at the rounding level of forming J^T J
}

TEST(TangentCovariance, AParameterBlockAloneIsExactAndEmptyIsHandled) {
  // Tangent size 2 (< the block of 6 vectors and < 3 weakest directions).
  LinearProblem lp;
  const int b = lp.AddBlock(2);
  Eigen::MatrixXd A(3, 2);
  A << 2.0, 0.0, 1.0, 1.0, 0.0, 3.0;
  lp.AddResidual({b}, A);
  auto problem = lp.Build();
  Observability obs;
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(problem.get(), {lp.Data(b)}, {}, {"u", "v"}, &obs);
  EXPECT_LT(RelativeCovarianceError(cov, (A.transpose() * A).inverse()), 1e-12);
  EXPECT_EQ(obs.rank, 2);
  EXPECT_EQ(obs.weakest.size(), 2u);
  const Reference ref = ReferenceFromJacobian(A, {"u", "v"});
  EXPECT_EQ(obs.weakest, ref.weakest);
  EXPECT_NEAR(obs.condition, ref.condition, 1e-10 * ref.condition);

  Observability none;
  const Eigen::MatrixXd empty = joint_detail::TangentCovariance(problem.get(), {}, {lp.Data(b)}, {}, &none);
  EXPECT_EQ(empty.rows(), 0);
  EXPECT_EQ(none.tangent_size, 0);
  EXPECT_EQ(none.rank, 0);
  EXPECT_TRUE(none.weakest.empty());
}

// The shape of the dynamic stage's problem: 163 nodes of 7 (block tridiagonal: each residual sees
// two neighbouring nodes) and a dense border of 23 (calibration, aero) seen by every residual:
// 1164 columns. Three near-collinear column groups make three distinct weak directions
// (scaled eigenvalues about 1e-8, 1e-7, 1e-6), the rest is well conditioned.
struct BandedCase {
  LinearProblem lp;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<double*> free_blocks;
  Eigen::MatrixXd Af;
};

void MakeBanded(BandedCase* c, bool duplicate_column) {
  constexpr int kNodes = 163, kBorder = 23, kRows = 40;
  std::mt19937 gen(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  auto near = [&](double level) {
    Eigen::VectorXd g(kRows);
    for (int r = 0; r < kRows; ++r) g(r) = level * noise(gen);
    return g;
  };
  std::vector<int> nodes;
  for (int i = 0; i < kNodes; ++i) nodes.push_back(c->lp.AddBlock(7));
  const int border = c->lp.AddBlock(kBorder);
  for (int i = 0; i < kNodes; ++i) {
    const bool last = i + 1 == kNodes;
    const int node_cols = last ? 7 : 14;
    Eigen::MatrixXd A = RandomMatrix(&gen, kRows, node_cols + kBorder);
    // Every relation holds in all rows of a column (both residuals that see a node).
    for (int node = i, off = 0; off < node_cols; ++node, off += 7) {
      A.col(off + 0) *= 1e3;  // column scales the diagonal scaling must remove
      A.col(off + 3) *= 1e-2;
      if (node == 20) A.col(off + 6) = 1e-3 * A.col(off + 0) + 0.5 * A.col(off + 1) + near(3e-4);
      if (node == 90) A.col(off + 4) = A.col(off + 2) - 30.0 * A.col(off + 3) + near(1e-3);
      if (duplicate_column && node == 51) A.col(off + 2) = A.col(off + 1);
    }
    auto B = A.rightCols(kBorder);
    B *= 0.05;
    B.col(3) = 0.7 * B.col(4) + 0.2 * B.col(5) + near(0.05 * 3e-3);
    if (last)
      c->lp.AddResidual({nodes[i], border}, A);
    else
      c->lp.AddResidual({nodes[i], nodes[i + 1], border}, A);
  }
  c->problem = c->lp.Build();
  for (int b : nodes) c->free_blocks.push_back(c->lp.Data(b));
  c->free_blocks.push_back(c->lp.Data(border));
  c->Af = c->lp.GlobalA();
}

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

TEST(TangentCovariance, LargeBlockBandedProblemAgreesWithTheEigendecomposition) {
  BandedCase c;
  MakeBanded(&c, false);
  const int n = static_cast<int>(c.Af.cols());
  ASSERT_EQ(n, 1164);
  const std::vector<std::string> names = ColumnNames(n);
  Observability obs;
  auto t0 = std::chrono::steady_clock::now();
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, names, &obs);
  const double fast_s = Seconds(t0);

  t0 = std::chrono::steady_clock::now();
  const Reference ref = ReferenceFromJacobian(c.Af, names);  // J^T J, scaling, eigen, pseudo-inverse
  const double eigen_s = Seconds(t0);  // its J^T J is a sparse product: the eigendecomposition dominates
  std::cout << "[ timing ] TangentCovariance (fast path, incl. Evaluate and J^T J): " << fast_s
            << " s; reference dense eigendecomposition path: " << eigen_s << " s\n";
  ::testing::Test::RecordProperty("fast_path_ms", static_cast<int>(std::lround(1e3 * fast_s)));
  ::testing::Test::RecordProperty("eigen_path_ms", static_cast<int>(std::lround(1e3 * eigen_s)));

  // The problem is as intended: full rank, condition about 1e8 after scaling, three weak values.
  ASSERT_EQ(ref.rank, n);
  EXPECT_GT(ref.condition, 1e7);
  EXPECT_LT(ref.condition, 1e10);
  EXPECT_LT(ref.lambda(2), 1e-4 * ref.lambda(3));

  EXPECT_EQ(obs.tangent_size, n);
  EXPECT_EQ(obs.rank, n);
  // The covariance against (A^T A)^-1 refined to machine precision; the eigen path itself is off
  // by a few 1e-8 at this condition (printed).
  const Eigen::MatrixXd truth = RefinedInverse(c.Af, ref.covariance);
  auto diagonal_error = [&](const Eigen::MatrixXd& C) {
    double e = 0.0;
    for (int i = 0; i < n; ++i) e = std::max(e, std::abs(C(i, i) - truth(i, i)) / truth(i, i));
    return e;
  };
  std::cout << "[ accuracy ] largest relative error of a variance: fast path " << diagonal_error(cov)
            << ", eigen path " << diagonal_error(ref.covariance) << "\n";
  EXPECT_LT(diagonal_error(cov), 1e-8);
  EXPECT_LT(RelativeCovarianceError(cov, truth), 1e-8);
  EXPECT_LT(RelativeCovarianceError(cov, ref.covariance), 1e-7);
  // lambda_min through the condition (lambda_max / lambda_min); the three weakest as text
  // (eigenvalue to 3 digits, the two largest components to 0.01).
  EXPECT_NEAR(obs.condition, ref.condition, 1e-6 * ref.condition);
  EXPECT_EQ(obs.weakest, ref.weakest);
  for (const std::string& w : obs.weakest) std::cout << "[ weakest ] " << w << "\n";
}

// Without an Observability the eigen-analysis is skipped and the covariance is the same; a
// rank-deficient problem still goes the pseudo-inverse's way.
TEST(TangentCovariance, WithoutObservabilityTheCovarianceIsTheSame) {
  for (bool deficient : {false, true}) {
    BandedCase c;
    MakeBanded(&c, deficient);
    Observability obs;
    auto t0 = std::chrono::steady_clock::now();
    const Eigen::MatrixXd with = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, {}, &obs);
    const double with_s = Seconds(t0);
    t0 = std::chrono::steady_clock::now();
    const Eigen::MatrixXd without = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, {}, nullptr);
    const double without_s = Seconds(t0);
    std::cout << "[ timing ] deficient " << deficient << ": with the analysis " << with_s << " s, without "
              << without_s << " s\n";
    ASSERT_TRUE(without.allFinite());
    if (deficient) {
      EXPECT_LT((without - with).cwiseAbs().maxCoeff(), 1e-9 * with.cwiseAbs().maxCoeff());
    } else {
      EXPECT_LT(RelativeCovarianceError(without, with), 1e-12);
    }
  }
}

TEST(TangentCovariance, LargeRankDeficientProblemFallsBackWithoutCrashing) {
  BandedCase c;
  MakeBanded(&c, true);
  const int n = static_cast<int>(c.Af.cols());
  const std::vector<std::string> names = ColumnNames(n);
  Observability obs;
  const auto t0 = std::chrono::steady_clock::now();
  const Eigen::MatrixXd cov = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, names, &obs);
  const double fallback_s = Seconds(t0);
  std::cout << "[ timing ] TangentCovariance on the rank-deficient problem (fast attempt + eigen fallback): "
            << fallback_s << " s\n";
  EXPECT_EQ(obs.rank, n - 1);
  EXPECT_TRUE(cov.allFinite());
  ASSERT_FALSE(obs.weakest.empty());
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p358")) << obs.weakest[0];  // node 51, columns 1, 2
  EXPECT_TRUE(NamesHalfPair(obs.weakest[0], "p359")) << obs.weakest[0];
}

// ---- joint_detail::SelectedTangentCovariance: the covariance on the factor's pattern. ----

// Every pair of columns that share a row of the banded problem (a node with itself, with the
// next node, either with the border, the border with itself) reads the full inverse's value; a
// pair of nodes two apart is off the pattern and throws; the deficient problem is not ok.
// A nonlinear residual of a quaternion (4, on EigenQuaternionManifold), a unit vector (3, on
// SphereManifold<3>) and a plain 2-vector, 3 rows.
struct Mixed {
  template <typename T>
  bool operator()(const T* q, const T* u, const T* x, T* r) const {
    const Eigen::Quaternion<T> Q(q[3], q[0], q[1], q[2]);  // Eigen's x, y, z, w storage
    const Eigen::Matrix<T, 3, 1> v = Q * Eigen::Matrix<T, 3, 1>(u[0], u[1], u[2]);
    r[0] = v(0) * x[0] - T(0.3);
    r[1] = v(1) + x[1] * x[1] - T(0.2);
    r[2] = sin(v(2)) + x[0] * x[1] + T(0.1);
    return true;
  }
};
// Two rows of the plain vector and a held 1-vector.
struct WithHeld {
  template <typename T>
  bool operator()(const T* x, const T* h, T* r) const {
    r[0] = exp(x[0] * h[0]) - T(1.5);
    r[1] = x[1] * h[0] * h[0] - T(0.7);
    return true;
  }
};
// One row of the held vector alone (no columns).
struct HeldOnly {
  template <typename T>
  bool operator()(const T* h, T* r) const {
    r[0] = h[0] - T(0.25);
    return true;
  }
};
// rho(s) = s + 0.1 s^2: rho'' > 0, the Corrector's full (curvature) path.
class ConvexLoss final : public ceres::LossFunction {
 public:
  void Evaluate(double s, double rho[3]) const override {
    rho[0] = s + 0.1 * s * s;
    rho[1] = 1.0 + 0.2 * s;
    rho[2] = 0.2;
  }
};

// EvaluateTangentJacobian against Ceres's Problem::Evaluate into a CRSMatrix: the same structure
// (rows, ascending columns per row) and the same residuals and values, with manifolds, a held
// block, a block without columns, and losses on both of the Corrector's paths (Cauchy: rho'' < 0;
// a convex one: rho'' > 0) and none.
TEST(EvaluateTangentJacobian, GivesCeressEvaluation) {
  std::array<double, 4> q = {0.1, -0.2, 0.3, 0.927};  // x, y, z, w
  const double qn = std::sqrt(0.01 + 0.04 + 0.09 + 0.927 * 0.927);
  for (double& c : q) c /= qn;
  std::array<double, 3> u = {0.6, 0.0, 0.8};
  std::array<double, 2> x = {0.9, -1.3};
  std::array<double, 1> h = {1.1};
  ceres::Problem problem;
  problem.AddParameterBlock(q.data(), 4, new ceres::EigenQuaternionManifold());
  problem.AddParameterBlock(u.data(), 3, new ceres::SphereManifold<3>());
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Mixed, 3, 4, 3, 2>(new Mixed), nullptr, q.data(), u.data(),
                           x.data());
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Mixed, 3, 4, 3, 2>(new Mixed), new ceres::CauchyLoss(0.5),
                           q.data(), u.data(), x.data());
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<WithHeld, 2, 2, 1>(new WithHeld), new ConvexLoss, x.data(),
                           h.data());
  problem.AddResidualBlock(new ceres::AutoDiffCostFunction<HeldOnly, 1, 1>(new HeldOnly), nullptr, h.data());
  // Columns in an order unlike the blocks' insertion: x, then q, then u; h held.
  const std::vector<double*> blocks = {x.data(), q.data(), u.data()};
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = blocks;
  eo.apply_loss_function = true;
  std::vector<double> ceres_r;
  ceres::CRSMatrix ceres_J;
  ASSERT_TRUE(problem.Evaluate(eo, nullptr, &ceres_r, nullptr, &ceres_J));
  std::vector<ceres::ResidualBlockId> ids;
  problem.GetResidualBlocks(&ids);
  std::vector<double> r;
  ceres::CRSMatrix J;
  ASSERT_TRUE(joint_detail::EvaluateTangentJacobian(&problem, blocks, ids, &r, &J));
  ASSERT_EQ(J.num_rows, 9);
  ASSERT_EQ(J.num_rows, ceres_J.num_rows);
  ASSERT_EQ(J.num_cols, 2 + 3 + 2);
  ASSERT_EQ(J.num_cols, ceres_J.num_cols);
  EXPECT_EQ(J.rows, ceres_J.rows);
  EXPECT_EQ(J.cols, ceres_J.cols);
  ASSERT_EQ(J.values.size(), ceres_J.values.size());
  for (size_t k = 0; k < J.values.size(); ++k) EXPECT_NEAR(J.values[k], ceres_J.values[k], 1e-13) << "entry " << k;
  ASSERT_EQ(r.size(), ceres_r.size());
  for (size_t k = 0; k < r.size(); ++k) EXPECT_NEAR(r[k], ceres_r[k], 1e-14) << "row " << k;
  // The losses did act: the Cauchy block's rows differ from the plain block's, and the convex
  // loss's residuals are larger than unweighted.
  EXPECT_GT(std::abs(J.values[0] - J.values[static_cast<size_t>(J.rows[3])]), 1e-3);
  EXPECT_GT(std::abs(r[6]), std::abs(std::exp(x[0] * h[0]) - 1.5) * 1.01);

  // A failed cost function is false; a constant block among the columns an InputError.
  x[0] = NAN;
  EXPECT_FALSE(joint_detail::EvaluateTangentJacobian(&problem, blocks, ids, &r, &J));
  x[0] = 0.9;
  problem.SetParameterBlockConstant(u.data());
  EXPECT_THROW(joint_detail::EvaluateTangentJacobian(&problem, blocks, ids, &r, &J), InputError);
}

TEST(SelectedTangentCovariance, PairsSharingARowMatchTheFullInverse) {
  BandedCase c;
  MakeBanded(&c, false);
  const int n = static_cast<int>(c.Af.cols());
  const Eigen::MatrixXd full = joint_detail::TangentCovariance(c.problem.get(), c.free_blocks, {}, {}, nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const joint_detail::SelectedCovariance sel = joint_detail::SelectedTangentCovariance(c.problem.get(), c.free_blocks);
  std::cout << "[ timing ] SelectedTangentCovariance (incl. Evaluate and J^T J): " << Seconds(t0) << " s\n";
  ASSERT_TRUE(sel.ok());
  ASSERT_EQ(sel.size(), n);
  constexpr int kNode = 7, kBorderCol = 163 * 7;
  double worst = 0.0;
  long checked = 0;
  auto check = [&](int a, int b) {
    const double scale = std::sqrt(full(a, a) * full(b, b));
    worst = std::max(worst, std::abs(sel(a, b) - full(a, b)) / scale);
    EXPECT_DOUBLE_EQ(sel(a, b), sel(b, a));
    ++checked;
  };
  for (int i = 0; i < 163; ++i)
    for (int a = i * kNode; a < (i + 1) * kNode; ++a) {
      for (int b = i * kNode; b < std::min(kBorderCol, (i + 2) * kNode); ++b) check(a, b);
      for (int b = kBorderCol; b < n; ++b) check(a, b);
    }
  for (int a = kBorderCol; a < n; ++a)
    for (int b = kBorderCol; b < n; ++b) check(a, b);
  std::cout << "[ accuracy ] " << checked << " entries, largest error / sqrt(P_aa P_bb) " << worst << "\n";
  EXPECT_LT(worst, 1e-9);
  // Node 0 shares no row with the nodes from 2 on; AMD's ordering may still bring some of those
  // pairs onto the pattern as fill-in, so find one that is off it: it throws, never reads garbage.
  int off_pattern = 0;
  for (int j = 2; j < 163 && off_pattern == 0; ++j) {
    try {
      (void)sel(0, j * kNode);
    } catch (const ComputationError&) {
      off_pattern = j;
    }
  }
  EXPECT_GT(off_pattern, 1) << "every node pairs with node 0 on the pattern: not a sparse factor";
  EXPECT_THROW((void)sel(0, n), ComputationError);
  BandedCase d;
  MakeBanded(&d, true);
  EXPECT_FALSE(joint_detail::SelectedTangentCovariance(d.problem.get(), d.free_blocks).ok());
}

// Two columns that share a row are on the pattern even where their J^T J entry underflows to 0
// (a negligible torque's derivatives, 1e-170 each: seen on a flight with spikes).
TEST(SelectedTangentCovariance, AnUnderflowingPairSharingARowIsOnThePattern) {
  // Ten blocks of 2 columns, each with its own rows (sparse enough for the factor), and one row
  // across blocks 0 and 1 whose derivatives multiply to below the smallest double.
  LinearProblem lp;
  std::mt19937 gen(5);
  std::vector<double*> blocks;
  for (int i = 0; i < 10; ++i) {
    const int k = lp.AddBlock(2);
    lp.AddResidual({k}, RandomMatrix(&gen, 3, 2) + 2.0 * Eigen::MatrixXd::Identity(3, 2));
    blocks.push_back(lp.Data(k));
  }
  Eigen::MatrixXd across(1, 4);
  across << 1e-170, 0.0, 1e-170, 0.0;
  lp.AddResidual({0, 1}, across);
  auto problem = lp.Build();
  const joint_detail::SelectedCovariance sel = joint_detail::SelectedTangentCovariance(problem.get(), blocks);
  ASSERT_TRUE(sel.ok());
  const Eigen::MatrixXd full = joint_detail::TangentCovariance(problem.get(), blocks, {}, {}, nullptr);
  for (int a = 0; a < 4; ++a)
    for (int b = 0; b < 4; ++b) EXPECT_NEAR(sel(a, b), full(a, b), 1e-12 * std::sqrt(full(a, a) * full(b, b)));
  EXPECT_THROW((void)sel(0, 4), ComputationError);  // blocks 0 and 2 share no row
}

// ---- joint_detail::ClusterRobustCovariance on linear problems with known scatter. ----

// Rows of a linear data set for ClusterRobustCovariance: r = A x - b in residual blocks of
// `block_rows` rows (one parameter block x), clusters of `cluster_rows` consecutive rows.
struct RobustCase {
  std::vector<double> x;
  ceres::Problem problem;
  joint_detail::RobustRows rows;
  Eigen::MatrixXd cov;  // (A^T A)^-1
  RobustCase(const Eigen::MatrixXd& A, const Eigen::VectorXd& b, int block_rows, int cluster_rows) {
    const Eigen::Index n = A.rows();
    cov = (A.transpose() * A).inverse();
    const Eigen::VectorXd xhat = cov * (A.transpose() * b);  // the least-squares solution
    x.assign(xhat.data(), xhat.data() + xhat.size());
    for (Eigen::Index r0 = 0; r0 < n; r0 += block_rows) {
      const Eigen::Index m = std::min<Eigen::Index>(block_rows, n - r0);
      rows.clustered.push_back(problem.AddResidualBlock(
          new LinearCost({A.middleRows(r0, m)}, b.segment(r0, m)), nullptr, x.data()));
    }
    for (Eigen::Index r = 0; r < n; ++r) rows.cluster_of_row.push_back(static_cast<int>(r / cluster_rows));
  }
  Eigen::MatrixXd Robust() {
    std::vector<int> all(x.size());
    for (size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
    Observability obs;
    joint_detail::EvaluatedRows ev;
    const Eigen::MatrixXd C = joint_detail::TangentCovariance(&problem, {x.data()}, {}, {}, &obs, &ev);
    EXPECT_LT(RelativeCovarianceError(C, cov), 1e-8);
    return joint_detail::ClusterRobustCovariance(ev, cov, rows, {all}).at(0);
  }
};

// A line a + b t, t in [-1, 1], with white unit noise: the robust covariance is the model's
// (to its sampling error, 2% for 4000 clusters).
TEST(ClusterRobustCovariance, WhiteResidualsGiveTheModelCovariance) {
  const int n = 20000;
  std::mt19937 gen(11);
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::MatrixXd A(n, 2);
  Eigen::VectorXd b(n);
  for (int k = 0; k < n; ++k) {
    A(k, 0) = 1.0;
    A(k, 1) = -1.0 + 2.0 * k / (n - 1);
    b(k) = noise(gen);
  }
  RobustCase c(A, b, 1000, 5);
  const Eigen::MatrixXd R = c.Robust();
  std::cout << "[ ratio ] robust / model " << R(0, 0) / c.cov(0, 0) << ", " << R(1, 1) / c.cov(1, 1) << "\n";
  for (int i = 0; i < 2; ++i) EXPECT_NEAR(R(i, i) / c.cov(i, i), 1.0, 0.08) << i;
  EXPECT_LT(std::abs(R(0, 1)) / std::sqrt(R(0, 0) * R(1, 1)), 0.08);
}

// A mean of AR(1) noise (rho 0.8, unit variance): the model's variance 1/n is 9x too small;
// clusters of 100 rows (the correlation's e-folding is 4.5 rows; the pairs across a cluster's
// edges, 4% of the variance, are lost) recover the exact variance (1/n^2) sum_k (n - |k|)
// rho^|k| to their sampling error (7% for 400 clusters); clusters of one row (white) do not.
TEST(ClusterRobustCovariance, CorrelatedResidualsGiveTheirScatter) {
  const int n = 40000;
  const double rho = 0.8;
  std::mt19937 gen(12);
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::MatrixXd A = Eigen::MatrixXd::Ones(n, 1);
  Eigen::VectorXd b(n);
  b(0) = noise(gen);
  for (int k = 1; k < n; ++k) b(k) = rho * b(k - 1) + std::sqrt(1.0 - rho * rho) * noise(gen);
  double exact = n;
  for (int k = 1; k < n; ++k) exact += 2.0 * (n - k) * std::pow(rho, k);
  exact /= static_cast<double>(n) * n;
  RobustCase clustered(A, b, 1000, 100);
  const double robust = clustered.Robust()(0, 0);
  std::cout << "[ ratio ] robust / exact variance " << robust / exact << "\n";
  EXPECT_NEAR(robust / exact, 1.0, 0.25) << "robust " << robust << ", exact " << exact;
  EXPECT_LT(clustered.cov(0, 0) / exact, 0.2);
  RobustCase white(A, b, 1000, 1);
  EXPECT_NEAR(white.Robust()(0, 0) / white.cov(0, 0), 1.0, 0.15);
}

// Two values, each measured by 4000 unit-noise rows, tied by a soft constraint
// (x1 - x2) / s with 1 / s^2 = 4000 that the truth meets exactly. The estimator's scatter is
// C (J_d^T J_d) C, 17% below the model's C; marked exact, the constraint adds nothing to M and
// the robust covariance finds that scatter; stated, it gives back C.
TEST(ClusterRobustCovariance, ExactRowsAddNoError) {
  const int n = 4000;
  const double w = 4000.0;  // 1 / s^2
  std::mt19937 gen(13);
  std::normal_distribution<double> noise(0.0, 1.0);
  Eigen::VectorXd b1(n), b2(n);
  for (int k = 0; k < n; ++k) {
    b1(k) = noise(gen);
    b2(k) = noise(gen);
  }
  Eigen::Matrix2d H;
  H << n + w, -w, -w, n + w;
  const Eigen::Matrix2d C = H.inverse();
  const Eigen::Vector2d xhat = C * Eigen::Vector2d(b1.sum(), b2.sum());
  const Eigen::Matrix2d scatter = C * (n * Eigen::Matrix2d::Identity()) * C;
  ASSERT_GT(C(0, 0) / scatter(0, 0), 1.15);
  for (bool exact : {true, false}) {
    double x1 = xhat(0), x2 = xhat(1);
    ceres::Problem problem;
    joint_detail::RobustRows rows;
    for (int r0 = 0; r0 < n; r0 += 1000) {
      rows.clustered.push_back(problem.AddResidualBlock(
          new LinearCost({Eigen::MatrixXd::Ones(1000, 1)}, b1.segment(r0, 1000)), nullptr, &x1));
      for (int k = 0; k < 1000; ++k) rows.cluster_of_row.push_back(r0 + k);
    }
    for (int r0 = 0; r0 < n; r0 += 1000) {
      rows.clustered.push_back(problem.AddResidualBlock(
          new LinearCost({Eigen::MatrixXd::Ones(1000, 1)}, b2.segment(r0, 1000)), nullptr, &x2));
      for (int k = 0; k < 1000; ++k) rows.cluster_of_row.push_back(n + r0 + k);
    }
    const double sw = std::sqrt(w);
    const ceres::ResidualBlockId tie = problem.AddResidualBlock(
        new LinearCost({Eigen::MatrixXd::Constant(1, 1, sw), Eigen::MatrixXd::Constant(1, 1, -sw)},
                       Eigen::VectorXd::Zero(1)),
        nullptr, &x1, &x2);
    if (exact) rows.exact.emplace_back(tie, 1);
    Observability obs;
    joint_detail::EvaluatedRows ev;
    joint_detail::TangentCovariance(&problem, {&x1, &x2}, {}, {}, &obs, &ev);
    const Eigen::MatrixXd R = joint_detail::ClusterRobustCovariance(ev, C, rows, {{0, 1}, {1}}).at(0);
    const Eigen::Matrix2d expected = exact ? scatter : C;
    std::cout << "[ ratio ] exact " << exact << ": robust / expected " << R(0, 0) / expected(0, 0) << ", "
              << R(1, 1) / expected(1, 1) << "\n";
    for (int i = 0; i < 2; ++i) EXPECT_NEAR(R(i, i) / expected(i, i), 1.0, 0.06) << "exact " << exact << ", " << i;
  }
}

TEST(ClusterRobustCovariance, MislabelledRowsAreAComputationError) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Ones(10, 1);
  RobustCase c(A, Eigen::VectorXd::Zero(10), 5, 2);
  c.rows.cluster_of_row.pop_back();
  EXPECT_THROW(c.Robust(), ComputationError);
}

}  // namespace
}  // namespace spinaxis

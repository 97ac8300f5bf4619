// Refinement fits of the report (1.3.2-1.3.3) on series generated from the report's own
// coefficients (A18.006-4 Fourier pitch and yaw, A18.116-1 linear pitch) with seeded noise.
#include "estimator/series_fit.h"

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace spinaxis {
namespace {

constexpr double kOmega = 2.0 * std::numbers::pi / 13.7273;  // [rad/s], A18.006-4

struct Series {
  std::vector<double> t, y;
};

Series FourierSeries(double A, double B, double C, double D, double sigma, unsigned seed) {
  Series s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  for (int i = 0; i <= 295 * 20; ++i) {  // 80..375 s at 20 points/s
    const double t = 80.0 + i / 20.0;
    s.t.push_back(t);
    s.y.push_back(A + B * t + C * std::sin(kOmega * t) + D * std::cos(kOmega * t) + noise(rng));
  }
  return s;
}

void ExpectRecovered(const FourierFit& f, double A, double B, double C, double D, double sigma) {
  EXPECT_NEAR(f.A, A, 3 * f.se_A);
  EXPECT_NEAR(f.B, B, 3 * f.se_B);
  EXPECT_NEAR(f.C, C, 3 * f.se_C);
  EXPECT_NEAR(f.D, D, 3 * f.se_D);
  EXPECT_NEAR(f.omega_rad_s, kOmega, 3 * f.se_omega_rad_s);
  EXPECT_NEAR(f.rms, sigma, 0.05 * sigma);
  // The errors are real numbers, not zero and not huge.
  EXPECT_GT(f.se_C, 0.0);
  EXPECT_LT(f.se_C, 0.05);
  EXPECT_GT(f.se_omega_rad_s, 0.0);
  EXPECT_LT(f.se_omega_rad_s, 0.01 * kOmega);
}

TEST(SeriesFit, FourierRecoversA18006PitchFromGivenOmega) {
  const Series s = FourierSeries(6.863463, -0.0026176, 0.132396, 0.090675, 0.565, 11);
  // Start 2% off the truth: the refinement must find the report's w.
  const FourierFit f = FitFourier(s.t, s.y, 1.02 * kOmega);
  EXPECT_TRUE(f.omega_refined);
  EXPECT_FALSE(f.omega_from_spectrum);
  ExpectRecovered(f, 6.863463, -0.0026176, 0.132396, 0.090675, 0.565);
  ASSERT_EQ(f.fitted.size(), s.t.size());
  const double t = s.t[100];
  EXPECT_NEAR(f.fitted[100],
              f.A + f.B * t + f.C * std::sin(f.omega_rad_s * t) + f.D * std::cos(f.omega_rad_s * t),
              1e-9);
}

TEST(SeriesFit, FourierRecoversA18006YawFromSpectralStart) {
  const Series s = FourierSeries(0.6111509, 0.0020662, -0.030052, 0.179948, 0.288, 12);
  const FourierFit f = FitFourier(s.t, s.y, 0.0);
  EXPECT_TRUE(f.omega_from_spectrum);
  EXPECT_NEAR(f.omega_start_rad_s, kOmega, 0.05 * kOmega);
  ExpectRecovered(f, 0.6111509, 0.0020662, -0.030052, 0.179948, 0.288);
}

TEST(SeriesFit, FourierPitchFromSpectralStart) {
  const Series s = FourierSeries(6.863463, -0.0026176, 0.132396, 0.090675, 0.565, 13);
  const FourierFit f = FitFourier(s.t, s.y, -1.0);
  ExpectRecovered(f, 6.863463, -0.0026176, 0.132396, 0.090675, 0.565);
}

TEST(SeriesFit, FourierFixedOmegaKeepsOmega) {
  const Series s = FourierSeries(6.863463, -0.0026176, 0.132396, 0.090675, 0.565, 14);
  const FourierFit f = FitFourier(s.t, s.y, kOmega, false);
  EXPECT_FALSE(f.omega_refined);
  EXPECT_DOUBLE_EQ(f.omega_rad_s, kOmega);
  EXPECT_EQ(f.se_omega_rad_s, 0.0);
  EXPECT_NEAR(f.C, 0.132396, 3 * f.se_C);
  EXPECT_NEAR(f.D, 0.090675, 3 * f.se_D);
}

Series A18116Pitch(unsigned seed) {
  Series s;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.06);
  for (int i = 0; i <= 250 * 20; ++i) {  // 100..350 s at 20 points/s
    const double t = 100.0 + i / 20.0;
    s.t.push_back(t);
    s.y.push_back(-0.00015545 * t + 7.021074 + noise(rng));
  }
  return s;
}

TEST(SeriesFit, LinearRecoversA18116Pitch) {
  const Series s = A18116Pitch(21);
  const LinearFit f = FitLinear(s.t, s.y);
  EXPECT_NEAR(f.B, -0.00015545, 3 * f.se_B);
  EXPECT_NEAR(f.A, 7.021074, 3 * f.se_A);
  EXPECT_NEAR(f.rms, 0.06, 0.003);
  // Independent value: the report's rho formula evaluated with raw sums.
  double st = 0, sy = 0, stt = 0, syy = 0, sty = 0;
  const double n = static_cast<double>(s.t.size());
  for (size_t i = 0; i < s.t.size(); ++i) {
    st += s.t[i]; sy += s.y[i]; stt += s.t[i] * s.t[i]; syy += s.y[i] * s.y[i];
    sty += s.t[i] * s.y[i];
  }
  const double rho_raw = (n * sty - st * sy) / std::sqrt((n * stt - st * st) * (n * syy - sy * sy));
  EXPECT_NEAR(f.rho, rho_raw, 1e-6);
  // The report's numbers (slope * span / sqrt(12) = 0.011 deg against 0.06 deg noise) give
  // rho near -0.18: clearly negative and highly significant, but not near -1.
  EXPECT_LT(f.rho, -0.1);
  EXPECT_GT(f.rho, -0.3);
  const FourierFit fourier = FitFourier(s.t, s.y, kOmega, false);
  const LinearDecision d = DecideLinear(f, fourier, s.t.size());
  EXPECT_TRUE(d.sinusoid_negligible) << d.reason;
  EXPECT_TRUE(d.strong_correlation) << d.reason;
  EXPECT_TRUE(d.prefer_linear) << d.reason;
}

TEST(SeriesFit, DecisionPrefersFourierOnA18006Pitch) {
  const Series s = FourierSeries(6.863463, -0.0026176, 0.132396, 0.090675, 0.565, 15);
  const LinearDecision d =
      DecideLinear(FitLinear(s.t, s.y), FitFourier(s.t, s.y, kOmega, false), s.t.size());
  EXPECT_FALSE(d.sinusoid_negligible);
  EXPECT_FALSE(d.prefer_linear) << d.reason;
}

TEST(SeriesFit, CorrelationOfExactLineIsMinusOne) {
  const std::vector<double> t{1, 2, 3, 4}, y{8, 6, 4, 2};
  EXPECT_NEAR(CorrelationCoefficient(t, y), -1.0, 1e-15);
  const LinearFit f = FitLinear(t, y);
  EXPECT_NEAR(f.A, 10.0, 1e-12);
  EXPECT_NEAR(f.B, -2.0, 1e-12);
  EXPECT_NEAR(f.rms, 0.0, 1e-12);
}

TEST(SeriesFit, PolynomialInformationCriterionFindsCubic) {
  std::mt19937 rng(31);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::vector<double> t, y;
  for (int i = 0; i < 2000; ++i) {
    const double ti = 100.0 + 0.05 * i;  // 100..200 s
    const double u = (ti - 150.0) / 50.0;
    t.push_back(ti);
    y.push_back(1.0 + 0.5 * u - 2.0 * u * u + 1.5 * u * u * u + noise(rng));
  }
  const PolynomialFit f = FitPolynomial(t, y, 20);
  ASSERT_EQ(f.degrees.size(), 21u);
  EXPECT_EQ(f.bic_degree, 3);
  EXPECT_GT(f.min_rms_degree, 3);
  for (const PolynomialDegreeFit& d : f.degrees) {
    for (size_t k = 0; k < d.coefficients.size(); ++k) {
      EXPECT_TRUE(std::isfinite(d.coefficients[k]));
      EXPECT_TRUE(std::isfinite(d.stderr_coefficients[k]));
    }
  }
  EXPECT_LE(f.degrees[20].rms, f.degrees[19].rms);
  EXPECT_NEAR(f.degrees[3].rms, 0.05, 0.0025);
  // The cubic evaluated at a time: independent value from the generating polynomial.
  const double u = (130.0 - 150.0) / 50.0;
  EXPECT_NEAR(f.Evaluate(3, 130.0), 1.0 + 0.5 * u - 2.0 * u * u + 1.5 * u * u * u, 0.01);
  // In the Legendre basis the cubic's P_3 coefficient is 1.5 * 2/5 = 0.6.
  EXPECT_NEAR(f.degrees[3].coefficients[3], 0.6, 3 * f.degrees[3].stderr_coefficients[3]);
  // Degree 20 on an exact degree-20-representable smooth curve is well conditioned.
  EXPECT_NEAR(f.Evaluate(20, 130.0), f.Evaluate(3, 130.0), 0.02);
}

TEST(SeriesFit, PolynomialDegree20OnSmoothCurveFits) {
  std::vector<double> t, y;
  for (int i = 0; i < 500; ++i) {
    t.push_back(0.1 * i);
    y.push_back(std::sin(0.2 * t.back()));
  }
  const PolynomialFit f = FitPolynomial(t, y, 20);
  EXPECT_LT(f.degrees[20].rms, 1e-8);
  EXPECT_LE(f.degrees[20].rms, f.degrees[19].rms);
  EXPECT_NEAR(f.Evaluate(20, 12.34), std::sin(0.2 * 12.34), 1e-7);
}

TEST(SeriesFit, BadInputThrows) {
  const std::vector<double> t{1, 2, 3}, y{1, 2};
  EXPECT_THROW(FitLinear(t, y), InputError);
  EXPECT_THROW(FitPolynomial({1, 2, 3, 4}, {1, 2, 3, 4}, 21), InputError);
  EXPECT_THROW(FitPolynomial({1, 2, 3}, {1, 2, 3}, 5), InputError);
  EXPECT_THROW(FitLinear({1, 1, 2}, {1, 2, 3}), InputError);
  EXPECT_THROW(FitFourier({1, 2, 3}, {1, 2, 3}, 1.0), InputError);
  std::vector<double> tt(20), yy(20, 1.0);
  for (int i = 0; i < 20; ++i) tt[i] = i;
  yy[5] = std::nan("");
  EXPECT_THROW(FitFourier(tt, yy, 1.0), InputError);
}

}  // namespace
}  // namespace spinaxis

// \brief Tests of the vendor calibration curve (models/vendor_curve.h): Figure 19 nodes, PCHIP
// monotonicity, exact inverse, Jet derivative, saturation flags and table validation.
#include "models/vendor_curve.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "models/errors.h"

namespace spinaxis {
namespace {

// Report Figure 19 as printed (decreasing field), typed in again independently of the library.
const double kFigure19[25][2] = {
    {600, 4.80},  {550, 4.62},  {500, 4.43},  {450, 4.23},  {400, 4.02},  {350, 3.81}, {300, 3.61},
    {250, 3.40},  {200, 3.20},  {150, 3.00},  {100, 2.80},  {50, 2.60},   {0, 2.40},   {-50, 2.21},
    {-100, 2.01}, {-150, 1.81}, {-200, 1.61}, {-250, 1.41}, {-300, 1.21}, {-350, 1.00}, {-400, 0.79},
    {-450, 0.58}, {-500, 0.38}, {-550, 0.19}, {-600, 0.02}};

TEST(VendorCurve, Figure19ReproducesEveryTableRow) {
  const VendorCurve curve = VendorCurve::Figure19();
  ASSERT_EQ(curve.FieldNodesMg().size(), 25u);
  EXPECT_EQ(curve.MinFieldMg(), -600.0);
  EXPECT_EQ(curve.MaxFieldMg(), 600.0);
  for (const auto& row : kFigure19) {
    bool saturated = true;
    EXPECT_NEAR(curve.VoltsFromField(row[0], &saturated), row[1], 1e-12) << row[0] << " mG";
    EXPECT_FALSE(saturated) << row[0] << " mG";
    bool out = true;
    EXPECT_NEAR(curve.FieldFromVolts(row[1], &out), row[0], 1e-9) << row[1] << " V";
    EXPECT_FALSE(out);
  }
}

TEST(VendorCurve, Figure19IsCloseToButNotExactlyTheNominalLine) {
  const VendorCurve curve = VendorCurve::Figure19();
  double max_dev_V = 0.0;
  for (double h = -600.0; h <= 600.0; h += 0.5) {
    max_dev_V = std::max(max_dev_V, std::abs(curve.VoltsFromField(h) - (2.40 + 0.004 * h)));
  }
  // The table itself deviates by 0.03 V at +450 and +500 mG (4.23 V, 4.43 V); the cubic between
  // them by a little more, never by as much as one node spacing's worth of curvature.
  EXPECT_GT(max_dev_V, 0.03 - 1e-12);
  EXPECT_LT(max_dev_V, 0.035);
}

TEST(VendorCurve, InteriorSlopeIsTheWeightedHarmonicMean) {
  // Equal spacing: the Fritsch-Butland slope at 0 mG is the harmonic mean of the two secants.
  const VendorCurve curve = VendorCurve::Figure19();
  const double left = (2.40 - 2.21) / 50.0, right = (2.60 - 2.40) / 50.0;
  EXPECT_NEAR(curve.NodeSlopesVPerMg()[12], 2.0 / (1.0 / left + 1.0 / right), 1e-15);
  EXPECT_NEAR(curve.SlopeVoltsPerMg(0.0), 2.0 / (1.0 / left + 1.0 / right), 1e-15);
}

TEST(VendorCurve, MonotoneWithoutOvershootEvenForAnAlmostFlatSegment) {
  const std::vector<VendorCurve> curves = {
      VendorCurve::Figure19(),
      VendorCurve({0.0, 1.0, 2.0, 3.0, 10.0}, {0.0, 1.0, 1.001, 3.0, 3.1}),
  };
  for (const VendorCurve& curve : curves) {
    const auto& x = curve.FieldNodesMg();
    const auto& y = curve.VoltsNodes();
    for (std::size_t k = 0; k + 1 < x.size(); ++k) {
      double previous = -std::numeric_limits<double>::infinity();
      for (int i = 0; i <= 400; ++i) {
        const double h = x[k] + (x[k + 1] - x[k]) * i / 400.0;
        const double v = curve.VoltsFromField(h);
        EXPECT_GE(v, y[k] - 1e-15);
        EXPECT_LE(v, y[k + 1] + 1e-15);
        if (i > 0) {
          EXPECT_GT(v, previous) << "segment " << k << " at " << h;
        }
        EXPECT_GE(curve.SlopeVoltsPerMg(h), 0.0);
        previous = v;
      }
    }
  }
}

// The Hermite of the segment a binary search picks (the last node not above h, at most the
// last segment), from the curve's public nodes and slopes: what the bucketed lookup must match.
double HermiteOnBinarySearchSegment(const VendorCurve& c, double h) {
  const std::vector<double>& f = c.FieldNodesMg();
  const std::vector<double>& v = c.VoltsNodes();
  const std::vector<double>& m = c.NodeSlopesVPerMg();
  size_t k = static_cast<size_t>(std::upper_bound(f.begin(), f.end(), h) - f.begin());
  k = std::min(k == 0 ? 0 : k - 1, f.size() - 2);
  const double dx = f[k + 1] - f[k], s = (h - f[k]) / dx;
  return (2 * s * s * s - 3 * s * s + 1) * v[k] + (s * s * s - 2 * s * s + s) * dx * m[k] +
         (-2 * s * s * s + 3 * s * s) * v[k + 1] + (s * s * s - s * s) * dx * m[k + 1];
}

TEST(VendorCurve, SegmentLookupMatchesABinarySearchOnUnevenAndUniformTables) {
  // Uneven: spacings from 0.01 to 300 mG, so that many nodes share a bucket and many buckets a
  // segment; uniform: the dithered curves' 1 mG rows.
  std::vector<double> field = {-900.0, -600.0, -599.99, -599.98, -599.0, -100.0, -99.5, 0.0, 0.01, 300.0, 301.0, 900.0};
  std::vector<double> volts;
  for (size_t i = 0; i < field.size(); ++i) volts.push_back(2.4 + 0.004 * field[i] + 1e-4 * static_cast<double>(i));
  const VendorCurve uneven(field, volts);
  const VendorCurve uniform = VendorCurve::Figure19().Dithered(30.0, 16, 1.0);
  for (const VendorCurve* c : {&uneven, &uniform}) {
    std::vector<double> probes = c->FieldNodesMg();  // every node exactly, and points between
    const double lo = c->MinFieldMg(), hi = c->MaxFieldMg();
    for (int i = 0; i <= 20000; ++i) probes.push_back(lo + (hi - lo) * i / 20000.0);
    for (double h : probes) {
      const double expected = HermiteOnBinarySearchSegment(*c, h);
      EXPECT_NEAR(c->VoltsFromField(h), expected, 1e-12 * (1.0 + std::abs(expected))) << h << " mG";
    }
  }
}

TEST(VendorCurve, ForwardAndInverseAreExactInverses) {
  const VendorCurve curve = VendorCurve::Figure19();
  double worst_field = 0.0, worst_volts = 0.0;
  for (double h = -600.0; h <= 600.0; h += 0.37) {
    bool out = true;
    const double back = curve.FieldFromVolts(curve.VoltsFromField(h), &out);
    EXPECT_FALSE(out);
    worst_field = std::max(worst_field, std::abs(back - h));
  }
  for (double v = 0.02; v <= 4.80; v += 0.0011) {
    bool saturated = true;
    const double back = curve.VoltsFromField(curve.FieldFromVolts(v), &saturated);
    EXPECT_FALSE(saturated);
    worst_volts = std::max(worst_volts, std::abs(back - v));
  }
  EXPECT_LT(worst_field, 1e-9);
  EXPECT_LT(worst_volts, 1e-9);
}

TEST(VendorCurve, InverseMemoReturnsTheInverseBitForBit) {
  // Quantised volts (10 bits over 0-5 V, as the telemetry), repeated in a random order, and
  // unquantised ones (each new: a slot reused by a different value), outside the table, NaN.
  const VendorCurve curve = VendorCurve::Figure19();
  VendorCurveInverseMemo memo(curve);
  std::vector<double> volts;
  for (int k = 0; k < 20000; ++k) volts.push_back(5.0 * ((k * 7919) % 1024) / 1023.0);
  for (int k = 0; k < 20000; ++k) volts.push_back(0.01 + 4.8 * k / 20000.0);
  volts.push_back(-0.3);
  volts.push_back(4.9);
  volts.push_back(std::numeric_limits<double>::quiet_NaN());
  size_t out_of_range = 0;
  for (int pass = 0; pass < 2; ++pass) {
    for (double v : volts) {
      bool out_a = false, out_b = true;
      const double a = curve.FieldFromVolts(v, &out_a);
      const double b = memo.FieldFromVolts(v, &out_b);
      ASSERT_EQ(out_a, out_b) << v;
      out_of_range += out_b;
      if (std::isnan(a)) {
        EXPECT_TRUE(std::isnan(b));
      } else {
        ASSERT_EQ(a, b) << v;  // exactly
      }
    }
  }
  EXPECT_GT(out_of_range, 0u);  // the out-of-range flags went through the memo too
}

TEST(VendorCurve, VoltsAndSlopeAreVoltsFromFieldAndSlopeVoltsPerMg) {
  const VendorCurve curve = VendorCurve::Figure19();
  for (double h = -700.0; h <= 700.0; h += 0.173) {
    double slope = -1.0;
    const double v = curve.VoltsAndSlope(h, &slope);
    ASSERT_EQ(v, curve.VoltsFromField(h)) << h;  // exactly
    ASSERT_EQ(slope, curve.SlopeVoltsPerMg(h)) << h;
  }
  double slope = -1.0;
  EXPECT_TRUE(std::isnan(curve.VoltsAndSlope(std::numeric_limits<double>::quiet_NaN(), &slope)));
  EXPECT_EQ(slope, 0.0);
}

TEST(VendorCurve, JetDerivativeEqualsFiniteDifference) {
  using Jet = ceres::Jet<double, 1>;
  const VendorCurve curve = VendorCurve::Figure19();
  for (double h : {-599.0, -431.7, -50.0, -12.3, 0.0, 0.4, 77.7, 349.9, 512.0, 599.5}) {
    const Jet out = curve.VoltsFromField(Jet(h, 0));
    EXPECT_NEAR(out.a, curve.VoltsFromField(h), 1e-15);
    const double step = 1e-4;
    const double fd =
        (curve.VoltsFromField(h + step) - curve.VoltsFromField(h - step)) / (2.0 * step);
    EXPECT_NEAR(out.v[0], fd, 1e-9) << h << " mG";
    EXPECT_NEAR(out.v[0], curve.SlopeVoltsPerMg(h), 1e-14) << h << " mG";
    EXPECT_GT(out.v[0], 0.003);
    EXPECT_LT(out.v[0], 0.0045);
  }
}

TEST(VendorCurve, SaturationIsClippedAndFlaggedInBothDirections) {
  using Jet = ceres::Jet<double, 1>;
  const VendorCurve curve = VendorCurve::Figure19();
  bool flag = false;
  EXPECT_EQ(curve.VoltsFromField(650.0, &flag), 4.80);
  EXPECT_TRUE(flag);
  EXPECT_EQ(curve.VoltsFromField(-1000.0, &flag), 0.02);
  EXPECT_TRUE(flag);
  EXPECT_NEAR(curve.VoltsFromField(600.0, &flag), 4.80, 1e-15);
  EXPECT_FALSE(flag);
  const Jet clipped = curve.VoltsFromField(Jet(700.0, 0), &flag);
  EXPECT_TRUE(flag);
  EXPECT_EQ(clipped.a, 4.80);
  EXPECT_EQ(clipped.v[0], 0.0);

  EXPECT_EQ(curve.FieldFromVolts(4.95, &flag), 600.0);
  EXPECT_TRUE(flag);
  EXPECT_EQ(curve.FieldFromVolts(0.0, &flag), -600.0);
  EXPECT_TRUE(flag);
  EXPECT_TRUE(std::isnan(curve.FieldFromVolts(std::nan(""), &flag)));
  EXPECT_TRUE(flag);
  EXPECT_NEAR(curve.FieldFromVolts(2.40, &flag), 0.0, 1e-12);
  EXPECT_FALSE(flag);
}

TEST(VendorCurve, LinearCurveIsExactlyLinear) {
  const VendorCurve line = VendorCurve::Linear(2.40, 0.004, 600.0);
  EXPECT_NEAR(line.VoltsFromField(123.0), 2.40 + 0.004 * 123.0, 1e-13);
  EXPECT_NEAR(line.VoltsFromField(-599.0), 2.40 - 0.004 * 599.0, 1e-13);
  EXPECT_NEAR(line.FieldFromVolts(3.0), 150.0, 1e-10);
  EXPECT_NEAR(line.SlopeVoltsPerMg(-10.0), 0.004, 1e-15);
  EXPECT_NEAR(line.MinVolts(), 0.0, 1e-15);
  EXPECT_NEAR(line.MaxVolts(), 4.80, 1e-15);
}

TEST(VendorCurve, InvalidTablesThrowInputError) {
  EXPECT_THROW(VendorCurve({0.0}, {2.4}), InputError);
  EXPECT_THROW(VendorCurve({0.0, 1.0}, {2.4}), InputError);
  EXPECT_THROW(VendorCurve({0.0, 0.0, 1.0}, {1.0, 2.0, 3.0}), InputError);   // repeated field
  EXPECT_THROW(VendorCurve({2.0, 1.0, 3.0}, {1.0, 2.0, 3.0}), InputError);   // decreasing field
  EXPECT_THROW(VendorCurve({0.0, 1.0, 2.0}, {1.0, 1.0, 3.0}), InputError);   // flat volts
  EXPECT_THROW(VendorCurve({0.0, 1.0, 2.0}, {3.0, 2.0, 1.0}), InputError);   // decreasing volts
  EXPECT_THROW(VendorCurve({0.0, std::nan(""), 2.0}, {1.0, 2.0, 3.0}), InputError);
  EXPECT_THROW(VendorCurve::Linear(2.4, -0.004, 600.0), InputError);
  EXPECT_THROW(VendorCurve::Linear(2.4, 0.004, 0.0), InputError);
  EXPECT_NO_THROW(VendorCurve({0.0, 1.0}, {1.0, 2.0}));
}

}  // namespace
}  // namespace spinaxis

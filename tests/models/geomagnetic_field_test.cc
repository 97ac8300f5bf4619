// \brief Tests of the IGRF/DGRF model (models/geomagnetic_field.h) against NOAA values,
// published DGRF coefficients, the report's White Sands numbers and analytic dipoles.
#include "models/geomagnetic_field.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "models/errors.h"

namespace spinaxis {
namespace {

const GeomagneticModel& Igrf() { return GeomagneticModel::Igrf13(); }

Geodetic AtDeg(double lat_deg, double lon_deg, double alt_m) {
  return Geodetic{DegToRad(lat_deg), DegToRad(lon_deg), alt_m};
}

// Writes `text` to a fresh file in the temp directory and returns its path.
std::string WriteTempFile(const std::string& name, const std::string& text) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() /
                                     ("spinaxis_geomag_" + std::to_string(::getpid()) + "_" + name);
  std::ofstream out(path);
  out << text;
  return path.string();
}

// Expects LoadShc(path) to throw an InputError whose message contains every string in `parts`.
void ExpectLoadError(const std::string& path, const std::vector<std::string>& parts) {
  try {
    GeomagneticModel::LoadShc(path);
    ADD_FAILURE() << "no InputError for " << path;
  } catch (const InputError& e) {
    const std::string message = e.what();
    for (const std::string& part : parts) {
      EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
    }
  }
}

// ---- NOAA reference values (independent implementation of IGRF-13). ----

// Tolerances: over NOAA's whole 612-point grid this model differs from the NOAA calculator by
// 0.3-0.6 nT RMS per component and at most 2.0 nT (Z at 10 S, 160 E), while it agrees with an
// independent textbook evaluation of IGRF13.shc to 1e-6 nT (next test): the residual is between
// NOAA's calculator and the published coefficients, not in this code. Sign, degree, radius or
// height errors cost tens to thousands of nT.
TEST(GeomagneticField, MatchesNoaaCalculatorAt2020) {
  std::ifstream in(std::string(SPINAXIS_TEST_DATA_DIR) + "/noaa_igrf_points.csv");
  ASSERT_TRUE(in) << "missing tests/data/noaa_igrf_points.csv";
  std::string line;
  bool header_seen = false;
  int points = 0;
  double sum_squared_nT2 = 0.0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (!header_seen) {
      header_seen = true;
      EXPECT_EQ(line, "decimal_year,lat_deg,lon_deg,height_km,x_north_nT,y_east_nT,z_down_nT");
      continue;
    }
    std::istringstream row(line);
    std::vector<double> v;
    std::string cell;
    while (std::getline(row, cell, ',')) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 7u) << line;
    const Eigen::Vector3d field_N_nT = Igrf().FieldN_nT(AtDeg(v[1], v[2], v[3] * 1000.0), v[0]);
    const Eigen::Vector3d xyz_nT(field_N_nT(0), field_N_nT(1), -field_N_nT(2));
    const Eigen::Vector3d noaa_xyz_nT(v[4], v[5], v[6]);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(xyz_nT(c), noaa_xyz_nT(c), 2.5) << "XYZ"[c] << " at " << line;
    }
    sum_squared_nT2 += (xyz_nT - noaa_xyz_nT).squaredNorm();
    ++points;
  }
  ASSERT_GE(points, 8);
  EXPECT_LT(std::sqrt(sum_squared_nT2 / (3.0 * points)), 0.75);  // measured 0.42 nT
}

// Values from an independent evaluation of data/IGRF13.shc (textbook Schmidt recursion in
// spherical coordinates with the geodetic -> geocentric tilt, written in Python without
// GeographicLib), X north, Y east, Z down [nT]. They pin the time interpolation (1910: degree 10,
// 1973.29: DGRF 1970-1975, 1997.5: degree 10 -> 13, 2024: secular variation) and heights.
TEST(GeomagneticField, MatchesIndependentTextbookEvaluation) {
  struct Case {
    double lat_deg, lon_deg, alt_m, year, x_nT, y_nT, z_nT;
  };
  const Case cases[] = {
      {32.38, -106.48, 1200.0, 1973.29, 25053.428139, 5166.172926, 44406.022994},
      {65.0, -147.0, 120000.0, 2024.0, 11404.524219, 3197.138027, 51965.412338},
      {-45.0, -70.0, 0.0, 1910.0, 25520.496214, 7572.196860, -24296.993171},
      {-75.0, 120.0, 50000.0, 1997.5, -6798.293225, -7431.280130, -60388.159576},
  };
  for (const Case& c : cases) {
    const Eigen::Vector3d b = Igrf().FieldN_nT(AtDeg(c.lat_deg, c.lon_deg, c.alt_m), c.year);
    EXPECT_NEAR(b(0), c.x_nT, 1e-3) << c.lat_deg << " " << c.lon_deg << " " << c.year;
    EXPECT_NEAR(b(1), c.y_nT, 1e-3) << c.lat_deg << " " << c.lon_deg << " " << c.year;
    EXPECT_NEAR(-b(2), c.z_nT, 1e-3) << c.lat_deg << " " << c.lon_deg << " " << c.year;
  }
}

// ---- Reader: published DGRF coefficients and the file's epochs. ----

TEST(GeomagneticField, ReadsPublishedDgrf1975Coefficients) {
  const GeomagneticModel& m = Igrf();
  EXPECT_DOUBLE_EQ(m.g(1, 0, 1975.0), -30100.0);
  EXPECT_DOUBLE_EQ(m.g(1, 1, 1975.0), -2013.0);
  EXPECT_DOUBLE_EQ(m.h(1, 1, 1975.0), 5675.0);
  // More DGRF 1975 values from the published table (as in data/IGRF13.shc).
  EXPECT_DOUBLE_EQ(m.g(2, 0, 1975.0), -1902.0);
  EXPECT_DOUBLE_EQ(m.h(2, 2, 1975.0), -68.0);
  EXPECT_DOUBLE_EQ(m.g(3, 3, 1975.0), 830.0);
  EXPECT_DOUBLE_EQ(m.h(1, 0, 1975.0), 0.0);
  // IGRF 2020 and the 2025 predictive column.
  EXPECT_DOUBLE_EQ(m.g(1, 0, 2020.0), -29404.8);
  EXPECT_DOUBLE_EQ(m.h(13, 13, 2020.0), -0.6);
  EXPECT_DOUBLE_EQ(m.g(1, 0, 2025.0), -29376.2);
  // 1972.5 is midway between DGRF 1970 (-30220) and DGRF 1975 (-30100).
  EXPECT_NEAR(m.g(1, 0, 1972.5), -30160.0, 1e-9);
  EXPECT_NEAR(m.h(1, 1, 1972.5), 0.5 * (5737.0 + 5675.0), 1e-9);
}

TEST(GeomagneticField, EpochsAndDegreesOfIgrf13) {
  const GeomagneticModel& m = Igrf();
  EXPECT_EQ(m.MinYear(), 1900.0);
  EXPECT_EQ(m.MaxYear(), 2025.0);
  EXPECT_EQ(m.MaxDegree(), 13);
  ASSERT_EQ(m.EpochsYear().size(), 26u);
  EXPECT_EQ(m.EpochsYear()[19], 1995.0);
  EXPECT_EQ(m.DegreeAtEpoch(0), 10);   // 1900
  EXPECT_EQ(m.DegreeAtEpoch(19), 10);  // 1995
  EXPECT_EQ(m.DegreeAtEpoch(20), 13);  // 2000
  EXPECT_EQ(m.DegreeAtEpoch(25), 13);  // 2025
  EXPECT_EQ(m.AtYear(1973.29).Degree(), 10);
  EXPECT_EQ(m.AtYear(1997.5).Degree(), 13);
  EXPECT_EQ(m.g(11, 0, 1990.0), 0.0);
  EXPECT_THROW(m.g(14, 0, 2000.0), InputError);
  EXPECT_THROW(m.g(2, 3, 2000.0), InputError);
  EXPECT_THROW(m.h(0, 0, 2000.0), InputError);
}

// ---- The report's numbers for A09.209-1 (White Sands, 16 April 1973). ----

TEST(GeomagneticField, WhiteSands1973MatchesReport) {
  const double year = 1973.29;  // 1973-04-16
  const Geodetic pad = AtDeg(32.38, -106.48, 1200.0);
  const FieldElements e = FieldElementsFromN(Igrf().FieldN_nT(pad, year));
  EXPECT_NEAR(e.total_nT / kNanoteslaPerMilligauss, 512.0, 5.0);
  EXPECT_NEAR(RadToDeg(e.inclination_rad), 60.0, 0.5);
  EXPECT_NEAR(RadToDeg(e.declination_rad), 11.6, 0.5);
  EXPECT_GT(e.down_nT, 0.0);  // northern hemisphere: field dips down

  // mG and nT interfaces agree.
  const Eigen::Vector3d field_N_mG = Igrf().FieldN_mG(pad, year);
  EXPECT_NEAR(field_N_mG.norm(), e.total_nT / 100.0, 1e-9);

  // About 7% weaker at 150 km.
  const double total_150km_nT = Igrf().FieldN_nT(AtDeg(32.38, -106.48, 150000.0), year).norm();
  const double weakening = 1.0 - total_150km_nT / e.total_nT;
  EXPECT_GT(weakening, 0.05);
  EXPECT_LT(weakening, 0.09);
}

// ---- Time: secular-variation extrapolation and range. ----

TEST(GeomagneticField, SecularVariationIsLinearTo2025Column) {
  const GeomagneticModel& m = Igrf();
  EXPECT_NEAR(m.g(1, 0, 2022.5), 0.5 * (-29404.8 + -29376.2), 1e-9);
  EXPECT_NEAR(m.h(1, 1, 2022.5), 0.5 * (4652.5 + 4523.0), 1e-9);
  EXPECT_NEAR(m.g(13, 1, 2021.0),
              m.g(13, 1, 2020.0) + 0.2 * (m.g(13, 1, 2025.0) - m.g(13, 1, 2020.0)), 1e-9);
  // The field is linear in the coefficients, so its value at 2022.5 is the mean of 2020 and 2025.
  const Geodetic p = AtDeg(-35.0, 60.0, 300000.0);
  const Eigen::Vector3d mid = m.FieldN_nT(p, 2022.5);
  const Eigen::Vector3d mean = 0.5 * (m.FieldN_nT(p, 2020.0) + m.FieldN_nT(p, 2025.0));
  EXPECT_LT((mid - mean).norm(), 1e-6);
}

TEST(GeomagneticField, YearsOutsideModelThrow) {
  const GeomagneticModel& m = Igrf();
  const Geodetic p = AtDeg(32.38, -106.48, 1200.0);
  EXPECT_THROW(m.AtYear(1899.99), InputError);
  EXPECT_THROW(m.AtYear(2025.01), InputError);
  EXPECT_THROW(m.FieldN_nT(p, 2030.0), InputError);
  EXPECT_THROW(m.g(1, 0, 1850.0), InputError);
  EXPECT_THROW(m.AtYear(std::numeric_limits<double>::quiet_NaN()), InputError);
  EXPECT_NO_THROW(m.FieldN_nT(p, 1900.0));
  EXPECT_NO_THROW(m.FieldN_nT(p, 2025.0));
  EXPECT_THROW(m.FieldN_nT(Geodetic{2.0, 0.0, 0.0}, 2000.0), InputError);  // lat > 90 deg
}

// ---- Signs and scale against an analytic dipole (independent of IGRF). ----

TEST(GeomagneticField, AnalyticDipoleSignsAndTimeInterpolation) {
  // g10 = -30000 -> -29000 nT over 2000..2010, h11 = 5000 nT, g11 = 0.
  const std::string path = WriteTempFile("dipole.shc",
                                         "# synthetic dipole\n"
                                         "1 1 2 2 1 2000.0 2010.0\n"
                                         "  2000.0 2010.0\n"
                                         " 1  0 -30000 -29000\n"
                                         " 1  1      0      0\n"
                                         " 1 -1   5000   5000\n");
  const GeomagneticModel m = GeomagneticModel::LoadShc(path);
  const double a = 6371200.0, r_eq = 6378137.0, r_pole = 6356752.314245;
  const double k_eq = std::pow(a / r_eq, 3);
  const double g10 = -29500.0;  // at 2005.0
  // V = a (a/r)^2 [g10 cos(colat) + h11 sin(colat) sin(lon)]; B = -grad V.
  // Equator, lon 0: north = -B_colat = -g10 k, east = -h11 cos(lon) k, up = B_r = 0.
  Eigen::Vector3d b = m.FieldN_nT(AtDeg(0.0, 0.0, 0.0), 2005.0);
  EXPECT_NEAR(b(0), -g10 * k_eq, 1e-6);
  EXPECT_NEAR(b(1), -5000.0 * k_eq, 1e-6);
  EXPECT_NEAR(b(2), 0.0, 1e-6);
  // Equator, lon 90 E: up = 2 h11 k, east = 0.
  b = m.FieldN_nT(AtDeg(0.0, 90.0, 0.0), 2005.0);
  EXPECT_NEAR(b(0), -g10 * k_eq, 1e-6);
  EXPECT_NEAR(b(1), 0.0, 1e-6);
  EXPECT_NEAR(b(2), 2.0 * 5000.0 * k_eq, 1e-6);
  // North pole: up = 2 g10 (a/r)^3 (negative: the field points down).
  b = m.FieldN_nT(AtDeg(90.0, 0.0, 0.0), 2005.0);
  EXPECT_NEAR(b(2), 2.0 * g10 * std::pow(a / r_pole, 3), 1e-6);
  // Height: 100 km above the equator.
  b = m.FieldN_nT(AtDeg(0.0, 0.0, 100000.0), 2010.0);
  EXPECT_NEAR(b(0), 29000.0 * std::pow(a / (r_eq + 100000.0), 3), 1e-6);
  std::filesystem::remove(path);
}

// ---- Caching and FieldAtEpoch. ----

TEST(GeomagneticField, CachedAndFrozenEvaluationsAgreeAcrossThreads) {
  const GeomagneticModel& m = Igrf();
  const std::vector<double> years = {1973.29, 2001.0, 1973.29, 2024.0};
  const Geodetic p = AtDeg(65.0, -147.0, 120000.0);
  std::vector<Eigen::Vector3d> expected;
  for (double y : years) expected.push_back(m.AtYear(y).FieldN_nT(p));
  EXPECT_GT((expected[0] - expected[1]).norm(), 100.0);  // the years really differ
  EXPECT_EQ(m.AtYear(1973.29).DecimalYear(), 1973.29);

  std::vector<int> mismatches(4, 0);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 200; ++i) {
        const int k = (i + t) % static_cast<int>(years.size());
        if (m.FieldN_nT(p, years[k]) != expected[k]) ++mismatches[t];
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (int t = 0; t < 4; ++t) EXPECT_EQ(mismatches[t], 0) << "thread " << t;
}

TEST(GeomagneticField, FieldElementsFromNeu) {
  const FieldElements e = FieldElementsFromN(Eigen::Vector3d(3.0, 4.0, -12.0));
  EXPECT_DOUBLE_EQ(e.north_nT, 3.0);
  EXPECT_DOUBLE_EQ(e.east_nT, 4.0);
  EXPECT_DOUBLE_EQ(e.down_nT, 12.0);
  EXPECT_DOUBLE_EQ(e.horizontal_nT, 5.0);
  EXPECT_DOUBLE_EQ(e.total_nT, 13.0);
  EXPECT_NEAR(e.inclination_rad, std::atan2(12.0, 5.0), 1e-15);
  EXPECT_NEAR(e.declination_rad, std::atan2(4.0, 3.0), 1e-15);
  // West declination is negative.
  EXPECT_LT(FieldElementsFromN(Eigen::Vector3d(1.0, -0.2, 0.0)).declination_rad, 0.0);
}

// ---- Malformed files. ----

TEST(GeomagneticField, MalformedShcFilesNameTheLine) {
  const std::string good_head =
      "# test\n"                   // line 1
      "1 1 2 2 1 2000.0 2010.0\n"  // line 2
      " 2000.0 2010.0\n";          // line 3
  {
    const std::string path = WriteTempFile("bad_number.shc", good_head +
                                                                 " 1  0 -30000 -29000\n"
                                                                 " 1  1   12x0      0\n"
                                                                 " 1 -1   5000   5000\n");
    ExpectLoadError(path, {path, "line 5", "12x0"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("bad_columns.shc", good_head +
                                                                  " 1  0 -30000\n"
                                                                  " 1  1      0      0\n"
                                                                  " 1 -1   5000   5000\n");
    ExpectLoadError(path, {path, "line 4"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("missing_row.shc", good_head +
                                                                  " 1  0 -30000 -29000\n"
                                                                  " 1 -1   5000   5000\n");
    ExpectLoadError(path, {path, "line 5", "g(1,1)"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("duplicate_row.shc", good_head +
                                                                    " 1  0 -30000 -29000\n"
                                                                    " 1  0 -30000 -29000\n"
                                                                    " 1  1      0      0\n"
                                                                    " 1 -1   5000   5000\n");
    ExpectLoadError(path, {path, "line 5", "twice"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("bad_degree.shc", good_head +
                                                                 " 1  0 -30000 -29000\n"
                                                                 " 2  1      0      0\n");
    ExpectLoadError(path, {path, "line 5"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("bad_epochs.shc",
                                           "1 1 2 2 1 2000.0 2010.0\n"
                                           " 2000.0\n");
    ExpectLoadError(path, {path, "line 2", "epochs"});
    std::filesystem::remove(path);
  }
  {
    const std::string path = WriteTempFile("bad_header.shc", "# only a comment\n1 1 two 2 1\n");
    ExpectLoadError(path, {path, "line 2", "N_TIMES"});
    std::filesystem::remove(path);
  }
  ExpectLoadError("/nonexistent/IGRF99.shc", {"/nonexistent/IGRF99.shc"});
}

}  // namespace
}  // namespace spinaxis

#include "estimator/bundle.h"

#include <cmath>
#include <filesystem>
#include <limits>

#include "estimator/version.h"
#include "models/frames.h"

namespace spinaxis {

namespace {

namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr size_t kMaxErrorsPerFile = 50;
constexpr double kQuaternionNormTolerance = 1e-6;
constexpr double kAttitudeConsistencyTolerance_deg = 0.01;

CsvColumnSpec Column(const std::string& name, const std::string& unit, double min = -HUGE_VAL,
                     double max = HUGE_VAL, const std::string& range_name = "") {
  CsvColumnSpec c;
  c.name = name;
  c.unit = unit;
  c.min = min;
  c.max = max;
  c.range_name = range_name;
  return c;
}

CsvColumnSpec TimeColumn() { return Column("t", "s"); }

void AddError(CsvReadResult* result, InputIssue issue) {
  if (result->errors.size() < kMaxErrorsPerFile) {
    result->errors.push_back(std::move(issue));
  } else {
    ++result->errors_not_listed;
  }
}

// Column j of the table converted by `scale`, or an empty vector when absent.
std::vector<double> Scaled(const CsvTable& table, const std::string& name, double scale = 1.0) {
  const int j = table.Find(name);
  if (j < 0) return {};
  std::vector<double> out = table.columns[static_cast<size_t>(j)];
  if (scale != 1.0) {
    for (double& v : out) v *= scale;
  }
  return out;
}

// Whether every required column is there (otherwise the read already has an error).
bool HasAll(const CsvTable& table, const CsvTableSpec& spec) {
  for (const auto& c : spec.columns) {
    if (c.required && !table.Has(c.name)) return false;
  }
  return true;
}

template <typename T>
T ThrowIfErrors(CsvReadResult& result, T value) {
  if (!result.errors.empty()) throw LocatedInputError(result.errors.front());
  return value;
}

// Unit quaternion from qw..qz columns of row i; errors when the norm is off.
std::vector<AttitudeSample> AttitudeColumns(CsvReadResult* result) {
  const CsvTable& t = result->table;
  std::vector<AttitudeSample> out;
  if (!t.Has("t") || !t.Has("axis_el_deg") || !t.Has("axis_az_deg") || !t.Has("roll_deg") ||
      !t.Has("qw") || !t.Has("qx") || !t.Has("qy") || !t.Has("qz")) {
    return out;
  }
  const auto& time = t.Column("t");
  const auto& el = t.Column("axis_el_deg");
  const auto& az = t.Column("axis_az_deg");
  const auto& roll = t.Column("roll_deg");
  const auto& qw = t.Column("qw");
  const auto& qx = t.Column("qx");
  const auto& qy = t.Column("qy");
  const auto& qz = t.Column("qz");
  const int qw_col = t.Find("qw") + 1;
  out.reserve(t.rows());
  for (size_t i = 0; i < t.rows(); ++i) {
    AttitudeSample s;
    s.t_s = time[i];
    s.axis_el_rad = DegToRad(el[i]);
    s.axis_az_rad = DegToRad(az[i]);
    s.roll_rad = DegToRad(roll[i]);
    Eigen::Quaterniond q(qw[i], qx[i], qy[i], qz[i]);
    const double norm = q.norm();
    if (!(std::fabs(norm - 1.0) <= kQuaternionNormTolerance)) {
      AddError(result, {t.path, t.row_line[i], qw_col, "qw",
                        "quaternion (qw,qx,qy,qz) has norm " + FormatRoundTrip(norm) +
                            ", expected 1 within 1e-6"});
      continue;
    }
    q.normalize();
    const Eigen::Quaterniond q_angles(RotationNedFromAxisRoll(s.axis_el_rad, s.axis_az_rad, s.roll_rad));
    const double mismatch_deg = RadToDeg(q.angularDistance(q_angles));
    if (!(mismatch_deg <= kAttitudeConsistencyTolerance_deg)) {
      char buffer[64];
      std::snprintf(buffer, sizeof(buffer), "%.3g", mismatch_deg);
      AddError(result,
               {t.path, t.row_line[i], qw_col, "qw",
                std::string("axis_el_deg, axis_az_deg, roll_deg and the quaternion describe attitudes ") +
                    buffer + " deg apart (tolerance 0.01 deg); the quaternion must be q_NED_B, body -> "
                    "north-east-DOWN, scalar first"});
      continue;
    }
    s.q_NED_B = q;
    out.push_back(s);
  }
  return out;
}

std::vector<double> Degrees(const std::vector<double>& rad) {
  std::vector<double> out(rad.size());
  for (size_t i = 0; i < rad.size(); ++i) out[i] = RadToDeg(rad[i]);
  return out;
}

void CheckSameLength(const std::string& path, size_t n, size_t m, const std::string& what) {
  if (n != m) {
    throw ComputationError("writing " + path + ": " + what + " has " + std::to_string(m) +
                           " values, t has " + std::to_string(n));
  }
}

// Standard form of a quaternion for files: unit, qw >= 0.
Eigen::Quaterniond Canonical(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond u = q.normalized();
  if (u.w() < 0.0) u.coeffs() = -u.coeffs();
  return u;
}

void AppendAttitudeColumns(const std::vector<AttitudeSample>& samples,
                           std::vector<std::vector<double>>& columns) {
  columns.assign(8, std::vector<double>(samples.size()));
  for (size_t i = 0; i < samples.size(); ++i) {
    const AttitudeSample& s = samples[i];
    const Eigen::Quaterniond q = Canonical(s.q_NED_B);
    columns[0][i] = s.t_s;
    columns[1][i] = RadToDeg(s.axis_el_rad);
    columns[2][i] = RadToDeg(s.axis_az_rad);
    columns[3][i] = RadToDeg(s.roll_rad);
    columns[4][i] = q.w();
    columns[5][i] = q.x();
    columns[6][i] = q.y();
    columns[7][i] = q.z();
  }
}

const std::vector<std::string> kAttitudeHeader = {"t", "axis_el_deg", "axis_az_deg", "roll_deg",
                                                  "qw", "qx", "qy", "qz"};
const std::vector<std::string> kSolutionSigmaHeader = {"sigma_axis_deg", "cov_ee_deg2",
                                                       "cov_ea_deg2", "cov_aa_deg2"};

void RequireRelative(const std::string& file, const std::string& key) {
  if (file.empty() || fs::path(file).is_absolute()) {
    throw InputError("WriteBundle: " + key + " = '" + file +
                     "' must be a file name relative to the bundle folder");
  }
}

std::string Join(const std::string& dir, const std::string& file) {
  return (fs::path(dir) / file).string();
}

bool Exists(const std::string& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

}  // namespace

// ---- Small members ----

size_t LunarReadouts::CountWithAngle() const {
  size_t n = 0;
  for (double a : angle_rad) n += std::isnan(a) ? 0 : 1;
  return n;
}

const std::vector<double>* NamedSeries::Find(const std::string& name) const {
  for (size_t k = 0; k < names.size(); ++k) {
    if (names[k] == name) return &values[k];
  }
  return nullptr;
}

AttitudeSample AttitudeSampleFromRotation(double t_s, const Eigen::Matrix3d& R_NED_B) {
  const AxisRoll a = AxisRollFromRotation(R_NED_B);
  AttitudeSample s;
  s.t_s = t_s;
  s.axis_el_rad = a.el_rad;
  s.axis_az_rad = a.az_rad;
  s.roll_rad = a.roll_rad;
  s.q_NED_B = Canonical(Eigen::Quaterniond(R_NED_B));
  return s;
}

// ---- Specs ----

CsvTableSpec MagnetometerCsvSpec(double telemetry_min_v, double telemetry_max_v) {
  CsvTableSpec spec;
  spec.columns = {TimeColumn()};
  for (const char* name : {"x_v", "y_v", "z_v"}) {
    spec.columns.push_back(Column(name, "V", telemetry_min_v, telemetry_max_v, "telemetry range"));
  }
  return spec;
}

CsvTableSpec LunarSensorCsvSpec(double angle_min_rad, double angle_max_rad) {
  CsvTableSpec spec;
  // The config's range back in degrees, snapped to 1e-9 deg so that -26 deg reads as -26 again.
  const auto snap = [](double rad) { return std::round(RadToDeg(rad) * 1e9) / 1e9; };
  CsvColumnSpec angle = Column("angle_deg", "deg", snap(angle_min_rad), snap(angle_max_rad),
                               "sensor's angle range");
  angle.allow_empty = true;
  spec.columns = {TimeColumn(), angle};
  return spec;
}

CsvTableSpec LunarAnglesCsvSpec() {
  CsvTableSpec spec;
  CsvColumnSpec sigma = Column("sigma_deg", "deg", 0.0, 180.0, "range of a sigma");
  sigma.min_open = true;
  spec.columns = {TimeColumn(), Column("angle_deg", "deg", -180.0, 180.0, "angle range"), sigma,
                  Column("sigma_t", "s", 0.0, 3600.0, "range of a time sigma")};
  return spec;
}

CsvTableSpec NamedSeriesCsvSpec() {
  CsvTableSpec spec;
  spec.columns = {TimeColumn()};
  spec.extra_columns_are_channels = true;
  return spec;
}

CsvTableSpec TrajectoryCsvSpec() {
  CsvTableSpec spec;
  spec.columns = {TimeColumn(),
                  Column("lat_deg", "deg", -90.0, 90.0, "latitude range"),
                  Column("lon_deg", "deg", -180.0, 360.0, "longitude range"),
                  Column("alt_m", "m", -1.0e4, 1.0e8, "plausible altitude range"),
                  Column("v_north_mps", "m/s", -2.0e4, 2.0e4, "plausible speed range"),
                  Column("v_east_mps", "m/s", -2.0e4, 2.0e4, "plausible speed range"),
                  Column("v_up_mps", "m/s", -2.0e4, 2.0e4, "plausible speed range")};
  spec.min_rows = 2;
  return spec;
}

CsvTableSpec TruthCsvSpec() {
  CsvTableSpec spec;
  spec.columns = {TimeColumn(),
                  Column("axis_el_deg", "deg", -90.0, 90.0, "elevation range"),
                  Column("axis_az_deg", "deg", -360.0, 360.0, "azimuth range"),
                  Column("roll_deg", "deg", -360.0, 360.0, "roll range"),
                  Column("qw", "", -1.0 - 1e-6, 1.0 + 1e-6, "quaternion range"),
                  Column("qx", "", -1.0 - 1e-6, 1.0 + 1e-6, "quaternion range"),
                  Column("qy", "", -1.0 - 1e-6, 1.0 + 1e-6, "quaternion range"),
                  Column("qz", "", -1.0 - 1e-6, 1.0 + 1e-6, "quaternion range")};
  return spec;
}

CsvTableSpec AttitudeCsvSpec() {
  CsvTableSpec spec = TruthCsvSpec();
  for (const auto& name : kSolutionSigmaHeader) {
    const bool is_cross = name == "cov_ea_deg2";
    CsvColumnSpec c = Column(name, name == "sigma_axis_deg" ? "deg" : "deg^2",
                             is_cross ? -HUGE_VAL : 0.0, HUGE_VAL, is_cross ? "" : "range >= 0");
    c.allow_empty = true;  // not available (e.g. a rank-deficient covariance)
    spec.columns.push_back(c);
  }
  spec.extra_columns_are_channels = true;  // extra columns are welcome
  spec.extra_columns_allow_empty = true;
  return spec;
}

// ---- Conversions ----

MagnetometerSamples MagnetometerFromTable(CsvReadResult* result) {
  const CsvTable& t = result->table;
  MagnetometerSamples m;
  m.t_s = Scaled(t, "t");
  m.x_v = Scaled(t, "x_v");
  m.y_v = Scaled(t, "y_v");
  m.z_v = Scaled(t, "z_v");
  if (m.x_v.size() != m.t_s.size() || m.y_v.size() != m.t_s.size() || m.z_v.size() != m.t_s.size()) {
    return {};  // a required column is missing: already an error
  }
  return m;
}

LunarReadouts LunarReadoutsFromTable(CsvReadResult* result) {
  LunarReadouts l;
  l.t_s = Scaled(result->table, "t");
  l.angle_rad = Scaled(result->table, "angle_deg", kDegToRad);
  if (l.angle_rad.size() != l.t_s.size()) return {};
  return l;
}

LunarAngles LunarAnglesFromTable(CsvReadResult* result) {
  const CsvTable& t = result->table;
  LunarAngles a;
  if (!HasAll(t, LunarAnglesCsvSpec())) return a;
  a.t_s = Scaled(t, "t");
  a.angle_rad = Scaled(t, "angle_deg", kDegToRad);
  a.sigma_rad = Scaled(t, "sigma_deg", kDegToRad);
  a.sigma_t_s = Scaled(t, "sigma_t");
  return a;
}

NamedSeries NamedSeriesFromTable(CsvReadResult* result) {
  const CsvTable& t = result->table;
  NamedSeries s;
  if (!t.Has("t")) return s;
  if (t.header.size() < 2) {
    AddError(result, {t.path, 1, 0, "", "no channel columns: expected 't,<name>,...'"});
    return s;
  }
  s.t_s = t.Column("t");
  for (size_t j = 0; j < t.header.size(); ++j) {
    if (t.header[j] == "t") continue;
    s.names.push_back(t.header[j]);
    s.values.push_back(t.columns[j]);
  }
  return s;
}

std::vector<TrajectorySample> TrajectoryFromTable(CsvReadResult* result) {
  const CsvTable& t = result->table;
  std::vector<TrajectorySample> out;
  if (!HasAll(t, TrajectoryCsvSpec())) return out;
  const auto& time = t.Column("t");
  const auto& lat = t.Column("lat_deg");
  const auto& lon = t.Column("lon_deg");
  const auto& alt = t.Column("alt_m");
  const auto& vn = t.Column("v_north_mps");
  const auto& ve = t.Column("v_east_mps");
  const auto& vu = t.Column("v_up_mps");
  out.resize(t.rows());
  for (size_t i = 0; i < t.rows(); ++i) {
    out[i] = {time[i], lat[i], lon[i], alt[i], vn[i], ve[i], vu[i]};
  }
  return out;
}

std::vector<AttitudeSample> TruthFromTable(CsvReadResult* result) { return AttitudeColumns(result); }

AttitudeSolution AttitudeSolutionFromTable(CsvReadResult* result) {
  AttitudeSolution solution;
  const CsvTable& t = result->table;
  if (!HasAll(t, AttitudeCsvSpec())) return solution;
  // Covariance sanity per row (before AttitudeColumns drops rows, so use the table's rows).
  const auto& sigma = t.Column("sigma_axis_deg");
  const auto& ee = t.Column("cov_ee_deg2");
  const auto& ea = t.Column("cov_ea_deg2");
  const auto& aa = t.Column("cov_aa_deg2");
  const int sigma_col = t.Find("sigma_axis_deg") + 1;
  const int ea_col = t.Find("cov_ea_deg2") + 1;
  std::vector<bool> row_ok(t.rows(), true);
  for (size_t i = 0; i < t.rows(); ++i) {
    const bool any_nan = std::isnan(sigma[i]) || std::isnan(ee[i]) || std::isnan(ea[i]) || std::isnan(aa[i]);
    const bool all_nan = std::isnan(sigma[i]) && std::isnan(ee[i]) && std::isnan(ea[i]) && std::isnan(aa[i]);
    if (any_nan && !all_nan) {
      AddError(result, {t.path, t.row_line[i], sigma_col, "sigma_axis_deg",
                        "sigma_axis_deg and cov_*_deg2 must be all present or all empty"});
      row_ok[i] = false;
      continue;
    }
    if (all_nan) continue;
    if (!(ea[i] * ea[i] <= ee[i] * aa[i] * (1.0 + 1e-9) + 1e-300)) {
      AddError(result, {t.path, t.row_line[i], ea_col, "cov_ea_deg2",
                        "covariance is not positive semi-definite: cov_ea^2 > cov_ee * cov_aa"});
      row_ok[i] = false;
      continue;
    }
    const double expected = std::sqrt(ee[i] + aa[i]);
    if (!(std::fabs(sigma[i] - expected) <= 1e-3 * expected + 1e-6)) {
      AddError(result, {t.path, t.row_line[i], sigma_col, "sigma_axis_deg",
                        FormatRoundTrip(sigma[i]) + " deg is not sqrt(cov_ee_deg2 + cov_aa_deg2) = " +
                            FormatRoundTrip(expected) + " deg"});
      row_ok[i] = false;
    }
  }
  // Attitude columns (drops rows with a bad quaternion; keep rows aligned via the time column).
  const std::vector<AttitudeSample> attitudes = AttitudeColumns(result);
  const auto& time = t.Column("t");
  std::vector<size_t> extra_index;
  for (size_t j = 0; j < t.header.size(); ++j) {
    bool known = false;
    for (const auto& c : AttitudeCsvSpec().columns) known = known || c.name == t.header[j];
    if (!known) {
      solution.extra_names.push_back(t.header[j]);
      solution.extra_values.emplace_back();
      extra_index.push_back(j);
    }
  }
  size_t k = 0;  // walks `attitudes` (a subsequence of the rows, same order)
  constexpr double kDeg2 = kDegToRad * kDegToRad;
  for (size_t i = 0; i < t.rows(); ++i) {
    const bool have_attitude = k < attitudes.size() && attitudes[k].t_s == time[i];
    if (!have_attitude) continue;
    const AttitudeSample& a = attitudes[k++];
    if (!row_ok[i]) continue;
    SolutionAttitudeRow row;
    row.attitude = a;
    row.sigma_axis_rad = sigma[i] * kDegToRad;
    row.cov_ee_rad2 = ee[i] * kDeg2;
    row.cov_ea_rad2 = ea[i] * kDeg2;
    row.cov_aa_rad2 = aa[i] * kDeg2;
    solution.rows.push_back(row);
    for (size_t e = 0; e < extra_index.size(); ++e) {
      solution.extra_values[e].push_back(t.columns[extra_index[e]][i]);
    }
  }
  return solution;
}

// ---- Strict readers and writers ----

MagnetometerSamples ReadMagnetometerCsv(const std::string& path, double telemetry_min_v,
                                        double telemetry_max_v) {
  CsvReadResult r = ReadCsvCollect(path, MagnetometerCsvSpec(telemetry_min_v, telemetry_max_v), 1);
  MagnetometerSamples m = MagnetometerFromTable(&r);
  return ThrowIfErrors(r, std::move(m));
}

void WriteMagnetometerCsv(const std::string& path, const MagnetometerSamples& m) {
  CheckSameLength(path, m.size(), m.x_v.size(), "x_v");
  CheckSameLength(path, m.size(), m.y_v.size(), "y_v");
  CheckSameLength(path, m.size(), m.z_v.size(), "z_v");
  WriteCsvAtomic(path, {"t", "x_v", "y_v", "z_v"}, {m.t_s, m.x_v, m.y_v, m.z_v});
}

LunarReadouts ReadLunarSensorCsv(const std::string& path, double angle_min_rad, double angle_max_rad) {
  CsvReadResult r = ReadCsvCollect(path, LunarSensorCsvSpec(angle_min_rad, angle_max_rad), 1);
  LunarReadouts l = LunarReadoutsFromTable(&r);
  return ThrowIfErrors(r, std::move(l));
}

void WriteLunarSensorCsv(const std::string& path, const LunarReadouts& l) {
  CheckSameLength(path, l.size(), l.angle_rad.size(), "angle_deg");
  WriteCsvAtomic(path, {"t", "angle_deg"}, {l.t_s, Degrees(l.angle_rad)}, {"angle_deg"});
}

LunarAngles ReadLunarAnglesCsv(const std::string& path) {
  CsvReadResult r = ReadCsvCollect(path, LunarAnglesCsvSpec(), 1);
  LunarAngles a = LunarAnglesFromTable(&r);
  return ThrowIfErrors(r, std::move(a));
}

void WriteLunarAnglesCsv(const std::string& path, const LunarAngles& a) {
  CheckSameLength(path, a.size(), a.angle_rad.size(), "angle_deg");
  CheckSameLength(path, a.size(), a.sigma_rad.size(), "sigma_deg");
  CheckSameLength(path, a.size(), a.sigma_t_s.size(), "sigma_t");
  WriteCsvAtomic(path, {"t", "angle_deg", "sigma_deg", "sigma_t"},
                 {a.t_s, Degrees(a.angle_rad), Degrees(a.sigma_rad), a.sigma_t_s});
}

NamedSeries ReadNamedSeriesCsv(const std::string& path) {
  CsvReadResult r = ReadCsvCollect(path, NamedSeriesCsvSpec(), 1);
  NamedSeries s = NamedSeriesFromTable(&r);
  return ThrowIfErrors(r, std::move(s));
}

void WriteNamedSeriesCsv(const std::string& path, const NamedSeries& s) {
  if (s.names.size() != s.values.size() || s.names.empty()) {
    throw ComputationError("writing " + path + ": need at least one channel and one name per channel");
  }
  std::vector<std::string> header = {"t"};
  std::vector<std::vector<double>> columns = {s.t_s};
  for (size_t k = 0; k < s.names.size(); ++k) {
    CheckSameLength(path, s.size(), s.values[k].size(), s.names[k]);
    header.push_back(s.names[k]);
    columns.push_back(s.values[k]);
  }
  WriteCsvAtomic(path, header, columns);
}

std::vector<TrajectorySample> ReadTrajectoryCsv(const std::string& path) {
  CsvReadResult r = ReadCsvCollect(path, TrajectoryCsvSpec(), 1);
  std::vector<TrajectorySample> s = TrajectoryFromTable(&r);
  return ThrowIfErrors(r, std::move(s));
}

void WriteTrajectoryCsv(const std::string& path, const std::vector<TrajectorySample>& samples) {
  std::vector<std::vector<double>> c(7, std::vector<double>(samples.size()));
  for (size_t i = 0; i < samples.size(); ++i) {
    const TrajectorySample& s = samples[i];
    c[0][i] = s.t_s;
    c[1][i] = s.lat_deg;
    c[2][i] = s.lon_deg;
    c[3][i] = s.alt_m;
    c[4][i] = s.v_north_mps;
    c[5][i] = s.v_east_mps;
    c[6][i] = s.v_up_mps;
  }
  WriteCsvAtomic(path, {"t", "lat_deg", "lon_deg", "alt_m", "v_north_mps", "v_east_mps", "v_up_mps"}, c);
}

std::vector<AttitudeSample> ReadTruthCsv(const std::string& path) {
  CsvReadResult r = ReadCsvCollect(path, TruthCsvSpec(), 1);
  std::vector<AttitudeSample> s = TruthFromTable(&r);
  return ThrowIfErrors(r, std::move(s));
}

void WriteTruthCsv(const std::string& path, const std::vector<AttitudeSample>& samples) {
  std::vector<std::vector<double>> columns;
  AppendAttitudeColumns(samples, columns);
  WriteCsvAtomic(path, kAttitudeHeader, columns);
}

AttitudeSolution ReadAttitudeCsv(const std::string& path) {
  CsvReadResult r = ReadCsvCollect(path, AttitudeCsvSpec(), 1);
  AttitudeSolution s = AttitudeSolutionFromTable(&r);
  return ThrowIfErrors(r, std::move(s));
}

void WriteAttitudeCsv(const std::string& path, const AttitudeSolution& solution) {
  std::vector<AttitudeSample> attitudes;
  attitudes.reserve(solution.rows.size());
  for (const auto& row : solution.rows) attitudes.push_back(row.attitude);
  std::vector<std::vector<double>> columns;
  AppendAttitudeColumns(attitudes, columns);
  std::vector<std::string> header = kAttitudeHeader;
  std::vector<std::string> empty_for_nan;
  constexpr double kDeg2 = kRadToDeg * kRadToDeg;
  std::vector<std::vector<double>> sigma(4, std::vector<double>(solution.rows.size()));
  for (size_t i = 0; i < solution.rows.size(); ++i) {
    const auto& row = solution.rows[i];
    sigma[0][i] = row.sigma_axis_rad * kRadToDeg;
    sigma[1][i] = row.cov_ee_rad2 * kDeg2;
    sigma[2][i] = row.cov_ea_rad2 * kDeg2;
    sigma[3][i] = row.cov_aa_rad2 * kDeg2;
  }
  for (size_t k = 0; k < 4; ++k) {
    header.push_back(kSolutionSigmaHeader[k]);
    columns.push_back(std::move(sigma[k]));
    empty_for_nan.push_back(kSolutionSigmaHeader[k]);
  }
  if (solution.extra_names.size() != solution.extra_values.size()) {
    throw ComputationError("writing " + path + ": extra_names and extra_values differ in length");
  }
  for (size_t k = 0; k < solution.extra_names.size(); ++k) {
    for (const auto& h : header) {
      if (h == solution.extra_names[k]) {
        throw ComputationError("writing " + path + ": extra column '" + h + "' duplicates a column");
      }
    }
    CheckSameLength(path, solution.rows.size(), solution.extra_values[k].size(), solution.extra_names[k]);
    header.push_back(solution.extra_names[k]);
    columns.push_back(solution.extra_values[k]);
    empty_for_nan.push_back(solution.extra_names[k]);
  }
  WriteCsvAtomic(path, header, columns, empty_for_nan);
}

// ---- Bundles ----

FlightBundle LoadBundle(const std::string& dir, const BundleParts& parts) {
  FlightBundle b;
  b.dir = dir;
  const std::string yaml_path = Join(dir, kFlightYamlName);
  if (!Exists(yaml_path)) {
    throw LocatedInputError({yaml_path, 0, 0, "",
                             "no flight.yaml: a flight bundle is a folder with flight.yaml and the "
                             "telemetry files (docs/formats.md)"});
  }
  b.config = LoadFlightConfig(yaml_path);
  const FlightConfig& c = b.config;
  b.magnetometer = ReadMagnetometerCsv(c.ResolvePath(c.magnetometer.file), c.magnetometer.telemetry_min_v,
                                       c.magnetometer.telemetry_max_v);
  b.lunar_sensor = ReadLunarSensorCsv(c.ResolvePath(c.lunar_sensor.file), c.lunar_sensor.angle_min_rad,
                                      c.lunar_sensor.angle_max_rad);
  if (c.lunar_angles && Exists(c.ResolvePath(c.lunar_angles->file))) {
    b.lunar_angles = ReadLunarAnglesCsv(c.ResolvePath(c.lunar_angles->file));
  }
  if (parts.photometer && c.photometers && Exists(c.ResolvePath(c.photometers->file))) {
    b.photometer = ReadNamedSeriesCsv(c.ResolvePath(c.photometers->file));
  }
  if (c.trajectory.source == TrajectoryConfig::Source::kFile) {
    b.trajectory = ReadTrajectoryCsv(c.ResolvePath(c.trajectory.file));
  }
  if (c.gyro && Exists(c.ResolvePath(c.gyro->file))) {
    b.gyro = ReadNamedSeriesCsv(c.ResolvePath(c.gyro->file));
  }
  const std::string truth_path = Join(dir, kTruthCsvName);
  if (parts.truth && Exists(truth_path)) b.truth = ReadTruthCsv(truth_path);
  return b;
}

void WriteBundle(const FlightBundle& bundle, const std::string& dir) {
  const FlightConfig& c = bundle.config;
  const std::string yaml = FlightConfigToYaml(c);  // validates the config first
  RequireRelative(c.magnetometer.file, "magnetometer.file");
  RequireRelative(c.lunar_sensor.file, "lunar_sensor.file");
  if (bundle.photometer && !c.photometers) {
    throw InputError("WriteBundle: the bundle has photometer data but flight.yaml has no 'photometers:' section");
  }
  if (bundle.lunar_angles && !c.lunar_angles) {
    throw InputError("WriteBundle: the bundle has lunar angles but flight.yaml has no 'lunar_angles:' section");
  }
  if (bundle.gyro && !c.gyro) {
    throw InputError("WriteBundle: the bundle has gyro data but flight.yaml has no 'gyro:' section");
  }
  if (bundle.trajectory && c.trajectory.source != TrajectoryConfig::Source::kFile) {
    throw InputError("WriteBundle: the bundle has a trajectory table but trajectory.source is ballistic; "
                     "set trajectory: {source: file, file: trajectory.csv}");
  }
  if (!bundle.trajectory && c.trajectory.source == TrajectoryConfig::Source::kFile) {
    throw InputError("WriteBundle: trajectory.source is file but the bundle has no trajectory table");
  }
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError("cannot create bundle folder " + dir + ": " + ec.message());
  WriteMagnetometerCsv(Join(dir, c.magnetometer.file), bundle.magnetometer);
  WriteLunarSensorCsv(Join(dir, c.lunar_sensor.file), bundle.lunar_sensor);
  if (bundle.lunar_angles) {
    RequireRelative(c.lunar_angles->file, "lunar_angles.file");
    WriteLunarAnglesCsv(Join(dir, c.lunar_angles->file), *bundle.lunar_angles);
  }
  if (bundle.photometer) {
    RequireRelative(c.photometers->file, "photometers.file");
    WriteNamedSeriesCsv(Join(dir, c.photometers->file), *bundle.photometer);
  }
  if (bundle.trajectory) {
    RequireRelative(c.trajectory.file, "trajectory.file");
    WriteTrajectoryCsv(Join(dir, c.trajectory.file), *bundle.trajectory);
  }
  if (bundle.gyro) {
    RequireRelative(c.gyro->file, "gyro.file");
    WriteNamedSeriesCsv(Join(dir, c.gyro->file), *bundle.gyro);
  }
  if (bundle.truth) WriteTruthCsv(Join(dir, kTruthCsvName), *bundle.truth);
  WriteTextAtomic(Join(dir, kFlightYamlName), yaml);
}

// ---- summary.json ----

JsonValue SummaryProvenance(const FlightConfig& config, std::uint64_t seed) {
  JsonValue out = JsonValue::MakeObject();
  out.Set("spinaxis_version", Version())
      .Set("flight", config.name)
      .Set("config_path", config.source_path)
      .Set("config_yaml", config.yaml_text)
      .Set("seed", seed);
  return out;
}

void WriteSummaryJson(const std::string& path, const JsonValue& summary) {
  WriteTextAtomic(path, summary.Dump(2));
}

}  // namespace spinaxis

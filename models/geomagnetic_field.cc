// \brief IAGA SHC reader, time interpolation and GeographicLib evaluation of the main field.
#include "models/geomagnetic_field.h"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/SphericalEngine.hpp>
#include <GeographicLib/SphericalHarmonic.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <mutex>
#include <sstream>
#include <system_error>

#include "models/errors.h"

namespace spinaxis {
namespace {

// Largest degree accepted from a file. GeographicLib's square-root table is sized once for it
// (see EnsureRootTable), so that constructing a SphericalHarmonic never resizes a static table
// while another thread evaluates one.
constexpr int kMaxSupportedDegree = 720;

void EnsureRootTable() {
  static std::once_flag once;
  std::call_once(once, [] { GeographicLib::SphericalEngine::RootTable(kMaxSupportedDegree); });
}

// GeographicLib's "column-major" index of (n, m) in a C vector of layout degree N:
// m N - m (m - 1) / 2 + n. The S vector omits the m = 0 column (the first N + 1 entries).
int ColumnIndex(int n, int m, int layout_degree) { return m * layout_degree - m * (m - 1) / 2 + n; }
int ColumnSize(int layout_degree) { return (layout_degree + 1) * (layout_degree + 2) / 2; }

std::string LineRef(const std::string& path, int line) {
  return path + " line " + std::to_string(line) + ": ";
}

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  std::string token;
  while (in >> token) out.push_back(token);
  return out;
}

bool ParseDouble(const std::string& token, double* value) {
  const char* first = token.data();
  const char* last = token.data() + token.size();
  if (first != last && *first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [ptr, ec] = std::from_chars(first, last, *value);
  return ec == std::errc() && ptr == last && std::isfinite(*value);
}

bool ParseInt(const std::string& token, int* value) {
  const char* first = token.data();
  const char* last = token.data() + token.size();
  if (first != last && *first == '+') ++first;
  const auto [ptr, ec] = std::from_chars(first, last, *value);
  return ec == std::errc() && ptr == last;
}

double ParseDoubleOrThrow(const std::string& token, const std::string& what,
                          const std::string& path, int line) {
  double value = 0.0;
  if (!ParseDouble(token, &value)) {
    throw InputError(LineRef(path, line) + what + " '" + token + "' is not a finite number");
  }
  return value;
}

int ParseIntOrThrow(const std::string& token, const std::string& what, const std::string& path,
                    int line) {
  int value = 0;
  if (!ParseInt(token, &value)) {
    throw InputError(LineRef(path, line) + what + " '" + token + "' is not an integer");
  }
  return value;
}

std::string CoefficientName(int n, int m) {
  return (m >= 0 ? "g(" : "h(") + std::to_string(n) + "," + std::to_string(std::abs(m)) + ")";
}

}  // namespace

// ---- FieldAtEpoch ----

struct FieldAtEpoch::Harmonic {
  Harmonic(double year, int layout, int deg, std::vector<double> c, std::vector<double> s)
      : decimal_year(year),
        layout_degree(layout),
        degree(deg),
        C(std::move(c)),
        S(std::move(s)),
        sum(C, S, layout_degree, degree, degree, kGeomagneticReferenceRadius_m,
            GeographicLib::SphericalHarmonic::SCHMIDT) {}
  Harmonic(const Harmonic&) = delete;  // `sum` points into C and S
  Harmonic& operator=(const Harmonic&) = delete;

  double decimal_year;    // [decimal year]
  int layout_degree;      // degree of the C/S layout (the file's N_MAX)
  int degree;             // degree of the evaluated sum
  std::vector<double> C;  // g_nm [nT], ColumnIndex layout
  std::vector<double> S;  // h_nm [nT], ColumnIndex layout without the m = 0 column
  GeographicLib::SphericalHarmonic sum;
};

FieldAtEpoch::FieldAtEpoch(std::shared_ptr<const Harmonic> harmonic)
    : harmonic_(std::move(harmonic)) {}

double FieldAtEpoch::DecimalYear() const { return harmonic_->decimal_year; }
int FieldAtEpoch::Degree() const { return harmonic_->degree; }

double FieldAtEpoch::g(int n, int m) const {
  const int N = harmonic_->layout_degree;
  if (n < 1 || n > N || m < 0 || m > n) {
    throw InputError("geomagnetic coefficient g(" + std::to_string(n) + "," + std::to_string(m) +
                     ") does not exist: need 1 <= n <= " + std::to_string(N) + ", 0 <= m <= n");
  }
  return harmonic_->C[ColumnIndex(n, m, N)];
}

double FieldAtEpoch::h(int n, int m) const {
  const int N = harmonic_->layout_degree;
  if (n < 1 || n > N || m < 0 || m > n) {
    throw InputError("geomagnetic coefficient h(" + std::to_string(n) + "," + std::to_string(m) +
                     ") does not exist: need 1 <= n <= " + std::to_string(N) + ", 0 <= m <= n");
  }
  return m == 0 ? 0.0 : harmonic_->S[ColumnIndex(n, m, N) - (N + 1)];
}

Eigen::Vector3d FieldAtEpoch::FieldN_nT(const Geodetic& p) const {
  if (!std::isfinite(p.lat_rad) || !std::isfinite(p.lon_rad) || !std::isfinite(p.alt_m) ||
      std::abs(p.lat_rad) > kPi / 2 + 1e-12) {
    throw InputError("geomagnetic field: invalid geodetic position (lat " +
                     std::to_string(RadToDeg(p.lat_rad)) + " deg, lon " +
                     std::to_string(RadToDeg(p.lon_rad)) + " deg, height " +
                     std::to_string(p.alt_m) + " m)");
  }
  // Geocentric cartesian position [m] and the rotation M (ECEF = M * ENU), row-major.
  std::vector<double> M(9);
  double x_m = 0.0, y_m = 0.0, z_m = 0.0;
  GeographicLib::Geocentric::WGS84().Forward(RadToDeg(std::clamp(p.lat_rad, -kPi / 2, kPi / 2)),
                                             RadToDeg(p.lon_rad), p.alt_m, x_m, y_m, z_m, M);
  // The sum is S = sum (a/r)^(n+1) [...] so V = a S [nT m] and B = -grad V = -a grad S [nT].
  double grad_x = 0.0, grad_y = 0.0, grad_z = 0.0;  // [1/m]
  harmonic_->sum(x_m, y_m, z_m, grad_x, grad_y, grad_z);
  const double a = kGeomagneticReferenceRadius_m;
  const Eigen::Vector3d field_ecef_nT(-a * grad_x, -a * grad_y, -a * grad_z);
  // ENU = M^T * ECEF (GeographicLib's Geocentric::Unrotate).
  const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> ecef_from_enu(M.data());
  const Eigen::Vector3d field_ENU_nT = ecef_from_enu.transpose() * field_ecef_nT;
  return NeuFromEnu<double>(field_ENU_nT);
}

Eigen::Vector3d FieldAtEpoch::FieldN_mG(const Geodetic& p) const {
  return FieldN_nT(p) / kNanoteslaPerMilligauss;
}

// ---- GeomagneticModel ----

struct GeomagneticModel::Cache {
  std::mutex mutex;
  std::shared_ptr<const FieldAtEpoch::Harmonic> last;  // null until the first evaluation
};

GeomagneticModel GeomagneticModel::LoadShc(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the SHC geomagnetic coefficient file");

  GeomagneticModel model;
  model.path_ = path;
  int n_times = 0;
  int header_line = 0;
  int epoch_line = 0;
  bool has_start_end = false;
  double start_yr = 0.0, end_yr = 0.0;  // header's optional validity interval [decimal year]
  std::vector<char> seen;               // [ColumnIndex] * 2 + (h ? 1 : 0)
  int rows_read = 0;

  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;  // blank or comment
    const std::vector<std::string> tok = Tokens(line);

    if (header_line == 0) {
      // N_MIN N_MAX N_TIMES SPLINE_ORDER N_STEPS [START END]
      header_line = line_no;
      if (tok.size() != 5 && tok.size() != 7) {
        throw InputError(LineRef(path, line_no) +
                         "header must be 'N_MIN N_MAX N_TIMES SPLINE_ORDER " +
                         "N_STEPS [START END]', found " + std::to_string(tok.size()) + " fields");
      }
      model.n_min_ = ParseIntOrThrow(tok[0], "N_MIN", path, line_no);
      model.n_max_ = ParseIntOrThrow(tok[1], "N_MAX", path, line_no);
      n_times = ParseIntOrThrow(tok[2], "N_TIMES", path, line_no);
      const int spline_order = ParseIntOrThrow(tok[3], "SPLINE_ORDER", path, line_no);
      ParseIntOrThrow(tok[4], "N_STEPS", path, line_no);
      if (model.n_min_ < 1 || model.n_max_ < model.n_min_ || model.n_max_ > kMaxSupportedDegree) {
        throw InputError(LineRef(path, line_no) + "degrees N_MIN " + std::to_string(model.n_min_) +
                         ", N_MAX " + std::to_string(model.n_max_) +
                         " need 1 <= N_MIN <= N_MAX <= " + std::to_string(kMaxSupportedDegree));
      }
      if (n_times < 1 || n_times > 10000) {
        throw InputError(LineRef(path, line_no) + "N_TIMES " + std::to_string(n_times) +
                         " must be between 1 and 10000");
      }
      if (n_times > 1 && spline_order != 2) {
        throw InputError(LineRef(path, line_no) + "SPLINE_ORDER " + std::to_string(spline_order) +
                         " is not supported: only piecewise-linear models (2) are");
      }
      if (tok.size() == 7) {  // checked against the epoch line below
        has_start_end = true;
        start_yr = ParseDoubleOrThrow(tok[5], "START year", path, line_no);
        end_yr = ParseDoubleOrThrow(tok[6], "END year", path, line_no);
      }
      const int N = model.n_max_;
      model.g_nT_.assign(n_times, std::vector<double>(ColumnSize(N), 0.0));
      model.h_nT_.assign(n_times, std::vector<double>(ColumnSize(N), 0.0));
      seen.assign(2 * ColumnSize(N), 0);
      continue;
    }

    if (epoch_line == 0) {
      epoch_line = line_no;
      if (static_cast<int>(tok.size()) != n_times) {
        throw InputError(LineRef(path, line_no) + "expected " + std::to_string(n_times) +
                         " epochs (N_TIMES in the header), found " + std::to_string(tok.size()));
      }
      for (const std::string& t : tok) {
        const double year = ParseDoubleOrThrow(t, "epoch", path, line_no);
        if (!model.epochs_yr_.empty() && !(year > model.epochs_yr_.back())) {
          throw InputError(LineRef(path, line_no) + "epochs must increase: " + t + " after " +
                           std::to_string(model.epochs_yr_.back()));
        }
        model.epochs_yr_.push_back(year);
      }
      // The header's optional START and END must be the first and last epochs.
      if (has_start_end && (std::abs(start_yr - model.epochs_yr_.front()) > 1e-6 ||
                            std::abs(end_yr - model.epochs_yr_.back()) > 1e-6)) {
        throw InputError(LineRef(path, line_no) + "epochs span [" + tok.front() + ", " +
                         tok.back() + "] but the header (line " + std::to_string(header_line) +
                         ") says [" + std::to_string(start_yr) + ", " + std::to_string(end_yr) +
                         "]");
      }
      continue;
    }

    // Coefficient row: n m c_1 ... c_N_TIMES.
    if (static_cast<int>(tok.size()) != 2 + n_times) {
      throw InputError(LineRef(path, line_no) + "coefficient row must have 'n m' and " +
                       std::to_string(n_times) + " values, found " + std::to_string(tok.size()) +
                       " fields");
    }
    const int n = ParseIntOrThrow(tok[0], "degree n", path, line_no);
    const int m = ParseIntOrThrow(tok[1], "order m", path, line_no);
    if (n < model.n_min_ || n > model.n_max_ || std::abs(m) > n) {
      throw InputError(LineRef(path, line_no) + "(n, m) = (" + tok[0] + ", " + tok[1] +
                       ") is outside N_MIN <= n <= N_MAX (" + std::to_string(model.n_min_) + ", " +
                       std::to_string(model.n_max_) + "), |m| <= n");
    }
    const int index = ColumnIndex(n, std::abs(m), model.n_max_);
    const int seen_index = 2 * index + (m < 0 ? 1 : 0);
    if (seen[seen_index]) {
      throw InputError(LineRef(path, line_no) + "coefficient " + CoefficientName(n, m) +
                       " appears twice");
    }
    seen[seen_index] = 1;
    ++rows_read;
    for (int k = 0; k < n_times; ++k) {
      const double value =
          ParseDoubleOrThrow(tok[2 + k], CoefficientName(n, m) + " value", path, line_no);
      (m >= 0 ? model.g_nT_ : model.h_nT_)[k][index] = value;
    }
  }
  if (in.bad()) throw InputError(path + ": read error after line " + std::to_string(line_no));
  if (header_line == 0 || epoch_line == 0) {
    throw InputError(LineRef(path, line_no) + "file ends before the " +
                     (header_line == 0 ? std::string("header") : std::string("epoch")) +
                     " line of an SHC file");
  }
  for (int n = model.n_min_; n <= model.n_max_; ++n) {
    for (int m = -n; m <= n; ++m) {
      const int seen_index = 2 * ColumnIndex(n, std::abs(m), model.n_max_) + (m < 0 ? 1 : 0);
      if (!seen[seen_index]) {
        throw InputError(LineRef(path, line_no) + "file ends without coefficient " +
                         CoefficientName(n, m) + " (" + std::to_string(rows_read) +
                         " coefficient rows read)");
      }
    }
  }

  // Effective degree of each epoch: the highest n with a nonzero coefficient.
  for (int k = 0; k < n_times; ++k) {
    int degree = 0;
    for (int n = model.n_min_; n <= model.n_max_; ++n) {
      for (int m = 0; m <= n; ++m) {
        const int index = ColumnIndex(n, m, model.n_max_);
        if (model.g_nT_[k][index] != 0.0 || model.h_nT_[k][index] != 0.0) degree = n;
      }
    }
    model.degree_at_epoch_.push_back(degree);
  }
  model.cache_ = std::make_shared<Cache>();
  return model;
}

const GeomagneticModel& GeomagneticModel::Igrf13() {
  static const GeomagneticModel model = LoadShc(std::string(SPINAXIS_DATA_DIR) + "/IGRF13.shc");
  return model;
}

int GeomagneticModel::DegreeAtEpoch(int epoch_index) const {
  if (epoch_index < 0 || epoch_index >= static_cast<int>(epochs_yr_.size())) {
    throw InputError(path_ + ": epoch index " + std::to_string(epoch_index) + " outside [0, " +
                     std::to_string(epochs_yr_.size()) + ")");
  }
  return degree_at_epoch_[epoch_index];
}

void GeomagneticModel::CheckYear(double decimal_year) const {
  if (!std::isfinite(decimal_year) || decimal_year < MinYear() || decimal_year > MaxYear()) {
    std::ostringstream msg;
    msg << "decimal year " << decimal_year << " is outside the validity of the geomagnetic model "
        << path_ << " [" << MinYear() << ", " << MaxYear() << "]";
    throw InputError(msg.str());
  }
}

std::shared_ptr<const FieldAtEpoch::Harmonic> GeomagneticModel::Interpolate(
    double decimal_year) const {
  CheckYear(decimal_year);
  EnsureRootTable();
  const int n_times = static_cast<int>(epochs_yr_.size());
  const int N = n_max_;
  std::vector<double> C(ColumnSize(N), 0.0), h(ColumnSize(N), 0.0);
  int degree = 0;
  if (n_times == 1) {
    C = g_nT_[0];
    h = h_nT_[0];
    degree = degree_at_epoch_[0];
  } else {
    // Interval [epochs_yr_[i], epochs_yr_[i + 1]] holding the year (the last one at its end).
    const auto upper = std::upper_bound(epochs_yr_.begin(), epochs_yr_.end(), decimal_year);
    const int i = std::clamp(static_cast<int>(upper - epochs_yr_.begin()) - 1, 0, n_times - 2);
    const double w = (decimal_year - epochs_yr_[i]) / (epochs_yr_[i + 1] - epochs_yr_[i]);
    for (int k = 0; k < ColumnSize(N); ++k) {
      C[k] = (1.0 - w) * g_nT_[i][k] + w * g_nT_[i + 1][k];
      h[k] = (1.0 - w) * h_nT_[i][k] + w * h_nT_[i + 1][k];
    }
    degree = std::max(w < 1.0 ? degree_at_epoch_[i] : 0, w > 0.0 ? degree_at_epoch_[i + 1] : 0);
  }
  std::vector<double> S(h.begin() + (N + 1), h.end());
  return std::make_shared<const FieldAtEpoch::Harmonic>(decimal_year, N, degree, std::move(C),
                                                        std::move(S));
}

FieldAtEpoch GeomagneticModel::AtYear(double decimal_year) const {
  return FieldAtEpoch(Interpolate(decimal_year));
}

double GeomagneticModel::g(int n, int m, double decimal_year) const {
  return AtYear(decimal_year).g(n, m);
}

double GeomagneticModel::h(int n, int m, double decimal_year) const {
  return AtYear(decimal_year).h(n, m);
}

Eigen::Vector3d GeomagneticModel::FieldN_nT(const Geodetic& p, double decimal_year) const {
  std::shared_ptr<const FieldAtEpoch::Harmonic> harmonic;
  {
    std::lock_guard<std::mutex> lock(cache_->mutex);
    if (!cache_->last || cache_->last->decimal_year != decimal_year) {
      cache_->last = Interpolate(decimal_year);
    }
    harmonic = cache_->last;
  }
  return FieldAtEpoch(std::move(harmonic)).FieldN_nT(p);
}

Eigen::Vector3d GeomagneticModel::FieldN_mG(const Geodetic& p, double decimal_year) const {
  return FieldN_nT(p, decimal_year) / kNanoteslaPerMilligauss;
}

// ---- Field elements ----

FieldElements FieldElementsFromN(const Eigen::Vector3d& field_N_nT) {
  FieldElements e;
  e.north_nT = field_N_nT(0);
  e.east_nT = field_N_nT(1);
  e.down_nT = -field_N_nT(2);
  e.horizontal_nT = std::hypot(e.north_nT, e.east_nT);
  e.total_nT = field_N_nT.norm();
  e.inclination_rad = std::atan2(e.down_nT, e.horizontal_nT);
  e.declination_rad = std::atan2(e.east_nT, e.north_nT);
  return e;
}

}  // namespace spinaxis

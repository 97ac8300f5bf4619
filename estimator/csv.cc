#include "estimator/csv.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>
#include <system_error>

#include "estimator/json.h"

namespace spinaxis {

namespace {

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> SplitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t start = 0;
  while (true) {
    const size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields.push_back(line.substr(start));
      break;
    }
    fields.push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
  return fields;
}

std::string Num(double v) {
  if (std::isfinite(v)) return FormatRoundTrip(v);
  return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
}

std::string WithUnit(double v, const std::string& unit) {
  return unit.empty() ? Num(v) : Num(v) + " " + unit;
}

// Shown text of a bad field, shortened so that a huge garbage field does not flood the report.
std::string Shown(std::string_view text) {
  constexpr size_t kMax = 40;
  if (text.size() <= kMax) return std::string(text);
  return std::string(text.substr(0, kMax)) + "...";
}

std::string Quoted(std::string_view text) {
  std::string out(1, '\'');
  out += Shown(text);
  out += '\'';
  return out;
}

// Collects issues up to a cap.
class IssueSink {
 public:
  IssueSink(CsvReadResult* result, size_t max_errors) : result_(result), max_(max_errors) {}
  void Error(InputIssue issue) {
    if (result_->errors.size() < max_) {
      result_->errors.push_back(std::move(issue));
    } else {
      ++result_->errors_not_listed;
    }
  }
  void Warning(InputIssue issue) {
    if (result_->warnings.size() < max_) result_->warnings.push_back(std::move(issue));
  }

 private:
  CsvReadResult* result_;
  size_t max_;
};

}  // namespace

// ---- InputIssue ----

std::string InputIssue::Format() const {
  std::string out = file;
  if (line > 0) {
    out += ':';
    out += std::to_string(line);
  }
  out += ": ";
  if (column > 0) {
    out += "column " + std::to_string(column);
    if (!field.empty()) out += " (" + field + ")";
    out += ": ";
  } else if (!field.empty()) {
    out += field + ": ";
  }
  out += message;
  return out;
}

LocatedInputError::LocatedInputError(InputIssue issue)
    : InputError(issue.Format()), issue_(std::move(issue)) {}

// ---- CsvTable ----

int CsvTable::Find(const std::string& name) const {
  for (size_t j = 0; j < header.size(); ++j) {
    if (header[j] == name) return static_cast<int>(j);
  }
  return -1;
}

const std::vector<double>& CsvTable::Column(const std::string& name) const {
  const int j = Find(name);
  if (j < 0) throw InputError(path + ": no column '" + name + "'");
  return columns[static_cast<size_t>(j)];
}

// ---- Reading ----

std::string ReadTextFile(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    throw LocatedInputError({path, 0, 0, "", "is a directory, expected a file"});
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw LocatedInputError(
        {path, 0, 0, "", std::string("cannot open file: ") + (err ? std::strerror(err) : "unknown error")});
  }
  // A regular file in one read into a string of its size (a bundle's 7-16 MB tables had gone
  // through a growing stream buffer and a copy); anything unseekable (a pipe) through the stream.
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size >= 0) {
    in.seekg(0, std::ios::beg);
    std::string text(static_cast<size_t>(size), '\0');
    in.read(text.data(), size);
    if (in.bad() || in.gcount() != size) throw LocatedInputError({path, 0, 0, "", "read error"});
    return text;
  }
  in.clear();
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw LocatedInputError({path, 0, 0, "", "read error"});
  return buffer.str();
}

CsvReadResult ReadCsvCollect(const std::string& path, const CsvTableSpec& spec,
                             size_t max_errors) {
  std::string text;
  try {
    text = ReadTextFile(path);
  } catch (const LocatedInputError& e) {
    CsvReadResult result;
    result.table.path = path;
    result.errors.push_back(e.issue());
    return result;
  }
  return ParseCsvCollect(text, path, spec, max_errors);
}

CsvReadResult ParseCsvCollect(const std::string& text, const std::string& path,
                              const CsvTableSpec& spec, size_t max_errors) {
  CsvReadResult result;
  result.table.path = path;
  IssueSink sink(&result, max_errors == 0 ? 1 : max_errors);
  CsvTable& table = result.table;

  // Split into physical lines; a final '\n' does not start a new line.
  std::vector<std::string_view> lines;
  {
    std::string_view all(text);
    size_t start = 0;
    while (start < all.size()) {
      size_t nl = all.find('\n', start);
      if (nl == std::string_view::npos) nl = all.size();
      std::string_view line = all.substr(start, nl - start);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      lines.push_back(line);
      start = nl + 1;
    }
  }

  // Describe the expected header for messages.
  std::string expected;
  for (const auto& c : spec.columns) {
    if (!c.required) continue;
    if (!expected.empty()) expected += ",";
    expected += c.name;
  }

  if (lines.empty() || (lines.size() == 1 && Trim(lines[0]).empty())) {
    sink.Error({path, 1, 0, "", "empty file; expected a header line '" + expected + "' and data rows"});
    return result;
  }

  // ---- Header ----
  const std::string_view header_line = lines[0];
  if (Trim(header_line).empty()) {
    sink.Error({path, 1, 0, "", "blank header line; expected '" + expected + "'"});
    return result;
  }
  for (std::string_view f : SplitFields(header_line)) table.header.emplace_back(Trim(f));
  const size_t n_columns = table.header.size();
  table.columns.assign(n_columns, {});

  // Per file column: the spec that applies (nullptr for extra columns).
  std::vector<const CsvColumnSpec*> column_spec(n_columns, nullptr);
  for (size_t j = 0; j < n_columns; ++j) {
    const std::string& name = table.header[j];
    const int col = static_cast<int>(j) + 1;
    if (name.empty()) {
      sink.Error({path, 1, col, "", "empty column name in the header"});
      continue;
    }
    if (name.find('"') != std::string::npos) {
      sink.Error({path, 1, col, name, "quoted column names are not supported"});
    }
    for (size_t k = 0; k < j; ++k) {
      if (table.header[k] == name) {
        sink.Error({path, 1, col, name,
                    "duplicate column name (also column " + std::to_string(k + 1) + ")"});
        break;
      }
    }
    for (const auto& c : spec.columns) {
      if (c.name == name) column_spec[j] = &c;
    }
    if (column_spec[j] == nullptr && !spec.extra_columns_are_channels) {
      std::string known;
      for (const auto& c : spec.columns) known += (known.empty() ? "" : ", ") + c.name;
      sink.Warning({path, 1, col, name, "unknown column (known: " + known + "); ignored"});
    }
  }
  for (const auto& c : spec.columns) {
    if (c.required && table.Find(c.name) < 0) {
      sink.Error({path, 1, 0, "",
                  "missing required column '" + c.name + "' (header is '" +
                      std::string(header_line) + "', expected '" + expected + "')"});
    }
  }
  const int time_index = spec.time_column.empty() ? -1 : table.Find(spec.time_column);

  // ---- Rows ----
  double previous_time = 0.0;
  int previous_time_line = 0;  // 0: no valid time yet
  std::vector<double> values(n_columns);
  size_t data_lines = 0;
  for (size_t i = 1; i < lines.size(); ++i) {
    const int line_no = static_cast<int>(i) + 1;
    const std::string_view line = lines[i];
    if (Trim(line).empty()) {
      sink.Error({path, line_no, 0, "", "blank line (rows must not be empty)"});
      continue;
    }
    ++data_lines;
    const std::vector<std::string_view> fields = SplitFields(line);
    if (fields.size() != n_columns) {
      sink.Error({path, line_no, 0, "",
                  "row has " + std::to_string(fields.size()) + " fields, the header has " +
                      std::to_string(n_columns)});
      continue;
    }
    bool row_ok = true;
    for (size_t j = 0; j < n_columns; ++j) {
      const int col = static_cast<int>(j) + 1;
      const std::string& name = table.header[j];
      const CsvColumnSpec* cs = column_spec[j];
      std::string_view field = Trim(fields[j]);
      if (field.empty()) {
        const bool allowed = cs ? cs->allow_empty : spec.extra_columns_allow_empty;
        if (allowed) {
          values[j] = std::numeric_limits<double>::quiet_NaN();
          continue;
        }
        sink.Error({path, line_no, col, name, "empty field (a number is required)"});
        row_ok = false;
        continue;
      }
      std::string_view digits = field;
      if (digits.size() > 1 && digits.front() == '+' && digits[1] != '-' && digits[1] != '+') {
        digits.remove_prefix(1);
      }
      double v = 0.0;
      const auto [ptr, ec] =
          std::from_chars(digits.data(), digits.data() + digits.size(), v, std::chars_format::general);
      if (ec == std::errc::result_out_of_range) {
        sink.Error({path, line_no, col, name, Quoted(field) + " is out of the range of a double"});
        row_ok = false;
        continue;
      }
      if (ec != std::errc() || ptr != digits.data() + digits.size()) {
        sink.Error({path, line_no, col, name, Quoted(field) + " is not a number"});
        row_ok = false;
        continue;
      }
      if (!std::isfinite(v)) {
        sink.Error({path, line_no, col, name,
                    Quoted(field) + " is not a finite number (NaN and infinity are not allowed)"});
        row_ok = false;
        continue;
      }
      if (cs != nullptr && (v < cs->min || v > cs->max || (cs->min_open && v == cs->min))) {
        const std::string range = cs->range_name.empty() ? "allowed range" : cs->range_name;
        sink.Error({path, line_no, col, name,
                    WithUnit(v, cs->unit) + " is outside the " + range + " " +
                        (cs->min_open ? "(" : "[") + Num(cs->min) + ", " +
                        Num(cs->max) + "]" + (cs->unit.empty() ? "" : " " + cs->unit)});
        row_ok = false;
        continue;
      }
      if (static_cast<int>(j) == time_index) {
        if (previous_time_line > 0 && !(v > previous_time)) {
          sink.Error({path, line_no, col, name,
                      "time " + WithUnit(v, cs && !cs->unit.empty() ? cs->unit : "s") +
                          " is not after " + WithUnit(previous_time, cs && !cs->unit.empty() ? cs->unit : "s") +
                          " (line " + std::to_string(previous_time_line) +
                          "); times must be strictly increasing"});
          row_ok = false;
        }
        // Compare the next row against the latest readable time, so one bad row gives one error.
        previous_time = v;
        previous_time_line = line_no;
      }
      values[j] = v;
    }
    if (row_ok) {
      for (size_t j = 0; j < n_columns; ++j) table.columns[j].push_back(values[j]);
      table.row_line.push_back(line_no);
    }
  }
  if (data_lines == 0) {
    sink.Error({path, 2, 0, "", "no data rows after the header"});
  } else if (data_lines < spec.min_rows) {
    sink.Error({path, 0, 0, "",
                "only " + std::to_string(data_lines) + " data rows, at least " +
                    std::to_string(spec.min_rows) + " needed"});
  }
  return result;
}

CsvTable ReadCsv(const std::string& path, const CsvTableSpec& spec) {
  CsvReadResult result = ReadCsvCollect(path, spec, 1);
  if (!result.errors.empty()) throw LocatedInputError(result.errors.front());
  return std::move(result.table);
}

// ---- Writing ----

void WriteTextAtomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      const int err = errno;
      throw InputError("cannot write " + path + ": cannot create " + tmp + ": " +
                       (err ? std::strerror(err) : "unknown error"));
    }
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.flush();
    if (!out) {
      const int err = errno;
      out.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw InputError("cannot write " + path + ": write to " + tmp + " failed: " +
                       (err ? std::strerror(err) : "unknown error"));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw InputError("cannot write " + path + ": rename from " + tmp + " failed: " + ec.message());
  }
}

void WriteCsvAtomic(const std::string& path, const std::vector<std::string>& header,
                    const std::vector<std::vector<double>>& columns,
                    const std::vector<std::string>& empty_for_nan) {
  if (header.size() != columns.size()) {
    throw ComputationError("WriteCsvAtomic(" + path + "): " + std::to_string(header.size()) +
                           " names but " + std::to_string(columns.size()) + " columns");
  }
  if (header.empty()) throw ComputationError("WriteCsvAtomic(" + path + "): no columns");
  const size_t n_rows = columns.front().size();
  std::vector<bool> nan_empty(header.size(), false);
  for (size_t j = 0; j < header.size(); ++j) {
    if (header[j].empty() || header[j].find_first_of(",\n\r\"") != std::string::npos) {
      throw ComputationError("WriteCsvAtomic(" + path + "): bad column name '" + header[j] + "'");
    }
    if (columns[j].size() != n_rows) {
      throw ComputationError("WriteCsvAtomic(" + path + "): column '" + header[j] + "' has " +
                             std::to_string(columns[j].size()) + " rows, expected " +
                             std::to_string(n_rows));
    }
    for (const auto& name : empty_for_nan) nan_empty[j] = nan_empty[j] || name == header[j];
  }
  std::string text;
  text.reserve(n_rows * header.size() * 12 + 64);
  for (size_t j = 0; j < header.size(); ++j) {
    if (j > 0) text += ',';
    text += header[j];
  }
  text += '\n';
  for (size_t i = 0; i < n_rows; ++i) {
    for (size_t j = 0; j < header.size(); ++j) {
      if (j > 0) text += ',';
      const double v = columns[j][i];
      if (std::isnan(v) && nan_empty[j]) continue;
      if (!std::isfinite(v)) {
        throw ComputationError("WriteCsvAtomic(" + path + "): row " + std::to_string(i + 1) +
                               ", column '" + header[j] + "' is " + Num(v) +
                               "; only finite numbers can be written");
      }
      AppendRoundTrip(v, &text);
    }
    text += '\n';
  }
  WriteTextAtomic(path, text);
}

}  // namespace spinaxis

// \brief Strict CSV tables (header by name, numbers only) with collected, located errors, and an
//        atomic CSV writer. Also the located-issue type shared by the YAML helpers.
//
// Format accepted (docs/formats.md): first line a header of unique, non-empty column names;
// every following line one row with exactly the header's number of comma-separated fields;
// fields are decimal numbers as std::from_chars reads them (an optional leading '+' and
// surrounding spaces are allowed, nothing else: no trailing garbage, no NaN, no infinity, no
// quotes); an empty field only where the column allows it (it reads as NaN); no blank lines;
// "\r\n" line ends are accepted. Line numbers in messages are 1-based physical lines (the
// header is line 1); columns are 1-based field indices with the column name.
#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "models/errors.h"

namespace spinaxis {

/// One problem found in an input file, with its location. line 0: the whole file;
/// column 0: the whole line. `field` is the CSV column name or the YAML key path.
struct InputIssue {
  std::string file;     ///< path as given to the reader
  int line = 0;         ///< 1-based line, 0 when not tied to a line
  int column = 0;       ///< 1-based CSV field index, 0 when not tied to a column (YAML: 0)
  std::string field;    ///< CSV column name or YAML key path ("magnetometer.sample_rate_hz")
  std::string message;  ///< what is wrong, in words a user can act on
  /// "<file>:<line>: column <column> (<field>): <message>" (CSV),
  /// "<file>:<line>: <field>: <message>" (YAML), shorter forms when parts are absent.
  std::string Format() const;
};

/// InputError that also carries the structured location (what the strict readers throw).
class LocatedInputError : public InputError {
 public:
  explicit LocatedInputError(InputIssue issue);
  const InputIssue& issue() const { return issue_; }

 private:
  InputIssue issue_;
};

/// Rules for one known column.
struct CsvColumnSpec {
  std::string name;                 ///< header name, exact
  bool required = true;             ///< missing from the header -> error
  bool allow_empty = false;         ///< empty field allowed (reads as NaN)
  double min = -std::numeric_limits<double>::infinity();  ///< inclusive lower bound [unit]
  double max = std::numeric_limits<double>::infinity();   ///< inclusive upper bound [unit]
  bool min_open = false;            ///< min itself excluded (e.g. sigmas > 0)
  std::string unit;                 ///< unit for messages ("s", "V", "deg")
  std::string range_name;           ///< what the range is, for messages ("telemetry range")
};

/// Rules for a whole table.
struct CsvTableSpec {
  std::vector<CsvColumnSpec> columns;  ///< known columns (any order in the file)
  std::string time_column = "t";       ///< strictly increasing column; "" for none
  /// Columns not in `columns`: when true they are data channels (numbers, no empty fields, no
  /// warning: photometer.csv, gyro.csv, solution extras); when false they are unknown: still
  /// parsed as numbers, and reported as warnings.
  bool extra_columns_are_channels = false;
  bool extra_columns_allow_empty = false;  ///< extra columns may hold empty fields (NaN)
  size_t min_rows = 1;                     ///< fewer data rows -> error
};

/// A parsed table: column-major, NaN where an allowed empty field was.
struct CsvTable {
  std::string path;                          ///< as given
  std::vector<std::string> header;           ///< names in file order
  std::vector<std::vector<double>> columns;  ///< columns[j][i]: column j, row i
  std::vector<int> row_line;                 ///< physical line of each row (1-based)

  size_t rows() const { return row_line.size(); }
  /// Index of a column, -1 when absent.
  int Find(const std::string& name) const;
  bool Has(const std::string& name) const { return Find(name) >= 0; }
  /// Column by name; throws InputError naming the file when absent.
  const std::vector<double>& Column(const std::string& name) const;
};

/// Result of a collecting read: the good rows, every error (up to the cap) and the warnings.
struct CsvReadResult {
  CsvTable table;  ///< rows that had no error
  std::vector<InputIssue> errors;
  std::vector<InputIssue> warnings;
  size_t errors_not_listed = 0;  ///< errors beyond the cap (counted, not stored)
  bool ok() const { return errors.empty(); }
};

/// Read and validate `path`, collecting up to `max_errors` errors (the rest are counted).
/// Never throws for bad content; a missing or unreadable file is one error at line 0.
CsvReadResult ReadCsvCollect(const std::string& path, const CsvTableSpec& spec,
                             size_t max_errors = 50);

/// Same rules from text already in memory (`path` only names it in messages).
CsvReadResult ParseCsvCollect(const std::string& text, const std::string& path,
                              const CsvTableSpec& spec, size_t max_errors = 50);

/// Strict read: throws LocatedInputError (an InputError) with the first error.
CsvTable ReadCsv(const std::string& path, const CsvTableSpec& spec);

/// Write `header` and the columns (all the same length; columns[j][i]) to `path` atomically:
/// the text goes to "<path>.tmp", which is then renamed over `path`, so readers never see a
/// half-written file. Numbers are written in the shortest form that reads back exactly. A NaN
/// is written as an empty field only in columns listed in `empty_for_nan`; any other
/// non-finite value throws ComputationError (nothing is written). Throws InputError when the
/// file cannot be written (naming the path and the system's reason).
void WriteCsvAtomic(const std::string& path, const std::vector<std::string>& header,
                    const std::vector<std::vector<double>>& columns,
                    const std::vector<std::string>& empty_for_nan = {});

/// Write `text` to `path` atomically ("<path>.tmp" then rename). Throws InputError.
void WriteTextAtomic(const std::string& path, const std::string& text);

/// Read a whole file; throws LocatedInputError (line 0) when it cannot be read.
std::string ReadTextFile(const std::string& path);

}  // namespace spinaxis

// Strict CSV reader (every bad-input case names file, line and column), atomic writer, JSON writer.
#include "estimator/csv.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>

#include <sys/stat.h>

#include <gtest/gtest.h>

#include "estimator/json.h"

namespace spinaxis {
namespace {

namespace fs = std::filesystem;

CsvTableSpec MagSpec() {
  CsvTableSpec spec;
  CsvColumnSpec t;
  t.name = "t";
  t.unit = "s";
  spec.columns.push_back(t);
  for (const char* n : {"x_v", "y_v", "z_v"}) {
    CsvColumnSpec c;
    c.name = n;
    c.unit = "V";
    c.min = 0.0;
    c.max = 5.0;
    c.range_name = "telemetry range";
    spec.columns.push_back(c);
  }
  return spec;
}

CsvReadResult Parse(const std::string& text, const CsvTableSpec& spec = MagSpec()) {
  return ParseCsvCollect(text, "bundle/magnetometer.csv", spec);
}

// Asserts exactly one error whose text has the file, the line and `needle`.
void ExpectOneError(const std::string& text, int line, const std::string& needle,
                    const CsvTableSpec& spec = MagSpec()) {
  const CsvReadResult r = Parse(text, spec);
  ASSERT_EQ(r.errors.size(), 1u) << (r.errors.empty() ? "no error" : r.errors[0].Format());
  const std::string msg = r.errors[0].Format();
  EXPECT_NE(msg.find("bundle/magnetometer.csv:" + std::to_string(line) + ":"), std::string::npos) << msg;
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
  EXPECT_EQ(r.errors[0].line, line);
}

TEST(Csv, ReadsColumnsInAnyOrder) {
  const CsvReadResult r = Parse("y_v,t,z_v,x_v\n1.5,0.0,2.5,3.5\n1.25,0.003,+2.0,3.0\r\n");
  ASSERT_TRUE(r.ok()) << r.errors[0].Format();
  EXPECT_TRUE(r.warnings.empty());
  ASSERT_EQ(r.table.rows(), 2u);
  EXPECT_EQ(r.table.Column("t")[1], 0.003);
  EXPECT_EQ(r.table.Column("x_v")[0], 3.5);
  EXPECT_EQ(r.table.Column("z_v")[1], 2.0);
  EXPECT_EQ(r.table.row_line[1], 3);
}

TEST(Csv, MissingHeaderColumnIsAnError) {
  ExpectOneError("t,x_v,y_v\n0,1,2\n", 1, "missing required column 'z_v'");
}

TEST(Csv, HeaderLineOfNumbersIsMissingHeader) {
  // A file without a header: the first row is taken as the header and the names are wrong.
  const CsvReadResult r = Parse("0.0,1,2,3\n0.1,1,2,3\n");
  ASSERT_FALSE(r.ok());
  const std::string msg = r.errors[0].Format();
  EXPECT_NE(msg.find("bundle/magnetometer.csv:1:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing required column 't'"), std::string::npos) << msg;
}

TEST(Csv, WrongColumnCount) {
  ExpectOneError("t,x_v,y_v,z_v\n0,1,2,3\n0.1,1,2\n", 3, "row has 3 fields, the header has 4");
}

TEST(Csv, NonNumericField) {
  ExpectOneError("t,x_v,y_v,z_v\n0,1,2,3\n0.1,1,2x,3\n", 3, "column 3 (y_v): '2x' is not a number");
  ExpectOneError("t,x_v,y_v,z_v\n0,abc,2,3\n", 2, "column 2 (x_v): 'abc' is not a number");
  ExpectOneError("t,x_v,y_v,z_v\n0,0x1p1,2,3\n", 2, "column 2 (x_v): '0x1p1' is not a number");
}

TEST(Csv, NanAndInfAreRejected) {
  ExpectOneError("t,x_v,y_v,z_v\n0,nan,2,3\n", 2, "column 2 (x_v): 'nan' is not a finite number");
  ExpectOneError("t,x_v,y_v,z_v\n0,1,2,-inf\n", 2, "column 4 (z_v): '-inf' is not a finite number");
  ExpectOneError("t,x_v,y_v,z_v\n1e999,1,2,3\n", 2, "column 1 (t): '1e999' is out of the range");
}

TEST(Csv, TimeNotStrictlyIncreasing) {
  ExpectOneError("t,x_v,y_v,z_v\n312.01,1,2,3\n312.004,1,2,3\n", 3,
                 "column 1 (t): time 312.004 s is not after 312.01 s (line 2)");
  ExpectOneError("t,x_v,y_v,z_v\n1,1,2,3\n1,1,2,3\n", 3, "time 1 s is not after 1 s");
}

TEST(Csv, EmptyFileAndHeaderOnly) {
  ExpectOneError("", 1, "empty file");
  ExpectOneError("t,x_v,y_v,z_v\n", 2, "no data rows after the header");
}

TEST(Csv, VoltsOutsideRange) {
  ExpectOneError("t,x_v,y_v,z_v\n0,1,5.25,3\n", 2,
                 "column 3 (y_v): 5.25 V is outside the telemetry range [0, 5] V");
  ExpectOneError("t,x_v,y_v,z_v\n0,-0.01,2,3\n", 2, "column 2 (x_v): -0.01 V is outside");
}

TEST(Csv, EmptyFieldOnlyWhereAllowed) {
  ExpectOneError("t,x_v,y_v,z_v\n0,,2,3\n", 2, "column 2 (x_v): empty field");
  CsvTableSpec spec = MagSpec();
  spec.columns[1].allow_empty = true;
  const CsvReadResult r = Parse("t,x_v,y_v,z_v\n0,,2,3\n", spec);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(std::isnan(r.table.Column("x_v")[0]));
}

TEST(Csv, BlankLineAndDuplicateColumn) {
  ExpectOneError("t,x_v,y_v,z_v\n0,1,2,3\n\n0.1,1,2,3\n", 3, "blank line");
  const CsvReadResult r = Parse("t,x_v,y_v,z_v,x_v\n0,1,2,3,4\n");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.errors[0].Format().find("column 5 (x_v): duplicate column name"), std::string::npos);
}

TEST(Csv, UnknownColumnsAreWarnings) {
  const CsvReadResult r = Parse("t,x_v,y_v,z_v,temp_c\n0,1,2,3,20\n");
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].Format().find("bundle/magnetometer.csv:1: column 5 (temp_c): unknown column"),
            std::string::npos)
      << r.warnings[0].Format();
}

TEST(Csv, CollectsAllErrorsUpToTheCap) {
  std::string text = "t,x_v,y_v,z_v\n";
  for (int i = 0; i < 80; ++i) text += std::to_string(i) + ",9,2,3\n";  // 80 out-of-range rows
  text += "100,1,oops,3\n";
  const CsvReadResult r = Parse(text);
  EXPECT_EQ(r.errors.size(), 50u);
  EXPECT_EQ(r.errors_not_listed, 31u);
  EXPECT_EQ(r.errors[0].line, 2);
  EXPECT_EQ(r.errors[49].line, 51);
  EXPECT_EQ(r.table.rows(), 0u);
}

TEST(Csv, StrictReaderThrowsTheFirstErrorAndMissingFile) {
  const fs::path dir = fs::temp_directory_path() / "spinaxis_csv_test_strict";
  fs::create_directories(dir);
  const std::string path = (dir / "m.csv").string();
  {
    std::ofstream out(path);
    out << "t,x_v,y_v,z_v\n0,1,2,3\n1,1,nan,3\n2,1,2,9\n";
  }
  try {
    ReadCsv(path, MagSpec());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path + ":3: column 3 (y_v)"), std::string::npos) << msg;
  }
  EXPECT_THROW(ReadCsv((dir / "absent.csv").string(), MagSpec()), InputError);
  fs::remove_all(dir);
}

// A regular file comes back byte for byte (one sized read), a FIFO through the stream path;
// a directory and a missing file are errors that name the path.
TEST(Csv, ReadTextFileReturnsEveryByte) {
  const fs::path dir = fs::temp_directory_path() / "spinaxis_csv_test_read_text";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::string bytes = "t,x_v\r\n0,1\n";
  bytes.push_back('\0');
  for (int i = 0; i < 100000; ++i) bytes += static_cast<char>('0' + i % 10);  // no final newline
  const std::string path = (dir / "text.csv").string();
  {
    std::ofstream out(path, std::ios::binary);
    out << bytes;
  }
  EXPECT_EQ(ReadTextFile(path), bytes);
  const std::string empty = (dir / "empty.csv").string();
  { std::ofstream out(empty); }
  EXPECT_EQ(ReadTextFile(empty), "");
  const std::string fifo = (dir / "fifo.csv").string();
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  std::thread writer([&] {
    std::ofstream out(fifo, std::ios::binary);
    out << bytes;
  });
  const std::string from_fifo = ReadTextFile(fifo);
  writer.join();
  EXPECT_EQ(from_fifo, bytes);
  for (const std::string& bad : {dir.string(), (dir / "absent.csv").string()}) {
    try {
      ReadTextFile(bad);
      ADD_FAILURE() << "expected InputError for " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  fs::remove_all(dir);
}

TEST(Csv, WriterRoundTripsExactlyAndIsAtomic) {
  const fs::path dir = fs::temp_directory_path() / "spinaxis_csv_test_write";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "m.csv").string();
  const std::vector<double> v = {2.4, 0.1 + 0.2, std::nextafter(5.0, 0.0), 0.0};
  const std::vector<double> t_sorted = {0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0};
  WriteCsvAtomic(path, {"t", "x_v", "y_v", "z_v"}, {t_sorted, v, v, v});
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  const CsvTable table = ReadCsv(path, MagSpec());
  ASSERT_EQ(table.rows(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(table.Column("t")[i], t_sorted[i]);  // bit-exact round trip
    EXPECT_EQ(table.Column("x_v")[i], v[i]);
  }
  // A non-finite value throws before anything is written: the old file stays intact.
  const std::vector<double> bad = {1.0, std::numeric_limits<double>::quiet_NaN(), 1.0, 1.0};
  EXPECT_THROW(WriteCsvAtomic(path, {"t", "x_v", "y_v", "z_v"}, {t_sorted, bad, v, v}), ComputationError);
  EXPECT_EQ(ReadCsv(path, MagSpec()).rows(), 4u);
  // NaN written as empty where allowed.
  WriteCsvAtomic(path, {"t", "angle_deg"}, {{1.0, 2.0}, {std::numeric_limits<double>::quiet_NaN(), 5.0}},
                 {"angle_deg"});
  std::ifstream in(path);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(all, "t,angle_deg\n1,\n2,5\n");
  // Writing into a missing folder is an InputError naming the path.
  EXPECT_THROW(WriteCsvAtomic((dir / "no" / "x.csv").string(), {"t"}, {{1.0}}), InputError);
  fs::remove_all(dir);
}

TEST(Json, EscapesAndRejectsNonFinite) {
  EXPECT_EQ(JsonQuote("a\"b\\c\n\t\x01"), "\"a\\\"b\\\\c\\n\\t\\u0001\"");
  EXPECT_EQ(JsonQuote("deg \xC2\xB0"), "\"deg \xC2\xB0\"");  // valid UTF-8 passes through
  EXPECT_EQ(JsonQuote("bad \xFF"), "\"bad \\ufffd\"");      // invalid byte replaced
  EXPECT_THROW(JsonValue(std::numeric_limits<double>::quiet_NaN()), ComputationError);
  EXPECT_THROW(JsonValue(std::numeric_limits<double>::infinity()), ComputationError);
  EXPECT_TRUE(JsonValue::NumberOrNull(std::numeric_limits<double>::infinity()).IsNull());
  JsonValue o = JsonValue::MakeObject();
  o.Set("n", 3).Set("x", 0.1).Set("s", "q\"").Set("list", JsonValue::NumberArray({1.5, -2.0}));
  o.Set("empty", JsonValue::MakeArray()).Set("null", JsonValue()).Set("b", false);
  o.Set("n", 4);  // replaces in place
  o.Set("big", static_cast<std::uint64_t>(18446744073709551615ull));
  EXPECT_EQ(o.Dump(-1),
            "{\"n\":4,\"x\":0.1,\"s\":\"q\\\"\",\"list\":[1.5,-2],\"empty\":[],\"null\":null,\"b\":false,"
            "\"big\":18446744073709551615}");
  EXPECT_EQ(JsonValue::MakeObject().Set("a", 1).Dump(2), "{\n  \"a\": 1\n}\n");
}

}  // namespace
}  // namespace spinaxis

// \brief A small, careful JSON writer (no external JSON library): values, escaping, output.
//
// JsonValue is null, a bool, an integer, a finite double, a string, an array or an object whose
// keys keep their insertion order (so summaries read in a stable, meaningful order). Non-finite
// doubles are rejected when the value is made (JSON has no NaN or infinity); use NumberOrNull()
// where "not available" is a legitimate answer. Strings are UTF-8; invalid UTF-8 bytes are
// written as U+FFFD so that the output is always valid JSON.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace spinaxis {

class JsonValue {
 public:
  using Array = std::vector<JsonValue>;
  using Object = std::vector<std::pair<std::string, JsonValue>>;

  JsonValue() = default;                        ///< null
  JsonValue(std::nullptr_t) {}                  ///< null
  JsonValue(bool b) : value_(b) {}              ///< true / false
  JsonValue(int i) : value_(static_cast<std::int64_t>(i)) {}
  JsonValue(long i) : value_(static_cast<std::int64_t>(i)) {}
  JsonValue(long long i) : value_(static_cast<std::int64_t>(i)) {}
  JsonValue(unsigned i) : value_(static_cast<std::int64_t>(i)) {}
  JsonValue(unsigned long i) : value_(static_cast<std::uint64_t>(i)) {}
  JsonValue(unsigned long long i) : value_(static_cast<std::uint64_t>(i)) {}
  JsonValue(double d);                          ///< throws ComputationError when not finite
  JsonValue(const char* s) : value_(std::string(s)) {}
  JsonValue(std::string s) : value_(std::move(s)) {}

  static JsonValue MakeArray(Array items = {});
  static JsonValue MakeObject();
  /// A number, or null when `d` is NaN or infinite.
  static JsonValue NumberOrNull(double d);
  /// An array of finite numbers (throws ComputationError on a non-finite entry).
  static JsonValue NumberArray(const std::vector<double>& values);
  /// An array of strings.
  static JsonValue StringArray(const std::vector<std::string>& values);

  bool IsNull() const { return std::holds_alternative<std::monostate>(value_); }
  bool IsObject() const { return std::holds_alternative<Object>(value_); }
  bool IsArray() const { return std::holds_alternative<Array>(value_); }

  /// Object: set `key` (replaces an existing key in place, else appends). Throws
  /// ComputationError when this value is not an object. Returns *this for chaining.
  JsonValue& Set(const std::string& key, JsonValue value);
  /// Array: append. Throws ComputationError when this value is not an array.
  JsonValue& Push(JsonValue value);
  /// Object member (nullptr when absent or not an object).
  const JsonValue* Find(const std::string& key) const;

  /// Serialise. indent < 0: compact one line; indent >= 0: pretty, `indent` spaces per level.
  std::string Dump(int indent = 2) const;

 private:
  void DumpTo(std::string& out, int indent, int depth) const;
  std::variant<std::monostate, bool, std::int64_t, std::uint64_t, double, std::string, Array, Object> value_;
};

/// The JSON string literal of `text`, quotes included ("a\"b" -> "\"a\\\"b\"").
std::string JsonQuote(const std::string& text);

/// Shortest decimal text that reads back to exactly `value` (std::to_chars); throws
/// ComputationError when not finite. Used by the JSON and CSV writers.
std::string FormatRoundTrip(double value);
/// The same text appended to *out (no temporary string: the CSV writer's ~10^5 numbers).
void AppendRoundTrip(double value, std::string* out);

}  // namespace spinaxis

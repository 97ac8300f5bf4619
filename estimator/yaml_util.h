// \brief Strict access to YAML documents (yaml-cpp 0.7): typed required/optional keys, unknown and
//        duplicate keys rejected, every error located as "<file>:<line>: <key.path>: <what>".
//
// Numbers must be plain (unquoted) YAML scalars that std::from_chars reads completely and that are
// finite: "fast", "12abc", ".inf", ".nan" and the quoted string "5" are all errors. Strings accept
// any scalar. Booleans are exactly true/false. Sequence items are named "key[i]" (0-based).
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "estimator/csv.h"  // InputIssue, LocatedInputError

namespace spinaxis {

/// Accepted range of a number, and how it is described in messages ("a number > 0").
struct NumberRule {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;  ///< min itself excluded
  bool max_open = false;  ///< max itself excluded
  bool integer = false;   ///< value must be a whole number

  static NumberRule Any() { return {}; }
  static NumberRule Positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static NumberRule NonNegative() { return {0.0, std::numeric_limits<double>::infinity()}; }
  static NumberRule Closed(double lo, double hi) { return {lo, hi}; }
  /// [lo, hi)
  static NumberRule HalfOpen(double lo, double hi) { return {lo, hi, false, true}; }
  NumberRule& Integer() { integer = true; return *this; }

  bool Accepts(double v) const;
  /// "a number", "a number > 0", "a number >= 0", "a number in [-90, 90]", "an integer ...".
  std::string Describe() const;
};

/// A node of a YAML document with the file it came from and its key path.
class YamlNode {
 public:
  /// `fallback_line`: line used when yaml-cpp has no mark; `key_line`: line of the key that
  /// names this node (where "missing required key" errors of this mapping point), 0 if none.
  YamlNode(YAML::Node node, std::string file, std::string key_path, int fallback_line = 0,
           int key_line = 0);

  /// Parse a document from text (`file` names it in messages). The root must be a mapping.
  /// Throws LocatedInputError on a YAML syntax error (with its line) or a non-mapping root.
  static YamlNode Parse(const std::string& text, const std::string& file);

  const YAML::Node& node() const { return node_; }
  const std::string& file() const { return file_; }
  const std::string& key_path() const { return key_path_; }
  /// 1-based line of this node (of its parent when yaml-cpp has no mark).
  int line() const;

  /// The located issue "<file>:<line>: <key_path>: <what>" for this node.
  InputIssue Issue(const std::string& what) const;
  /// Throws LocatedInputError(Issue(what)).
  [[noreturn]] void Fail(const std::string& what) const;

  bool IsMap() const { return node_.IsMap(); }
  bool IsSequence() const { return node_.IsSequence(); }
  bool IsNull() const { return !node_.IsDefined() || node_.IsNull(); }

  // ---- Mappings (each fails with "expected a mapping" when this node is not one). ----

  /// Every key must be one of `allowed` and appear once. An unknown key fails naming the key,
  /// its line, the closest allowed key ("did you mean ...?") and the allowed list.
  void CheckKeys(const std::vector<std::string>& allowed) const;
  bool Has(const std::string& key) const;
  /// Required child; fails "missing required key" (at the line of this mapping's own key, or of
  /// the mapping when it has none) when absent.
  YamlNode Get(const std::string& key) const;
  /// Optional child: nullopt when absent (a key present with an empty value is present).
  std::optional<YamlNode> Find(const std::string& key) const;
  /// Entries of a mapping in file order (keys must be strings).
  std::vector<std::pair<std::string, YamlNode>> Entries() const;

  // ---- Sequences. ----

  /// Items of a sequence (fails "expected a sequence" otherwise); count in [min_count, max_count].
  std::vector<YamlNode> Items(size_t min_count = 0,
                              size_t max_count = std::numeric_limits<size_t>::max()) const;

  // ---- Scalars. ----

  double AsNumber(const NumberRule& rule = NumberRule::Any()) const;
  std::int64_t AsInteger(const NumberRule& rule = NumberRule::Any()) const;
  /// Any scalar as text; fails on null, mappings, sequences, and on "" unless allow_empty.
  std::string AsString(bool allow_empty = false) const;
  bool AsBool() const;
  /// A sequence of numbers, each checked against `rule`, count in [min_count, max_count].
  std::vector<double> AsNumbers(const NumberRule& rule = NumberRule::Any(), size_t min_count = 0,
                                size_t max_count = std::numeric_limits<size_t>::max()) const;
  /// A two-number sequence [lo, hi] with lo < hi (each checked against `rule`).
  std::pair<double, double> AsInterval(const NumberRule& rule = NumberRule::Any()) const;

  // ---- Shortcuts for a key of this mapping. ----

  double Number(const std::string& key, const NumberRule& rule = NumberRule::Any()) const {
    return Get(key).AsNumber(rule);
  }
  double NumberOr(const std::string& key, double fallback,
                  const NumberRule& rule = NumberRule::Any()) const;
  std::string String(const std::string& key) const { return Get(key).AsString(); }
  std::string StringOr(const std::string& key, const std::string& fallback) const;
  bool BoolOr(const std::string& key, bool fallback) const;

 private:
  std::string ChildPath(const std::string& key) const;
  /// What this node is, for "got ..." in messages: "'fast'", "the string '5'", "a mapping".
  std::string Got() const;
  void ExpectMap() const;
  /// Child by key with the line of its key; nullopt when absent.
  std::optional<YamlNode> Child(const std::string& key) const;

  YAML::Node node_;
  std::string file_;
  std::string key_path_;
  int fallback_line_ = 0;
  int key_line_ = 0;
};

/// Edit distance (for "did you mean"): exposed for tests.
size_t EditDistance(const std::string& a, const std::string& b);

}  // namespace spinaxis

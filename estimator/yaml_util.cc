#include "estimator/yaml_util.h"

#include <algorithm>
#include <charconv>
#include <cmath>

#include "estimator/json.h"

namespace spinaxis {

namespace {

std::string Num(double v) {
  if (std::isfinite(v)) return FormatRoundTrip(v);
  return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
}

std::string Shown(const std::string& text) {
  constexpr size_t kMax = 60;
  if (text.size() <= kMax) return text;
  return text.substr(0, kMax) + "...";
}

// Strict number from a plain scalar: the whole text, finite. nullopt when not a number.
std::optional<double> ParseStrictNumber(const std::string& text) {
  std::string_view s(text);
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  if (s.size() > 1 && s.front() == '+' && s[1] != '+' && s[1] != '-') s.remove_prefix(1);
  if (s.empty()) return std::nullopt;
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::general);
  if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// ---- NumberRule ----

bool NumberRule::Accepts(double v) const {
  if (!std::isfinite(v)) return false;
  if (min_open ? !(v > min) : !(v >= min)) return false;
  if (max_open ? !(v < max) : !(v <= max)) return false;
  if (integer && v != std::floor(v)) return false;
  return true;
}

std::string NumberRule::Describe() const {
  const std::string kind = integer ? "an integer" : "a number";
  const bool has_min = std::isfinite(min), has_max = std::isfinite(max);
  if (has_min && has_max) {
    return kind + " in " + (min_open ? "(" : "[") + Num(min) + ", " + Num(max) + (max_open ? ")" : "]");
  }
  if (has_min) return kind + (min_open ? " > " : " >= ") + Num(min);
  if (has_max) return kind + (max_open ? " < " : " <= ") + Num(max);
  return kind;
}

// ---- YamlNode ----

YamlNode::YamlNode(YAML::Node node, std::string file, std::string key_path, int fallback_line,
                   int key_line)
    : node_(std::move(node)), file_(std::move(file)), key_path_(std::move(key_path)),
      fallback_line_(fallback_line), key_line_(key_line) {}

YamlNode YamlNode::Parse(const std::string& text, const std::string& file) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    const int line = e.mark.is_null() ? 0 : e.mark.line + 1;
    throw LocatedInputError({file, line, 0, "", "YAML syntax error: " + e.msg});
  }
  YamlNode out(root, file, "", 1);
  if (!root.IsMap()) {
    out.Fail(root.IsNull() ? "empty document; expected a mapping of keys"
                           : "the document must be a mapping of keys, got " + out.Got());
  }
  return out;
}

int YamlNode::line() const {
  if (node_.IsDefined()) {
    const YAML::Mark mark = node_.Mark();
    if (!mark.is_null() && mark.line >= 0) return mark.line + 1;
  }
  return fallback_line_;
}

InputIssue YamlNode::Issue(const std::string& what) const {
  return InputIssue{file_, line(), 0, key_path_, what};
}

void YamlNode::Fail(const std::string& what) const { throw LocatedInputError(Issue(what)); }

std::string YamlNode::ChildPath(const std::string& key) const {
  return key_path_.empty() ? key : key_path_ + "." + key;
}

std::string YamlNode::Got() const {
  if (!node_.IsDefined() || node_.IsNull()) return "nothing (null)";
  if (node_.IsMap()) return "a mapping";
  if (node_.IsSequence()) return "a sequence";
  if (node_.Tag() == "!") return "the string '" + Shown(node_.Scalar()) + "'";
  return "'" + Shown(node_.Scalar()) + "'";
}

void YamlNode::ExpectMap() const {
  if (!node_.IsMap()) Fail("expected a mapping (key: value lines), got " + Got());
}

void YamlNode::CheckKeys(const std::vector<std::string>& allowed) const {
  ExpectMap();
  std::vector<std::string> seen;
  for (const auto& kv : node_) {
    const YAML::Node key_node = kv.first;
    const int key_line = key_node.Mark().is_null() ? line() : key_node.Mark().line + 1;
    if (!key_node.IsScalar()) {
      throw LocatedInputError({file_, key_line, 0, key_path_, "keys must be plain names"});
    }
    const std::string key = key_node.Scalar();
    const std::string path = ChildPath(key);
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) {
      throw LocatedInputError({file_, key_line, 0, path, "duplicate key (each key may appear once)"});
    }
    seen.push_back(key);
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    std::string list, best;
    size_t best_distance = std::numeric_limits<size_t>::max();
    for (const auto& a : allowed) {
      list += (list.empty() ? "" : ", ") + a;
      const size_t d = EditDistance(key, a);
      if (d < best_distance) {
        best_distance = d;
        best = a;
      }
    }
    std::string what = "unknown key";
    if (!best.empty() && best_distance <= std::max<size_t>(2, key.size() / 3)) {
      what += " (did you mean '" + best + "'?)";
    }
    what += allowed.empty() ? "; no keys are allowed here" : "; allowed keys: " + list;
    throw LocatedInputError({file_, key_line, 0, path, what});
  }
}

std::optional<YamlNode> YamlNode::Child(const std::string& key) const {
  ExpectMap();
  for (const auto& kv : node_) {
    const YAML::Node key_node = kv.first;
    if (!key_node.IsScalar() || key_node.Scalar() != key) continue;
    const int key_line = key_node.Mark().is_null() ? line() : key_node.Mark().line + 1;
    return YamlNode(kv.second, file_, ChildPath(key), key_line, key_line);
  }
  return std::nullopt;
}

bool YamlNode::Has(const std::string& key) const { return Child(key).has_value(); }

YamlNode YamlNode::Get(const std::string& key) const {
  std::optional<YamlNode> child = Child(key);
  if (!child) {
    throw LocatedInputError({file_, key_line_ > 0 ? key_line_ : line(), 0, ChildPath(key),
                             "missing required key"});
  }
  return *child;
}

std::optional<YamlNode> YamlNode::Find(const std::string& key) const { return Child(key); }

std::vector<std::pair<std::string, YamlNode>> YamlNode::Entries() const {
  ExpectMap();
  std::vector<std::pair<std::string, YamlNode>> out;
  for (const auto& kv : node_) {
    const YAML::Node key_node = kv.first;
    if (!key_node.IsScalar()) Fail("keys must be plain names");
    const std::string key = key_node.Scalar();
    const int key_line = key_node.Mark().is_null() ? line() : key_node.Mark().line + 1;
    out.emplace_back(key, YamlNode(kv.second, file_, ChildPath(key), key_line, key_line));
  }
  return out;
}

std::vector<YamlNode> YamlNode::Items(size_t min_count, size_t max_count) const {
  if (!node_.IsSequence()) Fail("expected a sequence ([a, b, ...] or '- ' lines), got " + Got());
  const size_t n = node_.size();
  if (n < min_count || n > max_count) {
    std::string want;
    if (min_count == max_count) {
      want = "exactly " + std::to_string(min_count);
    } else if (max_count == std::numeric_limits<size_t>::max()) {
      want = "at least " + std::to_string(min_count);
    } else {
      want = std::to_string(min_count) + " to " + std::to_string(max_count);
    }
    Fail("expected " + want + " items, got " + std::to_string(n));
  }
  std::vector<YamlNode> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    out.emplace_back(node_[i], file_, key_path_ + "[" + std::to_string(i) + "]", line());
  }
  return out;
}

double YamlNode::AsNumber(const NumberRule& rule) const {
  if (!node_.IsScalar() || node_.Tag() == "!") Fail("expected " + rule.Describe() + ", got " + Got());
  const std::optional<double> v = ParseStrictNumber(node_.Scalar());
  if (!v) Fail("expected " + rule.Describe() + ", got " + Got());
  if (!rule.Accepts(*v)) Fail("expected " + rule.Describe() + ", got " + Num(*v));
  return *v;
}

std::int64_t YamlNode::AsInteger(const NumberRule& rule) const {
  NumberRule r = rule;
  r.integer = true;
  const double v = AsNumber(r);
  if (std::fabs(v) > 9.0e15) Fail("expected " + r.Describe() + ", got " + Num(v) + " (too large)");
  return static_cast<std::int64_t>(v);
}

std::string YamlNode::AsString(bool allow_empty) const {
  if (!node_.IsScalar()) Fail("expected a string, got " + Got());
  const std::string& s = node_.Scalar();
  if (s.empty() && !allow_empty) Fail("expected a non-empty string");
  return s;
}

bool YamlNode::AsBool() const {
  if (node_.IsScalar() && node_.Tag() != "!") {
    if (node_.Scalar() == "true") return true;
    if (node_.Scalar() == "false") return false;
  }
  Fail("expected true or false, got " + Got());
}

std::vector<double> YamlNode::AsNumbers(const NumberRule& rule, size_t min_count,
                                        size_t max_count) const {
  std::vector<double> out;
  for (const YamlNode& item : Items(min_count, max_count)) out.push_back(item.AsNumber(rule));
  return out;
}

std::pair<double, double> YamlNode::AsInterval(const NumberRule& rule) const {
  const std::vector<double> v = AsNumbers(rule, 2, 2);
  if (!(v[0] < v[1])) {
    Fail("expected an interval [lo, hi] with lo < hi, got [" + Num(v[0]) + ", " + Num(v[1]) + "]");
  }
  return {v[0], v[1]};
}

double YamlNode::NumberOr(const std::string& key, double fallback, const NumberRule& rule) const {
  const auto child = Find(key);
  return child ? child->AsNumber(rule) : fallback;
}

std::string YamlNode::StringOr(const std::string& key, const std::string& fallback) const {
  const auto child = Find(key);
  return child ? child->AsString() : fallback;
}

bool YamlNode::BoolOr(const std::string& key, bool fallback) const {
  const auto child = Find(key);
  return child ? child->AsBool() : fallback;
}

}  // namespace spinaxis

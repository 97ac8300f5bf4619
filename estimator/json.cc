#include "estimator/json.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "models/errors.h"

namespace spinaxis {

namespace {

// Length of the valid UTF-8 sequence starting at s[i], or 0 when it is not valid.
size_t Utf8SequenceLength(const std::string& s, size_t i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = byte(i);
  size_t n = 0;
  std::uint32_t cp = 0;
  if (c < 0x80) return 1;
  if ((c & 0xE0) == 0xC0) { n = 2; cp = c & 0x1F; }
  else if ((c & 0xF0) == 0xE0) { n = 3; cp = c & 0x0F; }
  else if ((c & 0xF8) == 0xF0) { n = 4; cp = c & 0x07; }
  else return 0;
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3F);
  }
  // Reject overlong forms, surrogates and values beyond U+10FFFF.
  if ((n == 2 && cp < 0x80) || (n == 3 && cp < 0x800) || (n == 4 && cp < 0x10000)) return 0;
  if ((cp >= 0xD800 && cp <= 0xDFFF) || cp > 0x10FFFF) return 0;
  return n;
}

void AppendIndent(std::string& out, int indent, int depth) {
  out += '\n';
  out.append(static_cast<size_t>(indent) * static_cast<size_t>(depth), ' ');
}

}  // namespace

void AppendRoundTrip(double value, std::string* out) {
  if (!std::isfinite(value)) {
    throw ComputationError("cannot write a non-finite number (NaN or infinity)");
  }
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  if (result.ec != std::errc()) throw ComputationError("number formatting failed");
  out->append(buffer, result.ptr);
}

std::string FormatRoundTrip(double value) {
  std::string out;
  AppendRoundTrip(value, &out);
  return out;
}

std::string JsonQuote(const std::string& text) {
  std::string out;
  out.reserve(text.size() + 2);
  out += '"';
  size_t i = 0;
  while (i < text.size()) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    switch (c) {
      case '"': out += "\\\""; ++i; continue;
      case '\\': out += "\\\\"; ++i; continue;
      case '\b': out += "\\b"; ++i; continue;
      case '\f': out += "\\f"; ++i; continue;
      case '\n': out += "\\n"; ++i; continue;
      case '\r': out += "\\r"; ++i; continue;
      case '\t': out += "\\t"; ++i; continue;
      default: break;
    }
    if (c < 0x20 || c == 0x7F) {
      static const char* kHex = "0123456789abcdef";
      out += "\\u00";
      out += kHex[c >> 4];
      out += kHex[c & 0xF];
      ++i;
      continue;
    }
    const size_t n = Utf8SequenceLength(text, i);
    if (n == 0) {
      out += "\\ufffd";  // invalid byte: replacement character
      ++i;
    } else {
      out.append(text, i, n);
      i += n;
    }
  }
  out += '"';
  return out;
}


JsonValue::JsonValue(double d) : value_(d) {
  if (!std::isfinite(d)) {
    throw ComputationError("JSON cannot hold a non-finite number (NaN or infinity)");
  }
}

JsonValue JsonValue::MakeArray(Array items) {
  JsonValue v;
  v.value_ = std::move(items);
  return v;
}

JsonValue JsonValue::MakeObject() {
  JsonValue v;
  v.value_ = Object{};
  return v;
}

JsonValue JsonValue::NumberOrNull(double d) {
  if (!std::isfinite(d)) return JsonValue();
  return JsonValue(d);
}

JsonValue JsonValue::NumberArray(const std::vector<double>& values) {
  Array items;
  items.reserve(values.size());
  for (double d : values) items.emplace_back(d);
  return MakeArray(std::move(items));
}

JsonValue JsonValue::StringArray(const std::vector<std::string>& values) {
  Array items;
  items.reserve(values.size());
  for (const auto& s : values) items.emplace_back(s);
  return MakeArray(std::move(items));
}

JsonValue& JsonValue::Set(const std::string& key, JsonValue value) {
  auto* object = std::get_if<Object>(&value_);
  if (object == nullptr) throw ComputationError("JSON: Set(\"" + key + "\") on a non-object");
  for (auto& member : *object) {
    if (member.first == key) {
      member.second = std::move(value);
      return *this;
    }
  }
  object->emplace_back(key, std::move(value));
  return *this;
}

JsonValue& JsonValue::Push(JsonValue value) {
  auto* array = std::get_if<Array>(&value_);
  if (array == nullptr) throw ComputationError("JSON: Push on a non-array");
  array->push_back(std::move(value));
  return *this;
}

const JsonValue* JsonValue::Find(const std::string& key) const {
  const auto* object = std::get_if<Object>(&value_);
  if (object == nullptr) return nullptr;
  for (const auto& member : *object) {
    if (member.first == key) return &member.second;
  }
  return nullptr;
}

std::string JsonValue::Dump(int indent) const {
  std::string out;
  DumpTo(out, indent, 0);
  if (indent >= 0) out += '\n';
  return out;
}

void JsonValue::DumpTo(std::string& out, int indent, int depth) const {
  if (std::holds_alternative<std::monostate>(value_)) {
    out += "null";
  } else if (const bool* b = std::get_if<bool>(&value_)) {
    out += *b ? "true" : "false";
  } else if (const std::int64_t* i = std::get_if<std::int64_t>(&value_)) {
    out += std::to_string(*i);
  } else if (const std::uint64_t* u = std::get_if<std::uint64_t>(&value_)) {
    out += std::to_string(*u);
  } else if (const double* d = std::get_if<double>(&value_)) {
    out += FormatRoundTrip(*d);
  } else if (const std::string* s = std::get_if<std::string>(&value_)) {
    out += JsonQuote(*s);
  } else if (const Array* a = std::get_if<Array>(&value_)) {
    if (a->empty()) {
      out += "[]";
      return;
    }
    // Arrays of scalars stay on one line even in pretty mode (long time series read better).
    bool all_scalar = true;
    for (const auto& item : *a) all_scalar = all_scalar && !item.IsArray() && !item.IsObject();
    out += '[';
    for (size_t k = 0; k < a->size(); ++k) {
      if (k > 0) out += indent >= 0 && all_scalar ? ", " : ",";
      if (indent >= 0 && !all_scalar) AppendIndent(out, indent, depth + 1);
      (*a)[k].DumpTo(out, indent, depth + 1);
    }
    if (indent >= 0 && !all_scalar) AppendIndent(out, indent, depth);
    out += ']';
  } else if (const Object* o = std::get_if<Object>(&value_)) {
    if (o->empty()) {
      out += "{}";
      return;
    }
    out += '{';
    for (size_t k = 0; k < o->size(); ++k) {
      if (k > 0) out += ',';
      if (indent >= 0) AppendIndent(out, indent, depth + 1);
      out += JsonQuote((*o)[k].first);
      out += indent >= 0 ? ": " : ":";
      (*o)[k].second.DumpTo(out, indent, depth + 1);
    }
    if (indent >= 0) AppendIndent(out, indent, depth);
    out += '}';
  }
}

}  // namespace spinaxis

// \brief Time: ISO 8601 UTC epochs, seconds after launch, the report's GMT notation, UTC -> TT/UT1.
#include "models/time.h"

#include <erfa.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <regex>
#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kSecondsPerDay = 86400.0;

// Calendar fields of a UTC time (seconds may carry a fraction, and may be 60 in a leap second).
struct UtcFields {
  int year = 0, month = 0, day = 0, hour = 0, minute = 0;
  double second = 0.0;
};

[[noreturn]] void ThrowBadIso(const std::string& text, const std::string& why) {
  throw InputError("invalid UTC time \"" + text + "\": " + why +
                   " (expected YYYY-MM-DDThh:mm:ss[.fff]Z, e.g. 1973-04-16T11:04:40Z)");
}

// Epoch of calendar fields via eraDtf2d; `what` is quoted in the error message.
UtcEpoch EpochFromFields(const UtcFields& f, const std::string& what) {
  UtcEpoch out;
  const int status =
      eraDtf2d("UTC", f.year, f.month, f.day, f.hour, f.minute, f.second, &out.jd1, &out.jd2);
  switch (status) {
    case 0:
    case 1:  // dubious year (before 1960 or far past the leap second table): accepted
      return out;
    case -1:
      ThrowBadIso(what, "year out of range");
    case -2:
      ThrowBadIso(what, "month out of range 01..12");
    case -3:
      ThrowBadIso(what, "day out of range for the month");
    case -4:
      ThrowBadIso(what, "hour out of range 00..23");
    case -5:
      ThrowBadIso(what, "minute out of range 00..59");
    case -6:
      ThrowBadIso(what, "negative seconds");
    default:  // +2, +3: seconds past the end of the day (60 only in a leap second)
      ThrowBadIso(what, "seconds past the end of this UTC day (60 is valid only in a leap second)");
  }
}

// TAI two-part JD of a UTC epoch (the quasi-JD jd1 is kept, jd2 adjusted).
TwoPartJd TaiFromUtc(const UtcEpoch& utc) {
  TwoPartJd tai;
  if (!std::isfinite(utc.jd1) || !std::isfinite(utc.jd2) ||
      eraUtctai(utc.jd1, utc.jd2, &tai.jd1, &tai.jd2) < 0) {
    throw InputError("UTC epoch JD " + std::to_string(utc.jd1) + " + " + std::to_string(utc.jd2) +
                     " is not a valid UTC date");
  }
  return tai;
}

// Calendar fields of an epoch, seconds rounded to `ndp` decimals; also returns the fraction units.
struct SplitEpoch {
  int year = 0, month = 0, day = 0;
  int ihmsf[4] = {0, 0, 0, 0};
};
SplitEpoch SplitUtc(const UtcEpoch& utc, int ndp) {
  SplitEpoch s;
  if (!std::isfinite(utc.jd1) || !std::isfinite(utc.jd2) ||
      eraD2dtf("UTC", ndp, utc.jd1, utc.jd2, &s.year, &s.month, &s.day, s.ihmsf) < 0) {
    throw InputError("UTC epoch JD " + std::to_string(utc.jd1) + " + " + std::to_string(utc.jd2) +
                     " cannot be converted to a calendar date");
  }
  return s;
}

bool AllDigits(const std::string& s, size_t pos, size_t n) {
  if (pos + n > s.size()) return false;
  for (size_t i = pos; i < pos + n; ++i) {
    if (!std::isdigit(static_cast<unsigned char>(s[i]))) return false;
  }
  return true;
}

int ToInt(const std::string& s, size_t pos, size_t n) { return std::stoi(s.substr(pos, n)); }

// Report GMT notation: hours, minutes, seconds.
struct GmtFields {
  int hour = 0, minute = 0;
  double second = 0.0;
};

GmtFields ParseGmtFields(const std::string& text) {
  static const std::regex kGmt(
      R"(^\s*(\d{1,2})\s*hrs?\.?\s*(\d{1,2})\s*min\.?\s*(\d{1,2}(?:\.\d*)?)\s*sec\.?\s*$)",
      std::regex::icase);
  std::smatch m;
  if (!std::regex_match(text, m, kGmt)) {
    throw InputError("invalid report GMT time \"" + text +
                     "\": expected the form \"11 hrs. 10 min. 18.02 sec.\"");
  }
  GmtFields g;
  g.hour = std::stoi(m[1].str());
  g.minute = std::stoi(m[2].str());
  g.second = std::strtod(m[3].str().c_str(), nullptr);
  if (g.hour > 23) throw InputError("invalid report GMT time \"" + text + "\": hours > 23");
  if (g.minute > 59) throw InputError("invalid report GMT time \"" + text + "\": minutes > 59");
  if (!(g.second < 61.0)) {
    throw InputError("invalid report GMT time \"" + text + "\": seconds >= 61");
  }
  return g;
}

}  // namespace

UtcEpoch ParseIso8601Utc(const std::string& text) {
  // Trim surrounding blanks.
  const size_t b = text.find_first_not_of(" \t\r\n");
  const size_t e = text.find_last_not_of(" \t\r\n");
  if (b == std::string::npos) ThrowBadIso(text, "empty");
  const std::string s = text.substr(b, e - b + 1);

  UtcFields f;
  // Date: YYYY-MM-DD
  if (!AllDigits(s, 0, 4) || s.size() < 10 || s[4] != '-' || !AllDigits(s, 5, 2) || s[7] != '-' ||
      !AllDigits(s, 8, 2)) {
    ThrowBadIso(text, "the date is not YYYY-MM-DD");
  }
  f.year = ToInt(s, 0, 4);
  f.month = ToInt(s, 5, 2);
  f.day = ToInt(s, 8, 2);
  if (s.size() == 10) ThrowBadIso(text, "no time of day; write e.g. " + s + "T00:00:00Z");
  if (s[10] != 'T' && s[10] != 't' && s[10] != ' ') {
    ThrowBadIso(text, "expected 'T' between the date and the time");
  }
  // Time: hh:mm[:ss[.fff]]
  if (!AllDigits(s, 11, 2) || s.size() < 16 || s[13] != ':' || !AllDigits(s, 14, 2)) {
    ThrowBadIso(text, "the time is not hh:mm[:ss[.fff]]");
  }
  f.hour = ToInt(s, 11, 2);
  f.minute = ToInt(s, 14, 2);
  size_t pos = 16;
  if (pos < s.size() && s[pos] == ':') {
    if (!AllDigits(s, pos + 1, 2)) ThrowBadIso(text, "seconds must be two digits");
    size_t end = pos + 3;
    if (end < s.size() && s[end] == '.') {
      ++end;
      const size_t frac_begin = end;
      while (end < s.size() && std::isdigit(static_cast<unsigned char>(s[end]))) ++end;
      if (end == frac_begin) ThrowBadIso(text, "no digits after the decimal point");
    }
    f.second = std::strtod(s.substr(pos + 1, end - pos - 1).c_str(), nullptr);
    pos = end;
  }
  // Zone: Z or +00:00 (or -00:00). Anything else is rejected.
  const std::string zone = s.substr(pos);
  if (zone.empty()) {
    ThrowBadIso(
        text, "no time zone; a time without zone is ambiguous: add 'Z' for UTC (e.g. " + s + "Z)");
  }
  if (zone != "Z" && zone != "z" && zone != "+00:00" && zone != "-00:00" && zone != "+0000" &&
      zone != "+00") {
    if (zone[0] == '+' || zone[0] == '-') {
      ThrowBadIso(text,
                  "only UTC is accepted; convert to UTC and write 'Z' instead of \"" + zone + "\"");
    }
    ThrowBadIso(text, "unexpected text \"" + zone + "\" after the time");
  }
  return EpochFromFields(f, text);
}

std::string FormatIso8601Utc(const UtcEpoch& utc, int decimals) {
  if (decimals < 0 || decimals > 9) {
    throw InputError("FormatIso8601Utc: decimals " + std::to_string(decimals) + " is outside 0..9");
  }
  const SplitEpoch s = SplitUtc(utc, decimals);
  char buf[64];
  if (decimals == 0) {
    std::snprintf(buf, sizeof(buf), "%04d-%02d-%02dT%02d:%02d:%02dZ", s.year, s.month, s.day,
                  s.ihmsf[0], s.ihmsf[1], s.ihmsf[2]);
  } else {
    std::snprintf(buf, sizeof(buf), "%04d-%02d-%02dT%02d:%02d:%02d.%0*dZ", s.year, s.month, s.day,
                  s.ihmsf[0], s.ihmsf[1], s.ihmsf[2], decimals, s.ihmsf[3]);
  }
  return buf;
}

UtcEpoch AddSeconds(const UtcEpoch& utc, double seconds) {
  if (!std::isfinite(seconds)) throw InputError("AddSeconds: the number of seconds is not finite");
  const TwoPartJd tai = TaiFromUtc(utc);
  UtcEpoch out;
  if (eraTaiutc(tai.jd1, tai.jd2 + seconds / kSecondsPerDay, &out.jd1, &out.jd2) < 0) {
    throw InputError("AddSeconds: the result is not a valid UTC date");
  }
  return out;
}

double SecondsBetween(const UtcEpoch& from, const UtcEpoch& to) {
  const TwoPartJd a = TaiFromUtc(from), b = TaiFromUtc(to);
  return ((b.jd1 - a.jd1) + (b.jd2 - a.jd2)) * kSecondsPerDay;
}

TwoPartJd TtFromUtc(const UtcEpoch& utc) {
  const TwoPartJd tai = TaiFromUtc(utc);
  TwoPartJd tt;
  eraTaitt(tai.jd1, tai.jd2, &tt.jd1, &tt.jd2);
  return tt;
}

TwoPartJd Ut1FromUtc(const UtcEpoch& utc, double dut1_s) {
  if (!std::isfinite(dut1_s) || std::abs(dut1_s) > 1.0) {
    throw InputError("DUT1 = UT1 - UTC = " + std::to_string(dut1_s) +
                     " s is outside [-1, 1] s (UTC keeps |UT1 - UTC| < 0.9 s)");
  }
  TwoPartJd ut1;
  if (!std::isfinite(utc.jd1) || !std::isfinite(utc.jd2) ||
      eraUtcut1(utc.jd1, utc.jd2, dut1_s, &ut1.jd1, &ut1.jd2) < 0) {
    throw InputError("UTC epoch JD " + std::to_string(utc.jd1) + " + " + std::to_string(utc.jd2) +
                     " is not a valid UTC date");
  }
  return ut1;
}

double DecimalYear(const UtcEpoch& utc) {
  const SplitEpoch s = SplitUtc(utc, 0);
  double jan1_a = 0.0, jan1_b = 0.0, next_a = 0.0, next_b = 0.0;
  eraCal2jd(s.year, 1, 1, &jan1_a, &jan1_b);
  eraCal2jd(s.year + 1, 1, 1, &next_a, &next_b);
  const double days_in_year = (next_a - jan1_a) + (next_b - jan1_b);
  // Quasi-JD days since Jan 1 0h (a leap second is spread over its day: < 1e-8 yr).
  const double days = (utc.jd1 - jan1_a) + (utc.jd2 - jan1_b);
  return s.year + days / days_in_year;
}

double SecondsOfDay(const UtcEpoch& utc) {
  const SplitEpoch s = SplitUtc(utc, 9);
  return 3600.0 * s.ihmsf[0] + 60.0 * s.ihmsf[1] + s.ihmsf[2] + 1e-9 * s.ihmsf[3];
}

double ParseReportGmt(const std::string& text) {
  const GmtFields g = ParseGmtFields(text);
  return 3600.0 * g.hour + 60.0 * g.minute + g.second;
}

std::string FormatReportGmt(double seconds_of_day, int decimals) {
  if (decimals < 0 || decimals > 9) {
    throw InputError("FormatReportGmt: decimals " + std::to_string(decimals) + " is outside 0..9");
  }
  if (!std::isfinite(seconds_of_day) || seconds_of_day < 0.0 || seconds_of_day >= 86401.0) {
    throw InputError("FormatReportGmt: " + std::to_string(seconds_of_day) +
                     " s is not a time of day in [0, 86401) s");
  }
  const long long per_second = static_cast<long long>(std::llround(std::pow(10.0, decimals)));
  const long long units = std::llround(seconds_of_day * static_cast<double>(per_second));
  const long long hours = units / (3600 * per_second);
  const long long minutes = (units - hours * 3600 * per_second) / (60 * per_second);
  const long long sec_units = units - (hours * 3600 + minutes * 60) * per_second;
  char buf[96];
  if (decimals == 0) {
    std::snprintf(buf, sizeof(buf), "%lld hrs. %lld min. %lld sec.", hours, minutes, sec_units);
  } else {
    std::snprintf(buf, sizeof(buf), "%lld hrs. %lld min. %lld.%0*lld sec.", hours, minutes,
                  sec_units / per_second, decimals, sec_units % per_second);
  }
  return buf;
}

double SecondsAfterLaunchFromGmt(const UtcEpoch& launch, const std::string& gmt_text) {
  const GmtFields g = ParseGmtFields(gmt_text);
  const SplitEpoch day = SplitUtc(launch, 9);
  UtcFields f;
  f.year = day.year;
  f.month = day.month;
  f.day = day.day;
  f.hour = g.hour;
  f.minute = g.minute;
  f.second = g.second;
  return SecondsBetween(launch, EpochFromFields(f, gmt_text));
}

}  // namespace spinaxis

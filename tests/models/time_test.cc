// \brief Tests of models/time.h: ISO 8601 UTC, leap seconds, TT/UT1, report GMT notation.
#include "models/time.h"

#include <gtest/gtest.h>

#include <string>

#include "models/errors.h"

namespace spinaxis {
namespace {

constexpr double kDay = 86400.0;

double JdTotal(const UtcEpoch& e) { return e.jd1 + e.jd2; }
double JdTotal(const TwoPartJd& e) { return e.jd1 + e.jd2; }

TEST(Time, ParsesLaunchEpochToKnownJulianDate) {
  // 1973-04-16 0h UTC is JD 2441788.5 (MJD 41788).
  const UtcEpoch e = ParseIso8601Utc("1973-04-16T11:04:40Z");
  const double expected = 2441788.5 + (11 * 3600 + 4 * 60 + 40) / kDay;
  EXPECT_NEAR(JdTotal(e), expected, 1e-9);
  EXPECT_NEAR(SecondsOfDay(e), 11 * 3600 + 4 * 60 + 40, 1e-6);
}

TEST(Time, AcceptedVariantsAgree) {
  const UtcEpoch ref = ParseIso8601Utc("1973-04-16T11:04:00Z");
  for (const char* text : {"1973-04-16 11:04:00Z", "1973-04-16T11:04Z", "1973-04-16T11:04:00+00:00",
                           "  1973-04-16T11:04:00.000Z "}) {
    SCOPED_TRACE(text);
    EXPECT_NEAR(SecondsBetween(ref, ParseIso8601Utc(text)), 0.0, 1e-6);
  }
}

TEST(Time, FormatParseRoundTrip) {
  for (const char* text :
       {"1973-04-16T11:04:40.000Z", "2000-01-01T12:00:00.000Z", "1972-06-30T23:59:60.500Z",
        "2016-12-31T23:59:60.250Z", "1999-12-31T23:59:59.999Z", "1960-01-01T00:00:00.000Z"}) {
    SCOPED_TRACE(text);
    EXPECT_EQ(FormatIso8601Utc(ParseIso8601Utc(text), 3), text);
  }
  EXPECT_EQ(FormatIso8601Utc(ParseIso8601Utc("1973-04-16T11:04:40.123456Z"), 6),
            "1973-04-16T11:04:40.123456Z");
  EXPECT_EQ(FormatIso8601Utc(ParseIso8601Utc("1973-04-16T11:04:40.6Z"), 0), "1973-04-16T11:04:41Z");
}

TEST(Time, LeapSecondIsCountedOnce) {
  // 1972-06-30 had the first leap second: 23:59:59 -> 23:59:60 -> 00:00:00.
  const UtcEpoch a = ParseIso8601Utc("1972-06-30T23:59:59Z");
  const UtcEpoch b = ParseIso8601Utc("1972-07-01T00:00:00Z");
  EXPECT_NEAR(SecondsBetween(a, b), 2.0, 1e-6);
  EXPECT_NEAR(SecondsBetween(b, a), -2.0, 1e-6);
  // A day without a leap second.
  EXPECT_NEAR(SecondsBetween(ParseIso8601Utc("1973-04-16T00:00:00Z"),
                             ParseIso8601Utc("1973-04-17T00:00:00Z")),
              86400.0, 1e-6);
  // AddSeconds steps into and across the leap second.
  EXPECT_EQ(FormatIso8601Utc(AddSeconds(a, 1.0), 3), "1972-06-30T23:59:60.000Z");
  EXPECT_EQ(FormatIso8601Utc(AddSeconds(a, 2.0), 3), "1972-07-01T00:00:00.000Z");
  EXPECT_EQ(FormatIso8601Utc(AddSeconds(b, -2.0), 3), "1972-06-30T23:59:59.000Z");
}

TEST(Time, AddSecondsInvertsSecondsBetween) {
  const UtcEpoch launch = ParseIso8601Utc("1973-04-16T11:04:40Z");
  for (double dt : {-1e5, -3.25, 0.0, 0.001, 338.02, 612.5, 3.0e6}) {
    EXPECT_NEAR(SecondsBetween(launch, AddSeconds(launch, dt)), dt, 1e-6) << dt;
  }
}

TEST(Time, TerrestrialTimeIn1973) {
  // TAI - UTC = 12 s from 1973-01-01 to 1974-01-01; TT - TAI = 32.184 s.
  const UtcEpoch e = ParseIso8601Utc("1973-04-16T11:04:40Z");
  const TwoPartJd tt = TtFromUtc(e);
  const double tt_minus_utc_s = ((tt.jd1 - e.jd1) + (tt.jd2 - e.jd2)) * kDay;
  EXPECT_NEAR(tt_minus_utc_s, 44.184, 1e-6);
  // After 1973-12-31 23:59:60 it is 13 s.
  const UtcEpoch e74 = ParseIso8601Utc("1974-02-01T00:00:00Z");
  const TwoPartJd tt74 = TtFromUtc(e74);
  EXPECT_NEAR(((tt74.jd1 - e74.jd1) + (tt74.jd2 - e74.jd2)) * kDay, 45.184, 1e-6);
}

TEST(Time, Ut1UsesDut1) {
  const UtcEpoch e = ParseIso8601Utc("1973-04-16T11:04:40Z");
  const TwoPartJd ut1 = Ut1FromUtc(e, 0.25);
  EXPECT_NEAR(((ut1.jd1 - e.jd1) + (ut1.jd2 - e.jd2)) * kDay, 0.25, 1e-6);
  const TwoPartJd ut1_zero = Ut1FromUtc(e, 0.0);
  EXPECT_NEAR(JdTotal(ut1_zero), JdTotal(e), 1e-10);
  EXPECT_NEAR(((ut1.jd1 - ut1_zero.jd1) + (ut1.jd2 - ut1_zero.jd2)) * kDay, 0.25, 1e-6);
  EXPECT_THROW(Ut1FromUtc(e, 3.0), InputError);
  // Sanity: TT is not UT1.
  EXPECT_GT(std::abs(JdTotal(TtFromUtc(e)) - JdTotal(ut1)) * kDay, 40.0);
}

TEST(Time, DecimalYear) {
  EXPECT_NEAR(DecimalYear(ParseIso8601Utc("1973-01-01T00:00:00Z")), 1973.0, 1e-12);
  // 1973-04-16 11:04:40 is day 105 (0-based) + 0.46157 of 365.
  const double expected = 1973.0 + (105.0 + (11 * 3600 + 4 * 60 + 40) / kDay) / 365.0;
  EXPECT_NEAR(DecimalYear(ParseIso8601Utc("1973-04-16T11:04:40Z")), expected, 1e-9);
  EXPECT_NEAR(DecimalYear(ParseIso8601Utc("1972-07-01T12:00:00Z")), 1972.0 + 182.5 / 366.0, 1e-9);
  EXPECT_NEAR(DecimalYear(ParseIso8601Utc("1973-12-31T23:59:59Z")), 1974.0, 1e-7);
}

TEST(Time, ReportGmtParseAndFormat) {
  EXPECT_NEAR(ParseReportGmt("11 hrs. 10 min. 18.02 sec."), 11 * 3600 + 10 * 60 + 18.02, 1e-9);
  EXPECT_NEAR(ParseReportGmt("11hrs.10min.18.02sec"), 40218.02, 1e-9);
  EXPECT_NEAR(ParseReportGmt(" 11 HRS 4 MIN 40 SEC "), 39880.0, 1e-9);
  EXPECT_EQ(FormatReportGmt(40218.02), "11 hrs. 10 min. 18.02 sec.");
  EXPECT_EQ(FormatReportGmt(39880.0, 0), "11 hrs. 4 min. 40 sec.");
  // Rounding carries into minutes.
  EXPECT_EQ(FormatReportGmt(39899.999, 2), "11 hrs. 5 min. 0.00 sec.");
  for (double s : {0.0, 1.5, 40218.02, 86399.99}) {
    EXPECT_NEAR(ParseReportGmt(FormatReportGmt(s, 2)), s, 1e-9) << s;
  }
  EXPECT_THROW(FormatReportGmt(-1.0), InputError);
}

TEST(Time, SecondsAfterLaunchFromReportGmt) {
  const UtcEpoch launch = ParseIso8601Utc("1973-04-16T11:04:40Z");
  EXPECT_NEAR(SecondsAfterLaunchFromGmt(launch, "11 hrs. 10 min. 18.02 sec."), 338.02, 1e-6);
  EXPECT_NEAR(SecondsAfterLaunchFromGmt(launch, "11 hrs. 4 min. 30 sec."), -10.0, 1e-6);
  // Across the 1972-06-30 leap second.
  const UtcEpoch late = ParseIso8601Utc("1972-06-30T23:59:00Z");
  EXPECT_NEAR(SecondsAfterLaunchFromGmt(late, "23 hrs. 59 min. 60.5 sec."), 60.5, 1e-6);
}

TEST(Time, RejectsBadIsoText) {
  for (const char* text :
       {"", "garbage", "1973-04-16", "1973-04-16T11:04:40", "1973-13-01T00:00:00Z",
        "1973-02-29T00:00:00Z", "1973-04-31T00:00:00Z", "1973-04-16T24:00:00Z",
        "1973-04-16T11:60:00Z", "1973-04-16T11:04:60Z", "1973-04-16T11:04:40+01:00",
        "1973-04-16T11:04:40.Z", "1973-4-16T11:04:40Z", "1973-04-16X11:04:40Z",
        "1973-04-16T11:04:40Zjunk", "1973-04-16T11:4:40Z"}) {
    SCOPED_TRACE(text);
    EXPECT_THROW(ParseIso8601Utc(text), InputError);
  }
}

TEST(Time, MissingZoneMessageSaysAddZAndQuotesText) {
  try {
    ParseIso8601Utc("1973-04-16T11:04:40");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("\"1973-04-16T11:04:40\""), std::string::npos) << msg;
    EXPECT_NE(msg.find("add 'Z'"), std::string::npos) << msg;
  }
}

TEST(Time, RejectsBadReportGmt) {
  for (const char* text :
       {"", "11:10:18.02", "11 hrs. 10 min.", "25 hrs. 0 min. 0 sec.", "11 hrs. 61 min. 0 sec.",
        "11 hrs. 10 min. 75 sec.", "11 hrs. 10 min. 18.02 sec. extra"}) {
    SCOPED_TRACE(text);
    EXPECT_THROW(ParseReportGmt(text), InputError);
  }
  const UtcEpoch launch = ParseIso8601Utc("1973-04-16T11:04:40Z");
  // 60 s is a leap second only on a leap-second day.
  EXPECT_THROW(SecondsAfterLaunchFromGmt(launch, "11 hrs. 10 min. 60.5 sec."), InputError);
}

}  // namespace
}  // namespace spinaxis

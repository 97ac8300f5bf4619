// \brief Time: ISO 8601 UTC epochs, seconds after launch, the report's GMT notation, UTC -> TT/UT1.
//
// Epochs are ERFA two-part quasi Julian Dates in UTC (jd1 + jd2, as eraDtf2d returns them), so
// leap seconds are handled by ERFA. Times in a flight are seconds after the launch epoch [s],
// counted in SI seconds (TAI), so a leap second inside a flight is not double counted.
#pragma once

#include <string>

namespace spinaxis {

/// A UTC epoch as an ERFA two-part quasi Julian Date (jd1 + jd2 [d]).
struct UtcEpoch {
  double jd1 = 0.0;  ///< first part [d] (usually the 0h JD of the day)
  double jd2 = 0.0;  ///< second part [d]
};

/// A two-part Julian Date in a continuous scale (TT, TAI or UT1).
struct TwoPartJd {
  double jd1 = 0.0;  ///< [d]
  double jd2 = 0.0;  ///< [d]
};

/// Parse "YYYY-MM-DDThh:mm:ss[.fff]Z" (also accepts a space for 'T' and "+00:00" for 'Z';
/// seconds may be omitted). Throws InputError naming the text when it is not a valid UTC time.
UtcEpoch ParseIso8601Utc(const std::string& text);

/// Format as "YYYY-MM-DDThh:mm:ss.fffZ" with `decimals` digits of seconds (0..9).
std::string FormatIso8601Utc(const UtcEpoch& utc, int decimals = 3);

/// The epoch `seconds` [s] (SI, may be negative) after `utc`.
UtcEpoch AddSeconds(const UtcEpoch& utc, double seconds);

/// Seconds [s] (SI) from `from` to `to`.
double SecondsBetween(const UtcEpoch& from, const UtcEpoch& to);

/// UTC -> TT (ERFA eraUtctai + eraTaitt).
TwoPartJd TtFromUtc(const UtcEpoch& utc);

/// UTC -> UT1 given DUT1 = UT1 - UTC [s] (ERFA eraUtcut1).
TwoPartJd Ut1FromUtc(const UtcEpoch& utc, double dut1_s);

/// Decimal year of a UTC epoch (for the IGRF time interpolation), e.g. 1973.2904.
double DecimalYear(const UtcEpoch& utc);

/// Seconds after 0h UTC of the epoch's day [s].
double SecondsOfDay(const UtcEpoch& utc);

/// Parse the report's GMT notation, e.g. "11 hrs. 10 min. 18.02 sec." (Figure 29), to seconds
/// after 0h [s]. Tolerates "sec" without the dot and missing spaces. Throws InputError.
double ParseReportGmt(const std::string& text);

/// Format seconds after 0h [s] in the report's notation: "11 hrs. 10 min. 18.02 sec.".
std::string FormatReportGmt(double seconds_of_day, int decimals = 2);

/// Seconds after launch [s] of a report-notation GMT time of the launch day.
double SecondsAfterLaunchFromGmt(const UtcEpoch& launch, const std::string& gmt_text);

}  // namespace spinaxis

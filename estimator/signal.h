// \brief Small signal-processing helpers shared by the estimator's pipelines.
#pragma once

#include <cstddef>
#include <vector>

namespace spinaxis {

/// Centred windowed-sinc (Blackman) low-pass FIR kernel of 2 half_taps + 1 taps with unit DC
/// gain, zero phase: cutoff_hz [Hz] at sample_rate_hz [Hz]. The caller checks the arguments.
std::vector<double> LowpassKernel(double cutoff_hz, double sample_rate_hz, int half_taps);

/// The A09.209-1 magnetometer's telemetry rate [Hz], 1000/3: the rate the estimators' default
/// lengths in samples were chosen at.
inline constexpr double kReferenceTelemetryRateHz = 1000.0 / 3.0;

/// A length of samples_at_reference samples at kReferenceTelemetryRateHz, the same length in
/// time at sample_rate_hz [Hz]: round(samples_at_reference x sample_rate_hz / 333.3), at least
/// 1 and at most max_samples. So a kernel keeps its transition band in Hz and a decimation its
/// kept rate when a flight is telemetered at another rate.
int SamplesAtRate(int samples_at_reference, double sample_rate_hz, int max_samples);

/// The p-quantile (p in [0, 1]) of v, linear between order statistics; NaN when v is empty.
double Percentile(std::vector<double> v, double p);

/// Telemetry channels on one uniform time grid, their dropped rows filled where they can be.
struct GapFilledSeries {
  std::vector<double> t_s;                  ///< every row of the grid [s] (the given times where present)
  std::vector<std::vector<double>> values;  ///< per channel, on t_s
  std::vector<char> filled;                 ///< 1 on a dropped row filled from the local fit
  std::vector<char> unfilled;               ///< 1 on a dropped row only bridged linearly (too long a gap)
                                            ///< (each dropped row is one of the two; the rest are the
                                            ///< given rows, in order)
  size_t gaps_filled = 0, gaps_bridged = 0;
  bool on_grid = false;  ///< false: the times were not on one grid and are returned as given
};

/// The rows of channels (sampled at t_s, ascending) put on the grid t_s[0] + k dt_s, each gap of
/// dropped rows of at most max_gap rows filled per channel from a least-squares fit to up to 16
/// present rows on each side (at least 8 on each): a cubic in time, the line at line_hz [Hz] and
/// the channel's own dominant frequency (the spin, from its mean crossings over +-160 rows; left
/// out where it crosses fewer than 4 times), each sinusoid with a linearly varying amplitude (the
/// line drifts by ~0.5 Hz). Fit the channels where the line is a sinusoid (the field, not the
/// volts through a nonlinear curve). A fit row more than outlier_limit off (a spike) is dropped
/// and the fit repeated, 3 times at most. Longer gaps, and gaps without enough rows around, are
/// bridged linearly and marked unfilled (on every channel). Times off the grid by more than a
/// quarter step, or not increasing, leave everything as given (on_grid false).
GapFilledSeries FillGaps(const std::vector<double>& t_s, const std::vector<std::vector<double>>& channels,
                         double dt_s, double line_hz, int max_gap, double outlier_limit);

/// One telemetry channel with its spikes (single-sample errors of any size and sign) removed.
struct DespikedChannel {
  std::vector<double> values;  ///< the series with each spike's fitted amplitude taken out
  std::vector<char> fitted;    ///< 1 where a spike was found and its fitted amplitude taken out
  std::vector<char> flagged;   ///< 1 at an invalid sample and in a cluster that spikes do not explain
  size_t spikes = 0;           ///< spikes found and taken out
};

/// Spikes on a channel v sampled every dt_s [s] under a sinusoidal line near line_hz [Hz] (the
/// motor), found against the prediction from the two neighbours on each side that is exact for a
/// linear trend plus the line: y_i = (v[i-2] - w1 (v[i-1] + v[i+1]) + w0 v[i] + v[i+2]) / w0,
/// w1 = 2 + 2c, w0 = 2 + 4c, c = cos(2 pi line_hz dt_s) (the product of the annihilators of a
/// trend and of the line). A spike a at p gives a (1/w0, -w1/w0, 1, -w1/w0, 1/w0) on y at p-2..p+2,
/// so two spikes two samples apart put their largest |y| on the good sample between them: each
/// cluster of |y| above 8 robust sigmas (at least min_limit) is therefore fitted by least squares
/// with spikes at every set of 1, then 2, then 3 of its positions, the best set of the smallest
/// size that leaves no |y| above the limit taken; the fitted amplitudes are taken out of v. A
/// cluster that 3 spikes do not explain (a level shift), or longer than 24 samples, is flagged
/// whole and left.
/// Invalid samples (invalid[i] != 0, e.g. beyond the vendor curve) are flagged and, unless a
/// spike was fitted there, replaced by the median of their four neighbours. Where the line sits
/// at a quarter of the sample rate (|w0| <= 0.5) the prediction is the median of the four
/// neighbours and each local peak above the limit is one spike.
DespikedChannel DespikeChannel(const std::vector<double>& v, double line_hz, double dt_s,
                               const std::vector<char>& invalid, double min_limit);

}  // namespace spinaxis

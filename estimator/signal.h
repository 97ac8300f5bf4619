// \brief Small signal-processing helpers shared by the estimator's pipelines.
#pragma once

#include <vector>

namespace spinaxis {

/// Centred windowed-sinc (Blackman) low-pass FIR kernel of 2 half_taps + 1 taps with unit DC
/// gain, zero phase: cutoff_hz [Hz] at sample_rate_hz [Hz]. The caller checks the arguments.
std::vector<double> LowpassKernel(double cutoff_hz, double sample_rate_hz, int half_taps);

/// The p-quantile (p in [0, 1]) of v, linear between order statistics; NaN when v is empty.
double Percentile(std::vector<double> v, double p);

}  // namespace spinaxis

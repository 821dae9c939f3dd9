// Order statistics for the robust steps of detection and measurement (plateau levels, residual
// scales, outlier limits). One definition, so that every "median" in the pipeline means the same.
#pragma once

#include <vector>

namespace circlemetry {

// The element of rank min(n − 1, ⌊q·n⌋) in increasing order (no interpolation); 0 for no values.
double Quantile(std::vector<double> values, double q);

// Quantile(values, 0.5): the upper median for an even count; 0 for no values.
double Median(std::vector<double> values);

// Quantile of integer values given as counts (counts[v]: how many equal v), by the same rank
// rule: the value of rank min(n − 1, ⌊q·n⌋); 0 for no values. For ~10⁵ small integers (grey-level
// differences) it spares the selection.
int QuantileOfCounts(const std::vector<long long>& counts, double q);

}  // namespace circlemetry

#include "circlemetry/core/robust_statistics.h"

#include <algorithm>

namespace circlemetry {

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(q * values.size()));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

double Median(std::vector<double> values) { return Quantile(std::move(values), 0.5); }

int QuantileOfCounts(const std::vector<long long>& counts, double q) {
  long long n = 0;
  for (const long long c : counts) n += c;
  if (n == 0) return 0;
  const long long k = std::min(n - 1, static_cast<long long>(q * static_cast<double>(n)));
  long long below = 0;
  for (size_t v = 0; v < counts.size(); ++v) {
    below += counts[v];
    if (below > k) return static_cast<int>(v);
  }
  return static_cast<int>(counts.size()) - 1;
}

}  // namespace circlemetry

// core/robust_statistics.h: the counted quantile follows Quantile's rank rule exactly.
#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "circlemetry/core/robust_statistics.h"

namespace circlemetry {
namespace {

TEST(RobustStatistics, QuantileOfCountsIsQuantileOfTheValuesItCounts) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<long long> counts(40, 0);
    std::vector<double> values;
    const int n = 1 + trial * 7;
    for (int i = 0; i < n; ++i) {
      const int v = static_cast<int>(rng() % 40);
      ++counts[v];
      values.push_back(v);
    }
    for (double q : {0.0, 0.1, 0.5, 0.9, 1.0}) {
      EXPECT_EQ(QuantileOfCounts(counts, q), Quantile(values, q)) << "n " << n << " q " << q;
    }
  }
  EXPECT_EQ(QuantileOfCounts(std::vector<long long>(10, 0), 0.5), 0);
  EXPECT_EQ(QuantileOfCounts({0, 0, 3}, 0.5), 2);
}

}  // namespace
}  // namespace circlemetry

#include "circlemetry/metrology/edge_contours.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

constexpr int kBins = 4096;  // 3×3 Sobel L1 on 8 bit stays below 2·1020

// 4-neighbours first, so a staircase is walked pixel by pixel instead of being cut diagonally.
constexpr int kDx[8] = {1, 0, -1, 0, 1, -1, -1, 1};
constexpr int kDy[8] = {0, 1, 0, -1, 1, 1, -1, -1};

// The first column ≥ x of the row that is nonzero, else w. An edge map is mostly zeros: they are
// skipped eight at a time.
int NextNonZero(const uchar* row, int x, int w) {
  for (; x + 8 <= w; x += 8) {
    uint64_t word;
    std::memcpy(&word, row + x, sizeof word);
    if (word) break;
  }
  while (x < w && !row[x]) ++x;
  return x;
}

}  // namespace

GradientHistogram::GradientHistogram() : bins_(kBins, 0) {}

void GradientHistogram::Add(const cv::Mat& dx, const cv::Mat& dy, const cv::Mat& mask) {
  if (dx.type() != CV_16SC1 || dy.type() != CV_16SC1 || dx.size() != dy.size())
    throw std::invalid_argument("GradientHistogram::Add: dx, dy must be CV_16SC1 of one size");
  if (!mask.empty() && (mask.type() != CV_8UC1 || mask.size() != dx.size()))
    throw std::invalid_argument("GradientHistogram::Add: mask must be CV_8UC1 of the same size");
  for (int y = 0; y < dx.rows; ++y) {
    const short* px = dx.ptr<short>(y);
    const short* py = dy.ptr<short>(y);
    const uchar* pm = mask.empty() ? nullptr : mask.ptr<uchar>(y);
    for (int x = 0; x < dx.cols; ++x) {
      if (pm && !pm[x]) continue;
      const int m = std::min(kBins - 1, std::abs(px[x]) + std::abs(py[x]));
      ++bins_[m];
      ++count_;
    }
  }
}

void GradientHistogram::AddSobel(const cv::Mat& gray, const std::vector<PixelSpan>& spans) {
  if (gray.type() != CV_8UC1)
    throw std::invalid_argument("GradientHistogram::AddSobel: gray must be CV_8UC1");
  const int w = gray.cols, h = gray.rows;
  std::vector<uint16_t> magnitude;
  for (const PixelSpan& span : spans) {
    if (span.y < 0 || span.y >= h || span.x_begin < 0 || span.x_end > w)
      throw std::invalid_argument("GradientHistogram::AddSobel: span outside the image");
    if (span.x_end <= span.x_begin) continue;
    // Rows above and below, replicated at the border as cv::spatialGradient does.
    const uchar* t = gray.ptr<uchar>(std::max(span.y - 1, 0));
    const uchar* c = gray.ptr<uchar>(span.y);
    const uchar* b = gray.ptr<uchar>(std::min(span.y + 1, h - 1));
    // In 16 bits: |dx| + |dy| ≤ 2040 on 8-bit data.
    auto l1 = [&](int xm, int x, int xp) {
      const int16_t gx =
          static_cast<int16_t>((t[xp] - t[xm]) + 2 * (c[xp] - c[xm]) + (b[xp] - b[xm]));
      const int16_t gy =
          static_cast<int16_t>((b[xm] + 2 * b[x] + b[xp]) - (t[xm] + 2 * t[x] + t[xp]));
      return static_cast<uint16_t>(std::abs(gx) + std::abs(gy));
    };
    magnitude.resize(span.x_end - span.x_begin);
    uint16_t* m = magnitude.data();  // m[x − x_begin] for column x
    const int x0 = span.x_begin;
    // The columns with both neighbours inside in one branch-free loop the compiler vectorises;
    // the border columns (replicated) apart. Only the histogram's increments stay scalar.
    const int inner_begin = std::max(span.x_begin, 1), inner_end = std::min(span.x_end, w - 1);
    for (int x = span.x_begin; x < std::min(inner_begin, span.x_end); ++x)
      m[x - x0] = l1(std::max(x - 1, 0), x, std::min(x + 1, w - 1));
    for (int x = inner_begin; x < inner_end; ++x) m[x - x0] = l1(x - 1, x, x + 1);
    for (int x = std::max(inner_end, inner_begin); x < span.x_end; ++x)
      m[x - x0] = l1(std::max(x - 1, 0), x, std::min(x + 1, w - 1));
    for (const uint16_t v : magnitude) ++bins_[std::min(kBins - 1, static_cast<int>(v))];
    count_ += span.x_end - span.x_begin;
  }
}

void GradientHistogram::Merge(const GradientHistogram& other) {
  for (int i = 0; i < kBins; ++i) bins_[i] += other.bins_[i];
  count_ += other.count_;
}

CannyThresholds GradientHistogram::OtsuThresholds(double low_ratio, double noise_factor) const {
  CannyThresholds t;
  if (count_ == 0) return t;
  double total_sum = 0;
  for (int i = 0; i < kBins; ++i) total_sum += static_cast<double>(i) * bins_[i];
  double best_var = -1, w0 = 0, sum0 = 0;
  int best = 0;
  for (int i = 0; i < kBins - 1; ++i) {
    w0 += bins_[i];
    sum0 += static_cast<double>(i) * bins_[i];
    const double w1 = count_ - w0;
    if (w0 <= 0 || w1 <= 0) continue;
    const double m0 = sum0 / w0, m1 = (total_sum - sum0) / w1;
    const double var = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (var > best_var) {
      best_var = var;
      best = i;
    }
  }
  long long acc = 0;
  int median = 0;
  for (int i = 0; i < kBins; ++i) {
    acc += bins_[i];
    if (2 * acc >= count_) {
      median = i;
      break;
    }
  }
  t.high = std::max(best + 0.5, noise_factor * std::max(median, 1));
  t.low = low_ratio * t.high;
  return t;
}

EdgeChains TraceEdgeChains(const cv::Mat& edges, const EdgeTraceOptions& options,
                           const Eigen::Vector2d& offset) {
  options.Validate();
  if (edges.empty()) return {};
  if (edges.type() != CV_8UC1) throw std::invalid_argument("TraceEdgeChains: need CV_8UC1 edges");
  cv::Mat todo = edges.clone();  // nonzero = not yet traced
  const int w = edges.cols, h = edges.rows;
  auto next_of = [&](int x, int y, int* nx, int* ny) {
    for (int k = 0; k < 8; ++k) {
      const int xx = x + kDx[k], yy = y + kDy[k];
      if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
      if (todo.at<uchar>(yy, xx)) {
        *nx = xx;
        *ny = yy;
        return true;
      }
    }
    return false;
  };

  std::vector<std::vector<Eigen::Vector2i>> raw;
  for (int y = 0; y < h; ++y) {
    const uchar* row = todo.ptr<uchar>(y);
    for (int x = 0; x < w; ++x) {
      if (!row[x]) {
        x = NextNonZero(row, x, w) - 1;
        continue;
      }
      std::vector<Eigen::Vector2i> forward{{x, y}}, backward;
      todo.at<uchar>(y, x) = 0;
      int cx = x, cy = y, nx, ny;
      while (next_of(cx, cy, &nx, &ny)) {
        todo.at<uchar>(ny, nx) = 0;
        forward.push_back({nx, ny});
        cx = nx;
        cy = ny;
      }
      cx = x;
      cy = y;
      while (next_of(cx, cy, &nx, &ny)) {
        todo.at<uchar>(ny, nx) = 0;
        backward.push_back({nx, ny});
        cx = nx;
        cy = ny;
      }
      std::reverse(backward.begin(), backward.end());
      backward.insert(backward.end(), forward.begin(), forward.end());
      raw.push_back(std::move(backward));
    }
  }

  // Gap filling: repeatedly join the closest pair of chain ends within max_gap_px. An end may
  // also join the other end of its own chain, which closes a loop.
  EdgeChains out;
  std::vector<bool> alive(raw.size(), true);
  std::vector<bool> closed(raw.size(), false);
  const double max_gap2 = options.max_gap_px * options.max_gap_px;
  for (size_t i = 0; i < raw.size(); ++i) {
    const auto& c = raw[i];
    if (c.size() >= 8 && (c.front() - c.back()).cast<double>().squaredNorm() <= 2.0)
      closed[i] = true;
  }
  while (true) {
    double best = max_gap2 + 1e-9;
    int bi = -1, bj = -1;
    bool bi_front = false, bj_front = false;
    for (size_t i = 0; i < raw.size(); ++i) {
      if (!alive[i] || closed[i]) continue;
      for (size_t j = i; j < raw.size(); ++j) {
        if (!alive[j] || closed[j]) continue;
        for (int ei = 0; ei < 2; ++ei) {
          for (int ej = 0; ej < 2; ++ej) {
            if (i == j && (ei == ej || raw[i].size() < 8)) continue;
            const Eigen::Vector2i& a = ei ? raw[i].front() : raw[i].back();
            const Eigen::Vector2i& b = ej ? raw[j].front() : raw[j].back();
            const double d2 = (a - b).cast<double>().squaredNorm();
            // Adjacent ends (d² ≤ 2) are the same curve cut by the tracer at a junction or
            // staircase; they are joined too but count as a gap only when farther apart.
            if (d2 < best) {
              best = d2;
              bi = static_cast<int>(i);
              bj = static_cast<int>(j);
              bi_front = ei;
              bj_front = ej;
            }
          }
        }
      }
    }
    if (bi < 0) break;
    const Eigen::Vector2i a = bi_front ? raw[bi].front() : raw[bi].back();
    const Eigen::Vector2i b = bj_front ? raw[bj].front() : raw[bj].back();
    if (best > 2.0 + 1e-9) out.connection_points.push_back(0.5 * (a + b).cast<double>() + offset);
    if (bi == bj) {
      closed[bi] = true;
      continue;
    }
    auto& A = raw[bi];
    auto& B = raw[bj];
    if (bi_front) std::reverse(A.begin(), A.end());   // joined end at A's back
    if (!bj_front) std::reverse(B.begin(), B.end());  // joined end at B's front
    A.insert(A.end(), B.begin(), B.end());
    alive[bj] = false;
  }
  for (size_t i = 0; i < raw.size(); ++i) {
    if (!alive[i] || static_cast<int>(raw[i].size()) < options.min_length) continue;
    EdgeChain chain;
    chain.closed = closed[i];
    chain.points.reserve(raw[i].size());
    for (const auto& p : raw[i]) chain.points.push_back(p.cast<double>() + offset);
    out.chains.push_back(std::move(chain));
  }
  return out;
}

void EdgeTraceOptions::Validate() const {
  const OptionChecks check("edge trace options");
  check.NonNegative(max_gap_px, "max_gap_px");
  check.AtLeast(min_length, 2, "min_length");
}

}  // namespace circlemetry

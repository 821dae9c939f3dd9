#include "circlemetry/calib/grid_ordering.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>

namespace circlemetry {
namespace {

using Node = std::pair<int, int>;  // lattice coordinates (a, b)

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// Uniform bucket grid over the points for "nearest point to a prediction" queries.
class PointIndex {
 public:
  PointIndex(const std::vector<Eigen::Vector2d>& pts, double cell) : pts_(pts), cell_(cell) {
    for (size_t i = 0; i < pts.size(); ++i) buckets_[Key(Cell(pts[i].x()), Cell(pts[i].y()))].push_back(i);
  }
  // Nearest point within `radius` of q, or −1.
  int Nearest(const Eigen::Vector2d& q, double radius) const {
    int best = -1;
    double best_d = radius;
    const long x0 = Cell(q.x() - radius), x1 = Cell(q.x() + radius);
    const long y0 = Cell(q.y() - radius), y1 = Cell(q.y() + radius);
    for (long cx = x0; cx <= x1; ++cx) {
      for (long cy = y0; cy <= y1; ++cy) {
        auto it = buckets_.find(Key(cx, cy));
        if (it == buckets_.end()) continue;
        for (int i : it->second) {
          const double d = (pts_[i] - q).norm();
          if (d <= best_d) best_d = d, best = i;
        }
      }
    }
    return best;
  }
  // The k nearest other points of point i (brute force is fine for seeds).
  std::vector<int> Neighbours(int i, int k) const {
    std::vector<int> idx;
    for (size_t j = 0; j < pts_.size(); ++j) if (int(j) != i) idx.push_back(j);
    k = std::min<int>(k, idx.size());
    std::partial_sort(idx.begin(), idx.begin() + k, idx.end(), [&](int a, int b) {
      return (pts_[a] - pts_[i]).squaredNorm() < (pts_[b] - pts_[i]).squaredNorm();
    });
    idx.resize(k);
    return idx;
  }

 private:
  long Cell(double v) const { return long(std::floor(v / cell_)); }
  // Packs two signed cell indices; done on unsigned values because shifting a negative is UB.
  static long long Key(long x, long y) {
    const uint64_t ux = static_cast<uint32_t>(x), uy = static_cast<uint32_t>(y);
    return static_cast<long long>((ux << 32) | uy);
  }
  const std::vector<Eigen::Vector2d>& pts_;
  double cell_;
  std::unordered_map<long long, std::vector<int>> buckets_;
};

struct Seed {
  int center = -1;
  Eigen::Vector2d e1, e2;  // lattice steps, Cross(e1, e2) > 0
  double score = 0;        // smaller is better
};

// A seed is a point whose neighbours contain ±e1 and ±e2 with e2 roughly perpendicular.
bool MakeSeed(const std::vector<Eigen::Vector2d>& pts, const PointIndex& index, int i, Seed* seed) {
  const std::vector<int> nb = index.Neighbours(i, 8);
  if (nb.size() < 4) return false;
  const Eigen::Vector2d p = pts[i];
  const Eigen::Vector2d v1 = pts[nb[0]] - p;
  const double l1 = v1.norm();
  auto find_near = [&](const Eigen::Vector2d& target, double tol) {
    int best = -1;
    double bd = tol;
    for (int j : nb) {
      const double d = (pts[j] - target).norm();
      if (d < bd) bd = d, best = j;
    }
    return best;
  };
  const int opp1 = find_near(p - v1, 0.3 * l1);
  if (opp1 < 0) return false;
  // The most perpendicular neighbour of similar length.
  int j2 = -1;
  double best_cos = 0.5;
  for (int j : nb) {
    const Eigen::Vector2d v = pts[j] - p;
    const double l = v.norm();
    if (l < 0.5 * l1 || l > 2.0 * l1) continue;
    const double c = std::abs(v.dot(v1)) / (l * l1);
    if (c < best_cos) best_cos = c, j2 = j;
  }
  if (j2 < 0) return false;
  Eigen::Vector2d v2 = pts[j2] - p;
  const int opp2 = find_near(p - v2, 0.3 * v2.norm());
  if (opp2 < 0) return false;
  if (Cross(v1, v2) < 0) v2 = -v2;
  Eigen::Vector2d e1 = 0.5 * (v1 - (pts[opp1] - p));
  Eigen::Vector2d e2 = Cross(v1, pts[j2] - p) > 0 ? 0.5 * ((pts[j2] - p) - (pts[opp2] - p))
                                                   : 0.5 * ((pts[opp2] - p) - (pts[j2] - p));
  // Under strong foreshortening an asymmetric grid's second neighbours can be nearer than the
  // diagonal ones; then the true lattice steps are the half-diagonals of this cross.
  const double tol = 0.2 * std::min(e1.norm(), e2.norm());
  if (index.Nearest(p + 0.5 * (e1 + e2), tol) >= 0 && index.Nearest(p + 0.5 * (e1 - e2), tol) >= 0) {
    const Eigen::Vector2d f1 = 0.5 * (e1 - e2), f2 = 0.5 * (e1 + e2);
    e1 = f1;
    e2 = f2;
  }
  seed->center = i;
  seed->e1 = e1;
  seed->e2 = e2;
  seed->score = (pts[opp1] - (p - v1)).norm() / l1 + best_cos;
  return true;
}

struct Lattice {
  std::map<Node, int> node_to_point;
  std::vector<Node> point_node;  // per point; (INT_MIN, ·) when unassigned
};

constexpr int kUnassigned = std::numeric_limits<int>::min();

Lattice Grow(const std::vector<Eigen::Vector2d>& pts, const std::vector<double>& radii,
             const PointIndex& index, const Seed& seed, const GridOrderingOptions& opt) {
  Lattice L;
  L.point_node.assign(pts.size(), Node(kUnassigned, 0));
  std::deque<Node> queue;
  auto assign = [&](const Node& n, int i) {
    L.node_to_point[n] = i;
    L.point_node[i] = n;
    queue.push_back(n);
  };
  auto at = [&](const Node& n) {
    auto it = L.node_to_point.find(n);
    return it == L.node_to_point.end() ? -1 : it->second;
  };
  auto try_add = [&](const Node& from, const Node& to, const Eigen::Vector2d& pred) {
    const double step = (pred - pts[at(from)]).norm();
    const int j = index.Nearest(pred, opt.prediction_tolerance * step);
    if (j < 0 || L.point_node[j].first != kUnassigned) return;
    if (!radii.empty()) {
      const double r0 = radii[at(from)], r1 = radii[j];
      if (r1 > opt.max_radius_ratio * r0 || r0 > opt.max_radius_ratio * r1) return;
    }
    assign(to, j);
  };
  assign({0, 0}, seed.center);
  const int dirs[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  // The seed's cross is predicted from the seed steps; everything else from labelled nodes.
  for (const auto& d : dirs) {
    const Eigen::Vector2d pred = pts[seed.center] + d[0] * seed.e1 + d[1] * seed.e2;
    try_add({0, 0}, {d[0], d[1]}, pred);
  }
  while (!queue.empty()) {
    const Node n = queue.front();
    queue.pop_front();
    const Eigen::Vector2d p = pts[at(n)];
    for (const auto& d : dirs) {
      const Node to(n.first + d[0], n.second + d[1]);
      if (at(to) >= 0) continue;
      const int back = at({n.first - d[0], n.second - d[1]});
      if (back >= 0) {
        try_add(n, to, 2 * p - pts[back]);
        continue;
      }
      for (int side : {1, -1}) {  // parallelogram with a labelled neighbouring row/column
        const Node perp(n.first + side * d[1], n.second + side * d[0]);
        const Node diag(to.first + side * d[1], to.second + side * d[0]);
        const int ip = at(perp), id = at(diag);
        if (ip >= 0 && id >= 0) {
          try_add(n, to, p + pts[id] - pts[ip]);
          break;
        }
      }
    }
  }
  return L;
}

using Cell2 = std::pair<int, int>;  // board-pattern coordinates (X, Y)

Cell2 Rotate(const Cell2& c, int k) {
  switch (k & 3) {
    case 0: return c;
    case 1: return {-c.second, c.first};
    case 2: return {-c.first, -c.second};
    default: return {c.second, -c.first};
  }
}

struct Placement {
  int rotation;
  Cell2 shift;
  std::vector<int> index;  // per lattice member (same order as `members`)
};

}  // namespace

std::string ToString(GridOrderingStatus s) {
  switch (s) {
    case GridOrderingStatus::kOk: return "ok";
    case GridOrderingStatus::kPartial: return "partial";
    case GridOrderingStatus::kPartialAmbiguous: return "partial_ambiguous";
    case GridOrderingStatus::kNoLattice: return "no_lattice";
    case GridOrderingStatus::kBoardMismatch: return "board_mismatch";
  }
  return "?";
}

GridOrderingResult OrderCircleGrid(const std::vector<Eigen::Vector2d>& pts,
                                   const std::vector<double>& radii, const BoardSpec& board,
                                   const GridOrderingOptions& opt) {
  GridOrderingResult res;
  res.board_index.assign(pts.size(), -1);
  if (!radii.empty() && radii.size() != pts.size()) {
    throw std::invalid_argument("OrderCircleGrid: radii and centers differ in length");
  }
  if (pts.size() < 5) {
    res.message = "only " + std::to_string(pts.size()) + " circle candidates";
    return res;
  }
  // Bucket size: the median nearest-neighbour distance.
  std::vector<double> nn(pts.size(), std::numeric_limits<double>::infinity());
  for (size_t i = 0; i < pts.size(); ++i)
    for (size_t j = i + 1; j < pts.size(); ++j) {
      const double d = (pts[i] - pts[j]).norm();
      nn[i] = std::min(nn[i], d);
      nn[j] = std::min(nn[j], d);
    }
  std::vector<double> sorted_nn = nn;
  std::nth_element(sorted_nn.begin(), sorted_nn.begin() + sorted_nn.size() / 2, sorted_nn.end());
  const double cell = std::max(1.0, sorted_nn[sorted_nn.size() / 2]);
  PointIndex index(pts, cell);

  std::vector<Seed> seeds;
  for (size_t i = 0; i < pts.size(); ++i) {
    Seed s;
    if (MakeSeed(pts, index, i, &s)) seeds.push_back(s);
  }
  if (seeds.empty()) {
    res.message = "no circle has four lattice neighbours among " + std::to_string(pts.size()) +
                  " candidates";
    return res;
  }
  // Prefer clean crosses near the middle of all seeds (board circles outnumber clutter).
  Eigen::Vector2d mid(0, 0);
  for (const Seed& s : seeds) mid += pts[s.center];
  mid /= seeds.size();
  std::sort(seeds.begin(), seeds.end(), [&](const Seed& a, const Seed& b) {
    const double ka = a.score + (pts[a.center] - mid).norm() / (4 * a.e1.norm() + 1e-9);
    const double kb = b.score + (pts[b.center] - mid).norm() / (4 * b.e1.norm() + 1e-9);
    return ka < kb;
  });

  // Board pattern coordinates and their index.
  const bool asym = board.pattern == BoardPattern::kAsymmetricCircles;
  std::map<Cell2, int> board_cells;
  for (int i = 0; i < board.rows; ++i)
    for (int j = 0; j < board.cols; ++j)
      board_cells[asym ? Cell2(2 * j + i % 2, i) : Cell2(j, i)] = i * board.cols + j;
  auto to_cell = [&](const Node& n) {
    return asym ? Cell2(n.first - n.second, n.first + n.second) : Cell2(n.first, n.second);
  };

  // The board's own proper symmetries, as index permutations (always contains the identity).
  std::vector<std::vector<int>> symmetries;
  for (int k = 0; k < 4; ++k) {
    int minx = INT_MAX, miny = INT_MAX;
    for (const auto& [cell, idx] : board_cells) {
      const Cell2 r = Rotate(cell, k);
      minx = std::min(minx, r.first);
      miny = std::min(miny, r.second);
    }
    std::vector<int> perm(board.NumCircles(), -1);
    bool ok = true;
    for (const auto& [cell, idx] : board_cells) {
      const Cell2 r = Rotate(cell, k);
      auto it = board_cells.find({r.first - minx, r.second - miny});
      if (it == board_cells.end()) { ok = false; break; }
      perm[idx] = it->second;
    }
    if (ok) symmetries.push_back(perm);
  }

  std::vector<bool> used(pts.size(), false);
  GridOrderingResult best_failure;
  best_failure.status = GridOrderingStatus::kNoLattice;
  int tried = 0;
  for (const Seed& seed : seeds) {
    if (used[seed.center]) continue;
    if (tried++ >= opt.max_seeds) break;
    const Lattice L = Grow(pts, radii, index, seed, opt);
    std::vector<int> members;
    std::vector<Cell2> cells;
    for (const auto& [node, i] : L.node_to_point) {
      members.push_back(i);
      cells.push_back(to_cell(node));
      used[i] = true;
    }
    const int n = members.size();
    if (n < 4) continue;

    std::vector<Placement> placements;
    for (int k = 0; k < 4; ++k) {
      std::vector<Cell2> rc(n);
      int minx = INT_MAX, miny = INT_MAX;
      for (int m = 0; m < n; ++m) {
        rc[m] = Rotate(cells[m], k);
        minx = std::min(minx, rc[m].first);
        miny = std::min(miny, rc[m].second);
      }
      const int bx = asym ? 2 * board.cols - 1 : board.cols - 1, by = board.rows - 1;
      for (int tx = -minx; tx <= bx - minx; ++tx) {
        for (int ty = -miny; ty <= by - miny; ++ty) {
          Placement pl{k, {tx, ty}, std::vector<int>(n)};
          bool fits = true;
          for (int m = 0; m < n && fits; ++m) {
            auto it = board_cells.find({rc[m].first + tx, rc[m].second + ty});
            if (it == board_cells.end()) fits = false;
            else pl.index[m] = it->second;
          }
          if (fits) placements.push_back(std::move(pl));
        }
      }
    }
    GridOrderingResult r;
    r.board_index.assign(pts.size(), -1);
    r.lattice_size = n;
    r.placements = placements.size();
    if (placements.empty()) {
      r.status = GridOrderingStatus::kBoardMismatch;
      std::ostringstream os;
      os << "a lattice of " << n << " circles was found that fits the " << board.rows << "x"
         << board.cols << " " << ToString(board.pattern) << " board nowhere"
         << (n > board.NumCircles() ? " (more circles than the board has)" : "");
      r.message = os.str();
      if (n > best_failure.lattice_size) best_failure = r;
      continue;
    }
    // Placements that differ only by a symmetry of the board (a rotation that maps the board onto
    // itself) label the view equally well; anything else means the subset could sit in several
    // places on the board.
    bool certain = true;
    for (const Placement& pl : placements) {
      bool equivalent = false;
      for (const std::vector<int>& g : symmetries) {
        bool same = true;
        for (int m = 0; m < n && same; ++m) same = g[placements[0].index[m]] == pl.index[m];
        if (same) { equivalent = true; break; }
      }
      if (!equivalent) { certain = false; break; }
    }
    if (!certain) {
      r.status = GridOrderingStatus::kPartialAmbiguous;
      std::ostringstream os;
      os << "found " << n << " of " << board.NumCircles() << " circles as a lattice that fits the "
         << "board in " << placements.size() << " places; indices are not certain";
      r.message = os.str();
      if (n > best_failure.lattice_size) best_failure = r;
      continue;
    }
    // Orientation rule: board +x (column direction) closest to image +x. The direction comes from
    // an affine fit of pixels to board coordinates over the labelled points.
    size_t chosen = 0;
    if (placements.size() > 1) {
      double best_angle = 1e9;
      for (size_t q = 0; q < placements.size(); ++q) {
        Eigen::MatrixXd A(n, 3);
        Eigen::MatrixXd B(n, 2);
        for (int m = 0; m < n; ++m) {
          const Eigen::Vector3d xy = board.CircleCenter(placements[q].index[m] / board.cols,
                                                        placements[q].index[m] % board.cols);
          A.row(m) << xy.x(), xy.y(), 1.0;
          B.row(m) = pts[members[m]].transpose();
        }
        const Eigen::MatrixXd X = A.colPivHouseholderQr().solve(B);  // rows: d/dx, d/dy, offset
        const double angle = std::abs(std::atan2(X(0, 1), X(0, 0)));
        if (angle < best_angle - 1e-9) best_angle = angle, chosen = q;
      }
      r.orientation_by_rule = true;
    }
    for (int m = 0; m < n; ++m) r.board_index[members[m]] = placements[chosen].index[m];
    if (n == board.NumCircles()) {
      r.status = GridOrderingStatus::kOk;
    } else {
      r.status = GridOrderingStatus::kPartial;
      r.message = "found " + std::to_string(n) + " of " + std::to_string(board.NumCircles()) +
                  " circles (labels certain)";
    }
    return r;
  }
  if (best_failure.message.empty()) {
    best_failure.message = "no seed grew into a lattice of at least 4 circles (" +
                           std::to_string(pts.size()) + " candidates)";
  }
  return best_failure;
}

}  // namespace circlemetry

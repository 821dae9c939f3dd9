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

#include "circlemetry/core/option_checks.h"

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
    for (size_t i = 0; i < pts.size(); ++i)
      buckets_[Key(Cell(pts[i].x()), Cell(pts[i].y()))].push_back(i);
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
    for (size_t j = 0; j < pts_.size(); ++j)
      if (int(j) != i) idx.push_back(j);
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

// Square lattices (symmetric, asymmetric): a seed is a point whose neighbours contain ±e1 and ±e2
// with e2 roughly perpendicular.
bool MakeSquareSeed(const std::vector<Eigen::Vector2d>& pts, const PointIndex& index, int i,
                    Seed* seed) {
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
  if (index.Nearest(p + 0.5 * (e1 + e2), tol) >= 0 &&
      index.Nearest(p + 0.5 * (e1 - e2), tol) >= 0) {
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

// Triangular lattice (hexagonal boards): a seed is a point whose six nearest neighbours are three
// opposite pairs. e1 and e2 are two angularly consecutive directions, 60° apart on the board; the
// third direction (e2 − e1) must be there too. Up to ~50° of tilt the six nearest points are the
// lattice neighbours (the second ring is √3 times further away on the board).
bool MakeTriangularSeed(const std::vector<Eigen::Vector2d>& pts, const PointIndex& index, int i,
                        Seed* seed) {
  const std::vector<int> nb = index.Neighbours(i, 6);
  if (nb.size() < 6) return false;
  const Eigen::Vector2d p = pts[i];
  std::vector<Eigen::Vector2d> v;
  for (int j : nb) v.push_back(pts[j] - p);
  std::sort(v.begin(), v.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return std::atan2(a.y(), a.x()) < std::atan2(b.y(), b.x());
  });
  double mismatch = 0;  // of the opposite pairs and the third direction, relative to the step
  for (int k = 0; k < 3; ++k) {
    const double l = 0.5 * (v[k].norm() + v[k + 3].norm());
    const double m = (v[k] + v[k + 3]).norm() / l;
    if (m > 0.3) return false;
    mismatch += m;
  }
  const Eigen::Vector2d e1 = 0.5 * (v[0] - v[3]), e2 = 0.5 * (v[1] - v[4]);
  if (Cross(e1, e2) <= 0) return false;
  const double m3 = (v[2] - (e2 - e1)).norm() / v[2].norm();
  if (m3 > 0.3) return false;
  seed->center = i;
  seed->e1 = e1;
  seed->e2 = e2;
  seed->score = mismatch + m3;
  return true;
}

struct Lattice {
  std::map<Node, int> node_to_point;
  std::vector<Node> point_node;  // per point; (INT_MIN, ·) when unassigned
};

constexpr int kUnassigned = std::numeric_limits<int>::min();

// Grows the lattice from the seed along the node steps `dirs` (opposite pairs: the cross
// (±1, 0), (0, ±1) of a square lattice, plus ±(1, −1) = ±(e1 − e2) on the triangular one).
Lattice Grow(const std::vector<Eigen::Vector2d>& pts, const std::vector<double>& radii,
             const PointIndex& index, const Seed& seed, const std::vector<Node>& dirs,
             const GridOrderingOptions& opt) {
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
  // The seed's star is predicted from the seed steps; everything else from labelled nodes.
  for (const Node& d : dirs) {
    const Eigen::Vector2d pred = pts[seed.center] + d.first * seed.e1 + d.second * seed.e2;
    try_add({0, 0}, d, pred);
  }
  while (!queue.empty()) {
    const Node n = queue.front();
    queue.pop_front();
    const Eigen::Vector2d p = pts[at(n)];
    for (const Node& d : dirs) {
      const Node to(n.first + d.first, n.second + d.second);
      if (at(to) >= 0) continue;
      const int back = at({n.first - d.first, n.second - d.second});
      if (back >= 0) {
        try_add(n, to, 2 * p - pts[back]);
        continue;
      }
      for (const Node& f : dirs) {  // parallelogram with a labelled neighbouring row/column
        if (f == d || f == Node(-d.first, -d.second)) continue;
        const int ip = at({n.first + f.first, n.second + f.second});
        const int id = at({to.first + f.first, to.second + f.second});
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

Cell2 RotateQuarter(const Cell2& c) { return {-c.second, c.first}; }
// 60° on the triangular lattice {x + y even} with cells (x·s/2, y·s·√3/2): exact in integers.
Cell2 RotateSixth(const Cell2& c) {
  return {(c.first - 3 * c.second) / 2, (c.first + c.second) / 2};
}

// How one board pattern's circles sit on an integer lattice of cells, and what that lattice looks
// like in the image: the rule that finds a seed (a point with its lattice steps e1, e2), how a
// grown node (a, b) = centre + a·e1 + b·e2 maps to a cell, and the lattice's proper rotations.
struct LatticeGeometry {
  bool (*make_seed)(const std::vector<Eigen::Vector2d>&, const PointIndex&, int, Seed*);
  bool diagonal_nodes;  // node (a, b) → cell (a − b, a + b), else (a, b)
  int num_rotations;    // 4 (square lattice) or 6 (triangular)
  Cell2 (*rotate_step)(const Cell2&);
  std::vector<Node> node_steps;      // growth directions between lattice neighbours
  int max_x;                         // largest board cell x (placement shifts span 0 … max_x)
  std::map<Cell2, int> board_cells;  // cell → board index

  Cell2 ToCell(const Node& n) const {
    return diagonal_nodes ? Cell2(n.first - n.second, n.first + n.second)
                          : Cell2(n.first, n.second);
  }
  Cell2 Rotate(Cell2 c, int k) const {
    for (int r = 0; r < k; ++r) c = rotate_step(c);
    return c;
  }
};

LatticeGeometry GeometryOf(const BoardSpec& board) {
  LatticeGeometry g;
  // Symmetric: cells (j, i), steps along rows and columns. Asymmetric: cells (2j + i mod 2, i), a
  // square lattice turned by 45° whose steps are the diagonal neighbours. Hexagonal: cells
  // (2j + row offset, i), the same kind of integer lattice {x + y ≡ const mod 2} with another
  // metric, a triangular lattice whose steps are neighbours 60° apart.
  const bool staggered = board.pattern != BoardPattern::kSymmetricCircles;
  const bool triangular = board.pattern == BoardPattern::kHexagonalCircles;
  g.make_seed = triangular ? MakeTriangularSeed : MakeSquareSeed;
  g.diagonal_nodes = staggered;
  g.num_rotations = triangular ? 6 : 4;
  g.rotate_step = triangular ? RotateSixth : RotateQuarter;
  g.node_steps = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
  if (triangular) g.node_steps.insert(g.node_steps.end(), {{1, -1}, {-1, 1}});
  // Cell x from the board's own geometry, so the cells follow the pattern's row offsets. Staggered
  // cells are moved onto x + y even (a hexagonal board with an even number of rows has its top row
  // offset): that is the lattice the grown nodes map to, and the 60° rotation is exact on it.
  const double unit_x = triangular ? 0.5 * board.spacing_mm : board.spacing_mm;
  const int shift = staggered && std::lround(board.CircleCenter(0, 0).x() / unit_x) % 2 ? 1 : 0;
  g.max_x = 0;
  for (int i = 0; i < board.rows; ++i) {
    for (int j = 0; j < board.cols; ++j) {
      const int x = int(std::lround(board.CircleCenter(i, j).x() / unit_x)) + shift;
      g.board_cells[{x, i}] = i * board.cols + j;
      g.max_x = std::max(g.max_x, x);
    }
  }
  return g;
}

struct Placement {
  int rotation;
  Cell2 shift;
  std::vector<int> index;  // per lattice member (same order as `members`)
};

}  // namespace

std::string ToString(GridOrderingStatus s) { return EnumName(s); }

GridOrderingResult OrderCircleGrid(const std::vector<Eigen::Vector2d>& pts,
                                   const std::vector<double>& radii, const BoardSpec& board,
                                   const GridOrderingOptions& opt) {
  opt.Validate();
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

  const LatticeGeometry geometry = GeometryOf(board);
  const std::map<Cell2, int>& board_cells = geometry.board_cells;
  std::vector<Seed> seeds;
  for (size_t i = 0; i < pts.size(); ++i) {
    Seed s;
    if (geometry.make_seed(pts, index, i, &s)) seeds.push_back(s);
  }
  if (seeds.empty()) {
    res.message = std::string("no circle has ") + (geometry.num_rotations == 6 ? "six" : "four") +
                  " lattice neighbours among " + std::to_string(pts.size()) + " candidates";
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

  // The board's own proper symmetries, as index permutations (always contains the identity): the
  // rotations that map the board's cells onto themselves once their corners are aligned.
  int board_minx = INT_MAX, board_miny = INT_MAX;
  for (const auto& [cell, idx] : board_cells) {
    board_minx = std::min(board_minx, cell.first);
    board_miny = std::min(board_miny, cell.second);
  }
  std::vector<std::vector<int>> symmetries;
  for (int k = 0; k < geometry.num_rotations; ++k) {
    int minx = INT_MAX, miny = INT_MAX;
    for (const auto& [cell, idx] : board_cells) {
      const Cell2 r = geometry.Rotate(cell, k);
      minx = std::min(minx, r.first);
      miny = std::min(miny, r.second);
    }
    std::vector<int> perm(board.NumCircles(), -1);
    bool ok = true;
    for (const auto& [cell, idx] : board_cells) {
      const Cell2 r = geometry.Rotate(cell, k);
      auto it = board_cells.find({r.first - minx + board_minx, r.second - miny + board_miny});
      if (it == board_cells.end()) {
        ok = false;
        break;
      }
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
    const Lattice L = Grow(pts, radii, index, seed, geometry.node_steps, opt);
    std::vector<int> members;
    std::vector<Cell2> cells;
    for (const auto& [node, i] : L.node_to_point) {
      members.push_back(i);
      cells.push_back(geometry.ToCell(node));
      used[i] = true;
    }
    const int n = members.size();
    if (n < 4) continue;

    std::vector<Placement> placements;
    for (int k = 0; k < geometry.num_rotations; ++k) {
      std::vector<Cell2> rc(n);
      int minx = INT_MAX, miny = INT_MAX;
      for (int m = 0; m < n; ++m) {
        rc[m] = geometry.Rotate(cells[m], k);
        minx = std::min(minx, rc[m].first);
        miny = std::min(miny, rc[m].second);
      }
      const int bx = geometry.max_x, by = board.rows - 1;
      for (int tx = -minx; tx <= bx - minx; ++tx) {
        for (int ty = -miny; ty <= by - miny; ++ty) {
          Placement pl{k, {tx, ty}, std::vector<int>(n)};
          bool fits = true;
          for (int m = 0; m < n && fits; ++m) {
            auto it = board_cells.find({rc[m].first + tx, rc[m].second + ty});
            if (it == board_cells.end())
              fits = false;
            else
              pl.index[m] = it->second;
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
        if (same) {
          equivalent = true;
          break;
        }
      }
      if (!equivalent) {
        certain = false;
        break;
      }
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

void GridOrderingOptions::Validate() const {
  const OptionChecks check("grid ordering options");
  check.Within(prediction_tolerance, 1e-3, 1.0, "prediction_tolerance");
  check.Within(max_radius_ratio, 1.0, 100.0, "max_radius_ratio");
  check.AtLeast(max_seeds, 1, "max_seeds");
}

}  // namespace circlemetry

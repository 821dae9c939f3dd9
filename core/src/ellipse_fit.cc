// Ellipse fitting in the ξ/θ framework of Kanatani et al. (docs/algorithms.md#ellipse-fitting).
//
// Every fitter works in normalised coordinates x_n = (x − centroid)/s, s = RMS distance to the
// centroid, with f0 = 1 there (equivalently: origin at the centroid and f0 = s in pixels). V0, the
// e-vector terms and M₅⁻ are all evaluated in those coordinates, and θ is mapped back to pixels at
// the end.
//
// The non-iterative fitters never touch the points after one pass: every matrix they need (M, the
// Taubin N, the HyperLS N including its M₅⁻ terms, the Halíř–Flusser scatter blocks) is a fixed
// linear combination of the raw moments E[xⁱ yʲ], i + j ≤ 6, of the normalised points. That makes
// HyperLS on millions of edge points one cheap streaming pass with 28 accumulators and no per-point
// allocation.
#include "circlemetry/core/ellipse_fit.h"

#include <Eigen/Dense>
#include <array>
#include <cmath>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// Relative eigenvalue thresholds of the (normalised) moment matrix M.
constexpr double kExactDataRelTol = 1e-13;  // λ_min below this: the data lie on a conic
constexpr double kRankRelTol = 1e-12;       // second-smallest below this: no unique conic

// ---------------------------------------------------------------------------------------------
// Polynomials in (x, y) with at most two terms: enough for every entry of ξ and V0.
struct Term {
  double coef;
  int i, j;  // x^i y^j
};
struct Poly {
  int n = 0;
  Term t[2] = {{0, 0, 0}, {0, 0, 0}};
};
constexpr Poly P0() { return Poly{}; }
constexpr Poly P1(double c, int i, int j) { return Poly{1, {{c, i, j}, {0, 0, 0}}}; }
constexpr Poly P2(double c1, int i1, int j1, double c2, int i2, int j2) {
  return Poly{2, {{c1, i1, j1}, {c2, i2, j2}}};
}

// ξ = (x², 2xy, y², 2x, 2y, 1) with f0 = 1.
constexpr Term kXi[6] = {{1, 2, 0}, {2, 1, 1}, {1, 0, 2}, {2, 1, 0}, {2, 0, 1}, {1, 0, 0}};
// e = E[Δ₂ξ]/σ².
const Vec6 kE = (Vec6() << 1, 0, 1, 0, 0, 0).finished();

// V0[ξ] with f0 = 1 (docs/algorithms.md#conic-vector-and-normalisation).
struct V0Table {
  Poly p[6][6];
  V0Table() {
    auto set = [&](int r, int c, Poly q) { p[r][c] = p[c][r] = q; };
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) p[r][c] = P0();
    set(0, 0, P1(4, 2, 0));
    set(0, 1, P1(4, 1, 1));
    set(0, 3, P1(4, 1, 0));
    set(1, 1, P2(4, 2, 0, 4, 0, 2));
    set(1, 2, P1(4, 1, 1));
    set(1, 3, P1(4, 0, 1));
    set(1, 4, P1(4, 1, 0));
    set(2, 2, P1(4, 0, 2));
    set(2, 4, P1(4, 0, 1));
    set(3, 3, P1(4, 0, 0));
    set(4, 4, P1(4, 0, 0));
  }
};
const V0Table& V0Poly() {
  static const V0Table table;
  return table;
}

// Raw moments E[xⁱ yʲ] for i + j ≤ 6.
struct Moments {
  double m[7][7] = {};
  double operator()(int i, int j) const { return m[i][j]; }
};

// E[term · poly]
double Expect(const Moments& mo, const Term& a, const Poly& p) {
  double s = 0.0;
  for (int k = 0; k < p.n; ++k) s += p.t[k].coef * mo(a.i + p.t[k].i, a.j + p.t[k].j);
  return a.coef * s;
}
// E[term · term · poly]
double Expect(const Moments& mo, const Term& a, const Term& b, const Poly& p) {
  return Expect(mo, Term{a.coef * b.coef, a.i + b.i, a.j + b.j}, p);
}

// V0[ξ] at a point (f0 = 1), dense; for the per-point (weighted) code paths.
Mat6 V0At(double x, double y) {
  Mat6 V = Mat6::Zero();
  V(0, 0) = x * x;
  V(0, 1) = V(1, 0) = x * y;
  V(0, 3) = V(3, 0) = x;
  V(1, 1) = x * x + y * y;
  V(1, 2) = V(2, 1) = x * y;
  V(1, 3) = V(3, 1) = y;
  V(1, 4) = V(4, 1) = x;
  V(2, 2) = y * y;
  V(2, 4) = V(4, 2) = y;
  V(3, 3) = 1.0;
  V(4, 4) = 1.0;
  return 4.0 * V;
}
Vec6 XiAt(double x, double y) {
  return (Vec6() << x * x, 2 * x * y, y * y, 2 * x, 2 * y, 1.0).finished();
}

// ---------------------------------------------------------------------------------------------
struct Normalization {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  double scale = 1.0;  // x_n = (x − centroid) / scale
};

// The rank-5 truncated pseudo-inverse from an eigendecomposition (ascending eigenvalues).
Mat6 PseudoInverse5(const Eigen::SelfAdjointEigenSolver<Mat6>& eig) {
  Mat6 P = Mat6::Zero();
  for (int k = 1; k < 6; ++k) {
    const Vec6 u = eig.eigenvectors().col(k);
    P += u * u.transpose() / eig.eigenvalues()(k);
  }
  return P;
}

// Solves M θ = λ N θ for the smallest |λ| as N θ = μ M θ with the largest |μ|
// (docs/algorithms.md#solving-the-eigenproblem), using the eigendecomposition of the positive
// definite M: θ = U Λ^{-1/2} φ with φ the top eigenvector of Λ^{-1/2} Uᵀ N U Λ^{-1/2}.
Vec6 SolveGeneralized(const Eigen::SelfAdjointEigenSolver<Mat6>& eigM, const Mat6& N) {
  const Mat6& U = eigM.eigenvectors();
  const Vec6 inv_sqrt = eigM.eigenvalues().cwiseSqrt().cwiseInverse();
  Mat6 A = inv_sqrt.asDiagonal() * (U.transpose() * N * U) * inv_sqrt.asDiagonal();
  A = 0.5 * (A + A.transpose());
  Eigen::SelfAdjointEigenSolver<Mat6> eigA(A);
  const int k = std::abs(eigA.eigenvalues()(5)) >= std::abs(eigA.eigenvalues()(0)) ? 5 : 0;
  Vec6 theta = U * (inv_sqrt.asDiagonal() * eigA.eigenvectors().col(k));
  return theta.normalized();
}

bool IsExact(const Eigen::SelfAdjointEigenSolver<Mat6>& eigM) {
  return eigM.eigenvalues()(0) <= kExactDataRelTol * eigM.eigenvalues()(5);
}

Mat6 MomentMatrix(const Moments& mo) {
  Mat6 M;
  for (int r = 0; r < 6; ++r)
    for (int c = r; c < 6; ++c)
      M(r, c) = M(c, r) = Expect(mo, kXi[r], Poly{1, {{kXi[c].coef, kXi[c].i, kXi[c].j}, {}}});
  return M;
}

Mat6 TaubinN(const Moments& mo) {
  const V0Table& V0 = V0Poly();
  Mat6 N;
  for (int r = 0; r < 6; ++r)
    for (int c = r; c < 6; ++c) N(r, c) = N(c, r) = Expect(mo, Term{1, 0, 0}, V0.p[r][c]);
  return N;
}

// N_H (docs/algorithms.md#hyperls) from moments; P = M₅⁻, n = number of points.
Mat6 HyperN(const Moments& mo, const Mat6& P, double n) {
  const V0Table& V0 = V0Poly();
  Vec6 mean_xi;
  for (int k = 0; k < 6; ++k) mean_xi(k) = kXi[k].coef * mo(kXi[k].i, kXi[k].j);
  Mat6 N1 = TaubinN(mo) + mean_xi * kE.transpose() + kE * mean_xi.transpose();
  // E[(ξ, P ξ) V0] and T = E[V0 P ξ ξᵀ].
  Mat6 A, T;
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) {
      if (c >= r) {
        double s = 0.0;
        for (int p = 0; p < 6; ++p)
          for (int q = 0; q < 6; ++q)
            if (P(p, q) != 0.0) s += P(p, q) * Expect(mo, kXi[p], kXi[q], V0.p[r][c]);
        A(r, c) = A(c, r) = s;
      }
      double t = 0.0;
      for (int m = 0; m < 6; ++m) {
        if (V0.p[r][m].n == 0) continue;
        for (int p = 0; p < 6; ++p) t += P(m, p) * Expect(mo, kXi[p], kXi[c], V0.p[r][m]);
      }
      T(r, c) = t;
    }
  }
  return N1 - (A + T + T.transpose()) / n;
}

// Column of xᵃ yᵇ (a + b ≤ 4) in HyperNFast's table Q: by degree, then by b.
constexpr int MonomialColumn(int a, int b) { return (a + b) * (a + b + 1) / 2 + b; }
constexpr int kQuarticMonomials = 15;

// HyperN's matrix, summed in fewer operations for HyperLsCenter (the same terms in another order,
// so equal to rounding). Its two sums over P, E[(ξ, P ξ) V0] and T = E[V0 P ξ ξᵀ], both go through
// Q(m, xᵃyᵇ) = E[(P ξ)_m xᵃ yᵇ] for the 15 monomials of degree ≤ 4: one 6×6 by 6×15 matrix
// product in place of a gather of moments per term. With ξ_q = c_q x^i_q y^j_q:
//   E[(ξ, P ξ) xⁱ yʲ] = Σ_q c_q Q(q, x^(i + i_q) y^(j + j_q)) for V0's monomials (i + j ≤ 2),
//   T(r, c) = c_c Σ_m Σ_k v_k Q(m, x^(i_c + i_k) y^(j_c + j_k)) over the terms v_k xⁱᵏ yʲᵏ of
//   V0_rm.
Mat6 HyperNFast(const Moments& mo, const Mat6& P, double n) {
  const V0Table& V0 = V0Poly();
  Vec6 mean_xi;
  for (int k = 0; k < 6; ++k) mean_xi(k) = kXi[k].coef * mo(kXi[k].i, kXi[k].j);
  const Mat6 N1 = TaubinN(mo) + mean_xi * kE.transpose() + kE * mean_xi.transpose();
  Eigen::Matrix<double, 6, kQuarticMonomials> X;  // X(p, xᵃyᵇ) = E[ξ_p xᵃ yᵇ]
  for (int p = 0; p < 6; ++p) {
    for (int d = 0; d <= 4; ++d) {
      for (int b = 0; b <= d; ++b) {
        X(p, MonomialColumn(d - b, b)) = kXi[p].coef * mo(kXi[p].i + d - b, kXi[p].j + b);
      }
    }
  }
  const Eigen::Matrix<double, 6, kQuarticMonomials> Q = P * X;
  auto q = [&](int m, const Term& a, const Term& b) {
    return Q(m, MonomialColumn(a.i + b.i, a.j + b.j));
  };
  double S[3][3] = {};
  for (int i = 0; i <= 2; ++i) {
    for (int j = 0; i + j <= 2; ++j) {
      for (int p = 0; p < 6; ++p) S[i][j] += kXi[p].coef * q(p, kXi[p], Term{1, i, j});
    }
  }
  Mat6 A, T;
  for (int r = 0; r < 6; ++r) {
    for (int c = r; c < 6; ++c) {
      const Poly& v = V0.p[r][c];
      double a = 0.0;
      for (int k = 0; k < v.n; ++k) a += v.t[k].coef * S[v.t[k].i][v.t[k].j];
      A(r, c) = A(c, r) = a;
    }
  }
  for (int r = 0; r < 6; ++r) {
    for (int c = 0; c < 6; ++c) {
      double t = 0.0;
      for (int m = 0; m < 6; ++m) {
        const Poly& v = V0.p[r][m];
        for (int k = 0; k < v.n; ++k) t += v.t[k].coef * q(m, kXi[c], v.t[k]);
      }
      T(r, c) = kXi[c].coef * t;
    }
  }
  return N1 - (A + T + T.transpose()) / n;
}

// Eigen's Cholesky factorisation of a 6×6 matrix; ok() only when it is positive definite.
class Cholesky6 {
 public:
  explicit Cholesky6(const Mat6& B) : llt_(B) {
    ok_ = llt_.info() == Eigen::Success && llt_.matrixLLT().diagonal().allFinite() &&
          (llt_.matrixLLT().diagonal().array() > 0.0).all();
  }
  bool ok() const { return ok_; }
  Vec6 Solve(const Vec6& b) const { return llt_.solve(b); }
  Mat6 Inverse() const { return llt_.solve(Mat6::Identity()); }

 private:
  Eigen::LLT<Mat6> llt_;
  bool ok_ = false;
};

// FitEllipse's HyperLS θ (up to sign) for points close to a conic, without an eigensolver: the
// two 6×6 eigendecompositions were most of the cost of HyperLsCenter's callers. What HyperLS needs
// of M is its smallest eigenpair (λ₀, u₀), M₅⁻ and M⁻¹: u₀ by inverse iteration on M + εI (the
// shift keeps the eigenvectors and makes the factorisation safe for exact data; it converges at
// the rate (λ₀ + ε)/(λ₁ + ε), tiny for such points), then from one Cholesky factorisation of
// B = M + tr(M) u₀u₀ᵀ (well conditioned: u₀'s eigenvalue moved to λ₀ + tr M)
//   M₅⁻ = B⁻¹ − u₀u₀ᵀ/(λ₀ + tr M),   M⁻¹ = M₅⁻ + u₀u₀ᵀ/λ₀,
// and θ, the eigenvector of M⁻¹N_H of largest |μ| (SolveGeneralized's), by power iteration from
// u₀ (the LS solution), which converges in a few steps when 1/λ_min dwarfs the other μ.
// FitEllipse's decisions on M are taken from bounds where they are clear (exact data: λ₀ against
// max ‖M eᵢ‖²/Mᵢᵢ ≤ λ₅ ≤ ‖M‖_F; rank 5: λ₁ ≥ 1/‖B⁻¹‖_F against λ₅ ≤ tr M), else from M's
// eigenvalues (exact data) or not at all (rank): false then, or if an iteration does not converge
// (call FitEllipse).
bool HyperLsThetaNearConic(const Moments& mo, double n, Vec6* theta) {
  const Mat6 M = MomentMatrix(mo);
  const double tr = M.trace();
  if (!(tr > 0.0) || !M.allFinite()) return false;
  const Cholesky6 shifted(M + (1e-14 * tr) * Mat6::Identity());
  if (!shifted.ok()) return false;
  // Start at the unit circle x² + y² − 1 of the normalised points (RMS distance 1).
  Vec6 u = (Vec6() << 1, 0, 1, 0, 0, -1).finished().normalized();
  bool converged = false;
  for (int it = 0; it < 32 && !converged; ++it) {
    Vec6 next = shifted.Solve(u);
    const double norm = next.norm();
    if (!(norm > 0.0) || !std::isfinite(norm)) return false;
    next /= norm;
    if (next.dot(u) < 0.0) next = -next;
    converged = (next - u).lpNorm<Eigen::Infinity>() <= 1e-15;
    u = next;
  }
  if (!converged) return false;
  const double lambda0 = u.dot(M * u);
  // FitEllipse's IsExact, λ₀ ≤ 1e-13 λ₅ (data on a conic to rounding: the LS null vector). Samples
  // of a smooth curve often sit near that threshold, so between the bounds the decision is
  // FitEllipse's own: the same eigenvalues of the same M (no eigenvectors: several times cheaper).
  // λ₅ ≤ ‖M‖_F, and λ₅ ≥ ‖M eᵢ‖² / Mᵢᵢ (a Rayleigh quotient of M² over M) for every i.
  double lambda5_lo = 0.0;
  for (int i = 0; i < 6; ++i) lambda5_lo = std::max(lambda5_lo, M.col(i).squaredNorm() / M(i, i));
  const double lambda5_hi = M.norm();
  bool exact = lambda0 < 0.9e-13 * lambda5_lo;
  if (!exact && !(lambda0 > 1.1e-13 * lambda5_hi)) {
    const Eigen::SelfAdjointEigenSolver<Mat6> eig(M, Eigen::EigenvaluesOnly);
    if (eig.info() != Eigen::Success) return false;
    exact = IsExact(eig);
  }
  const Cholesky6 deflated(M + tr * u * u.transpose());
  if (!deflated.ok()) return false;
  const Mat6 Binv = deflated.Inverse();
  // FitEllipse's rank check λ₁ > 1e-12 λ₅, with λ₁ ≥ 1/‖B⁻¹‖_F and λ₅ ≤ tr M.
  if (!(Binv.norm() * 1e-11 * tr < 1.0)) return false;
  if (exact) {
    *theta = u;
    return true;
  }
  Mat6 P = Binv - u * u.transpose() / (lambda0 + tr);
  P = 0.5 * (P + P.transpose());
  const Mat6 Minv = P + u * u.transpose() / lambda0;
  const Mat6 MinvN = Minv * HyperNFast(mo, P, n);
  Vec6 th = u;
  for (int it = 0; it < 64; ++it) {
    Vec6 next = MinvN * th;
    const double norm = next.norm();
    if (!(norm > 0.0) || !std::isfinite(norm)) return false;
    next /= norm;
    if (next.dot(th) < 0.0) next = -next;  // a negative dominant μ flips the sign every step
    const double step = (next - th).lpNorm<Eigen::Infinity>();
    th = next;
    if (step <= 1e-15) {
      *theta = th;
      return true;
    }
  }
  return false;
}

// Fitzgibbon's direct fit in Halíř & Flusser's stable form; returns θ in the (A, B, C, D, E, F)
// convention of ξ (f0 = 1). false when no eigenvector satisfies the ellipse constraint.
bool FitzgibbonTheta(const Moments& mo, Vec6* theta) {
  const int quad[3][2] = {{2, 0}, {1, 1}, {0, 2}};
  const int lin[3][2] = {{1, 0}, {0, 1}, {0, 0}};
  Eigen::Matrix3d S1, S2, S3;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      S1(r, c) = mo(quad[r][0] + quad[c][0], quad[r][1] + quad[c][1]);
      S2(r, c) = mo(quad[r][0] + lin[c][0], quad[r][1] + lin[c][1]);
      S3(r, c) = mo(lin[r][0] + lin[c][0], lin[r][1] + lin[c][1]);
    }
  }
  const Eigen::Matrix3d T = -S3.ldlt().solve(S2.transpose());
  const Eigen::Matrix3d Mr = S1 + S2 * T;
  // C1⁻¹ Mr with C1 = [[0,0,2],[0,−1,0],[2,0,0]].
  Eigen::Matrix3d R;
  R.row(0) = Mr.row(2) / 2.0;
  R.row(1) = -Mr.row(1);
  R.row(2) = Mr.row(0) / 2.0;
  Eigen::EigenSolver<Eigen::Matrix3d> es(R);
  int best = -1;
  double best_abs_eval = 0.0;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(es.eigenvalues()(k).imag()) > 1e-12 * (1.0 + std::abs(es.eigenvalues()(k))))
      continue;
    const Eigen::Vector3d a1 = es.eigenvectors().col(k).real().normalized();
    const double cond = 4.0 * a1(0) * a1(2) - a1(1) * a1(1);
    if (!(cond > 0.0)) continue;
    const double ev = std::abs(es.eigenvalues()(k).real());
    if (best < 0 || ev < best_abs_eval) {
      best = k;
      best_abs_eval = ev;
    }
  }
  if (best < 0) return false;
  const Eigen::Vector3d a1 = es.eigenvectors().col(best).real();
  const Eigen::Vector3d a2 = T * a1;
  // a x² + b xy + c y² + d x + e y + f  →  A = a, 2B = b, C = c, 2D = d, 2E = e, F = f.
  *theta << a1(0), a1(1) / 2, a1(2), a2(0) / 2, a2(1) / 2, a2(2);
  theta->normalize();
  return true;
}

// θ in normalised coordinates → pixel conic, ‖Q‖_F = 1, interior negative.
Conic ThetaToPixelConic(const Vec6& th, const Normalization& nz) {
  Conic Qn;
  Qn << th(0), th(1), th(3), th(1), th(2), th(4), th(3), th(4), th(5);
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity() / nz.scale;
  T(2, 2) = 1.0;
  T(0, 2) = -nz.centroid.x() / nz.scale;
  T(1, 2) = -nz.centroid.y() / nz.scale;
  return NormalizeConic(T.transpose() * Qn * T);
}

std::string Fmt(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

// Validates the points and computes the normalisation; sets status/message on failure.
bool ValidateAndNormalize(const Eigen::Vector2d* pts, size_t n, double f0, EllipseFitResult* res,
                          Normalization* nz) {
  res->num_points = static_cast<int>(n);
  if (n < 5) {
    res->status = EllipseFitStatus::kTooFewPoints;
    res->message = "ellipse fit needs at least 5 points, got " + std::to_string(n);
    return false;
  }
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  // Up to 5 distinct representatives: enough to know whether 5 distinct points exist.
  std::array<Eigen::Vector2d, 5> distinct;
  int num_distinct = 0;
  for (size_t k = 0; k < n; ++k) {
    const Eigen::Vector2d& p = pts[k];
    if (!std::isfinite(p.x()) || !std::isfinite(p.y())) {
      res->status = EllipseFitStatus::kNonFinite;
      res->message =
          "point " + std::to_string(k) + " is not finite (" + Fmt(p.x()) + ", " + Fmt(p.y()) + ")";
      return false;
    }
    sum += p;
    if (num_distinct < 5) {
      bool seen = false;
      for (int d = 0; d < num_distinct && !seen; ++d) seen = (distinct[d] == p);
      if (!seen) distinct[num_distinct++] = p;
    }
  }
  if (num_distinct < 5) {
    res->status = EllipseFitStatus::kDegenerate;
    res->message = "only " + std::to_string(num_distinct) + " distinct points among " +
                   std::to_string(n) + " (an ellipse needs 5)";
    return false;
  }
  nz->centroid = sum / static_cast<double>(n);
  const Eigen::Vector2d centroid = nz->centroid;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (size_t k = 0; k < n; ++k) {
    const Eigen::Vector2d d = pts[k] - centroid;
    scatter += d * d.transpose();
  }
  scatter /= static_cast<double>(n);
  const double tr = scatter.trace();
  nz->scale = std::sqrt(tr);
  const Eigen::Vector2d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(scatter).eigenvalues();
  if (!(tr > 0.0) || ev(0) <= 1e-20 * tr) {
    res->status = EllipseFitStatus::kDegenerate;
    res->message = "all " + std::to_string(n) + " points lie on a line";
    return false;
  }
  if (f0 > 0.0) {  // Kanatani's convention: the caller's origin, scale f0
    nz->centroid.setZero();
    nz->scale = f0;
  }
  return true;
}

Moments AccumulateMoments(const Eigen::Vector2d* pts, size_t count, const Normalization& nz) {
  // Accumulate centred (unscaled) moments, then scale: one pass, no allocation.
  double acc[7][7] = {};
  for (size_t k = 0; k < count; ++k) {
    const Eigen::Vector2d& p = pts[k];
    const double x = p.x() - nz.centroid.x(), y = p.y() - nz.centroid.y();
    double xp[7], yp[7];
    xp[0] = yp[0] = 1.0;
#pragma GCC unroll 7
    for (int k = 1; k < 7; ++k) {
      xp[k] = xp[k - 1] * x;
      yp[k] = yp[k - 1] * y;
    }
    // Unrolled (28 products into registers): the fit of a few points is mostly this loop.
#pragma GCC unroll 7
    for (int i = 0; i <= 6; ++i)
#pragma GCC unroll 7
      for (int j = 0; j <= 6 - i; ++j) acc[i][j] += xp[i] * yp[j];
  }
  Moments mo;
  const double n = static_cast<double>(count);
  double inv_s[7];
  inv_s[0] = 1.0;
  for (int k = 1; k < 7; ++k) inv_s[k] = inv_s[k - 1] / nz.scale;
  for (int i = 0; i <= 6; ++i)
    for (int j = 0; i + j <= 6; ++j) mo.m[i][j] = acc[i][j] / n * inv_s[i + j];
  return mo;
}

// Hyper-renormalisation (docs/algorithms.md#other-fitters): HyperLS with weights W (first sum)
// and W² (second), W ← 1/(θ,V0θ).
EllipseFitStatus HyperRenorm(const std::vector<Eigen::Vector2d>& pn, const EllipseFitOptions& opt,
                             Vec6* theta, std::string* message) {
  const size_t n = pn.size();
  std::vector<double> W(n, 1.0);
  Vec6 prev = Vec6::Zero();
  bool converged = false;
  int it = 0;
  double last_step = 0.0;
  while (!converged && it < opt.max_iterations) {
    ++it;
    Mat6 M = Mat6::Zero();
    for (size_t k = 0; k < n; ++k) {
      const Vec6 xi = XiAt(pn[k].x(), pn[k].y());
      M.selfadjointView<Eigen::Lower>().rankUpdate(xi, W[k]);
    }
    M = M.selfadjointView<Eigen::Lower>();
    M /= static_cast<double>(n);
    const Eigen::SelfAdjointEigenSolver<Mat6> eig(M);
    Vec6 th;
    if (IsExact(eig)) {
      th = eig.eigenvectors().col(0);
      converged = true;
    } else {
      const Mat6 P = PseudoInverse5(eig);
      Mat6 N1 = Mat6::Zero(), N2 = Mat6::Zero();
      for (size_t k = 0; k < n; ++k) {
        const double x = pn[k].x(), y = pn[k].y();
        const Vec6 xi = XiAt(x, y);
        const Mat6 V = V0At(x, y);
        N1 += W[k] * (V + xi * kE.transpose() + kE * xi.transpose());
        const Vec6 Pxi = P * xi;
        const Mat6 T = V * Pxi * xi.transpose();
        N2 += W[k] * W[k] * (xi.dot(Pxi) * V + T + T.transpose());
      }
      const double dn = static_cast<double>(n);
      th = SolveGeneralized(eig, N1 / dn - N2 / (dn * dn));
    }
    if (th.dot(prev) < 0.0) th = -th;
    last_step = (th - prev).norm();
    if (it > 1 && last_step < opt.convergence_tol) converged = true;
    prev = th;
    for (size_t k = 0; k < n; ++k) {
      const double g = th.dot(V0At(pn[k].x(), pn[k].y()) * th);
      W[k] = g > 0.0 ? 1.0 / g : 0.0;
    }
  }
  *theta = prev;
  if (!converged) {
    *message = "hyper-renormalisation did not converge in " + std::to_string(opt.max_iterations) +
               " iterations (last step " + Fmt(last_step) + ")";
    return EllipseFitStatus::kNotConverged;
  }
  return EllipseFitStatus::kOk;
}

}  // namespace

std::string ToString(EllipseFitMethod m) { return EnumName(m); }

EllipseFitMethod EllipseFitMethodFromString(const std::string& s) {
  return EnumFromName<EllipseFitMethod>(s);
}

std::string ToString(EllipseFitStatus s) { return EnumName(s); }

double SampsonDistance(const Conic& Q, const Eigen::Vector2d& p) {
  const Eigen::Vector3d x(p.x(), p.y(), 1.0);
  const Eigen::Vector3d Qx = 0.5 * (Q + Q.transpose()) * x;
  const double value = x.dot(Qx);
  const double grad = 2.0 * Qx.head<2>().norm();
  if (value == 0.0) return 0.0;
  return std::abs(value) / grad;  // +inf at the centre, where the first-order distance is undefined
}

EllipseFitResult FitEllipse(const std::vector<Eigen::Vector2d>& points,
                            const EllipseFitOptions& options) {
  EllipseFitResult res;
  Normalization nz;
  options.Validate();
  if (!ValidateAndNormalize(points.data(), points.size(), options.f0, &res, &nz)) return res;

  const Moments mo = AccumulateMoments(points.data(), points.size(), nz);
  const Mat6 M = MomentMatrix(mo);
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(M);
  if (eig.eigenvalues()(1) <= kRankRelTol * eig.eigenvalues()(5)) {
    res.status = EllipseFitStatus::kDegenerate;
    res.message = "the " + std::to_string(points.size()) +
                  " points do not determine a unique conic (moment matrix rank < 5: duplicate "
                  "or nearly collinear points)";
    return res;
  }
  const bool exact = IsExact(eig);
  Vec6 theta;
  res.status = EllipseFitStatus::kOk;
  switch (options.method) {
    case EllipseFitMethod::kLeastSquares:
      theta = eig.eigenvectors().col(0);
      break;
    case EllipseFitMethod::kTaubin:
      theta = exact ? Vec6(eig.eigenvectors().col(0)) : SolveGeneralized(eig, TaubinN(mo));
      break;
    case EllipseFitMethod::kHyperLS:
      theta = exact ? Vec6(eig.eigenvectors().col(0))
                    : SolveGeneralized(
                          eig, HyperN(mo, PseudoInverse5(eig), static_cast<double>(points.size())));
      break;
    case EllipseFitMethod::kFitzgibbon:
      if (!FitzgibbonTheta(mo, &theta)) {
        res.status = EllipseFitStatus::kNotAnEllipse;
        res.message = "Fitzgibbon fit found no eigenvector satisfying the ellipse constraint";
        return res;
      }
      break;
    case EllipseFitMethod::kHyperRenormalization: {
      if (exact) {
        theta = eig.eigenvectors().col(0);
        break;
      }
      std::vector<Eigen::Vector2d> pn(points.size());
      for (size_t k = 0; k < points.size(); ++k) pn[k] = (points[k] - nz.centroid) / nz.scale;
      res.status = HyperRenorm(pn, options, &theta, &res.message);
      break;
    }
  }
  res.conic = ThetaToPixelConic(theta, nz);

  // Sampson residuals in normalised coordinates (better conditioned), scaled back to pixels.
  {
    Conic Qn;
    Qn << theta(0), theta(1), theta(3), theta(1), theta(2), theta(4), theta(3), theta(4), theta(5);
    double sum2 = 0.0;
    for (const auto& p : points) {
      const double d = SampsonDistance(Qn, (p - nz.centroid) / nz.scale);
      sum2 += d * d;
    }
    res.rms_residual_px = nz.scale * std::sqrt(sum2 / static_cast<double>(points.size()));
  }

  const EllipseFromConicResult ell = EllipseFromConic(res.conic);
  if (!ell.ellipse) {
    res.status = EllipseFitStatus::kNotAnEllipse;
    res.message = ToString(options.method) + " fit of " + std::to_string(points.size()) +
                  " points: " + ell.message;
    return res;
  }
  res.ellipse = *ell.ellipse;
  return res;
}

std::optional<Eigen::Vector2d> HyperLsCenter(const Eigen::Vector2d* points, size_t count) {
  // FitEllipse's own validation and normalisation, so that M is bit for bit FitEllipse's.
  EllipseFitResult rejected;
  Normalization nz;
  if (!ValidateAndNormalize(points, count, 0.0, &rejected, &nz)) return std::nullopt;
  Vec6 theta;
  if (!HyperLsThetaNearConic(AccumulateMoments(points, count, nz), static_cast<double>(count),
                             &theta)) {
    return std::nullopt;
  }
  // The centre of A x² + 2B xy + C y² + 2D x + 2E y + F (normalised coordinates), with the checks
  // of EllipseFromConic (which are invariant to the normalisation) and margins on them.
  if (theta(0) + theta(2) < 0.0) theta = -theta;  // NormalizeConic's sign: inside negative
  const double a = theta(0), b = theta(1), c = theta(2), d = theta(3), e = theta(4);
  const double det = a * c - b * b;
  if (!(det > 1e-12 * (a * a + 2.0 * b * b + c * c))) return std::nullopt;  // 1e-14 there
  const double xc = (b * e - c * d) / det, yc = (b * d - a * e) / det;
  const double f_c = d * xc + e * yc + theta(5);            // the conic's value at its centre
  if (!(f_c < -1e-12 * theta.norm())) return std::nullopt;  // imaginary or a point: not ok there
  const Eigen::Vector2d center = nz.centroid + nz.scale * Eigen::Vector2d(xc, yc);
  if (!center.allFinite()) return std::nullopt;
  return center;
}

KcrBound ComputeKcrBound(const EllipseParams& truth,
                         const std::vector<Eigen::Vector2d>& true_points, double sigma_px,
                         double f0) {
  if (!(sigma_px >= 0.0) || !std::isfinite(sigma_px)) {
    throw std::invalid_argument("ComputeKcrBound: sigma_px must be finite and >= 0");
  }
  if (!(f0 > 0.0) || !std::isfinite(f0)) {
    throw std::invalid_argument("ComputeKcrBound: f0 must be positive");
  }
  if (true_points.size() < 5) {
    throw std::invalid_argument("ComputeKcrBound: needs at least 5 true points, got " +
                                std::to_string(true_points.size()));
  }
  const Conic Q = ConicFromEllipse(truth);
  Vec6 th;
  th << Q(0, 0), Q(0, 1), Q(1, 1), Q(0, 2) / f0, Q(1, 2) / f0, Q(2, 2) / (f0 * f0);
  th.normalize();
  Mat6 M = Mat6::Zero();
  for (const auto& p : true_points) {
    const double x = p.x(), y = p.y();
    const Vec6 xi = (Vec6() << x * x, 2 * x * y, y * y, 2 * f0 * x, 2 * f0 * y, f0 * f0).finished();
    Mat6 V = V0At(x / f0, y / f0) * (f0 * f0);  // V0 with f0: scale of the f0=1 table
    const double g = th.dot(V * th);
    if (!(g > 0.0)) throw std::invalid_argument("ComputeKcrBound: a true point is at the centre");
    M += xi * xi.transpose() / g;
  }
  const double n = static_cast<double>(true_points.size());
  M /= n;
  const Eigen::SelfAdjointEigenSolver<Mat6> eig(M);
  const Mat6 Vth = (sigma_px * sigma_px / n) * PseudoInverse5(eig);
  KcrBound b;
  b.theta_rms = std::sqrt(std::max(0.0, Vth.trace()));
  // Centre (docs/algorithms.md#kcr-bound):
  // x_c = f0 (BE − CD)/(AC − B²), y_c = f0 (BD − AE)/(AC − B²).
  const double A = th(0), B = th(1), C = th(2), D = th(3), E = th(4);
  const double den = A * C - B * B, nx = B * E - C * D, ny = B * D - A * E;
  Vec6 dden, dnx, dny;
  dden << C, -2 * B, A, 0, 0, 0;
  dnx << 0, E, -D, -C, B, 0;
  dny << -E, D, 0, B, -A, 0;
  Eigen::Matrix<double, 2, 6> J;
  J.row(0) = f0 * (dnx * den - nx * dden).transpose() / (den * den);
  J.row(1) = f0 * (dny * den - ny * dden).transpose() / (den * den);
  b.center_cov = J * Vth * J.transpose();
  b.center_rms_px = std::sqrt(std::max(0.0, b.center_cov.trace()));
  return b;
}

void EllipseFitOptions::Validate() const {
  const OptionChecks check("ellipse fit options");
  check.NonNegative(f0, "f0 (0 = auto)");
  check.AtLeast(max_iterations, 1, "max_iterations");
  check.NonNegative(convergence_tol, "convergence_tol");
}

}  // namespace circlemetry

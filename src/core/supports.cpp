// The supports' giving way in Eigen (see supports.hpp). What differs from the numpy reference:
//
// * A level whose rows certainly keep all of their m directions gets them from a Householder QR
//   instead of an SVD. The rows, taken off the directions already taken (T, orthonormal rows) as
//   the reference takes them, (I − Tᵀ T) rowsᵀ, have the singular values of R (m x m) of their
//   QR, σ_min ≥ 1 / ‖R⁻¹‖_F; when that bound is above twice the tolerance the SVD's decision (all
//   m kept) is certain, and the QR's Q is a rotation within the level of the SVD's right
//   singular vectors: the same span, which is all the giving way depends on.
// * Any other level (more rows than free directions, or a rank it may lose) is expressed in an
//   orthonormal basis N of what is left (N Nᵀ = I − Tᵀ T), the trailing columns of a Householder
//   QR of Tᵀ applied as its reflections: rows N, m x c with c = n − directions taken, has the
//   singular values of the reference's projected rows, so the same rank decisions. Its full
//   rank min(m, c), certified the same way, gives the QR's Q or, with more rows than free
//   directions, the whole free space N; else the SVD of rows N, the smaller matrix, decides.
// * The force map is (A W) Q_kᵀ, with the state's A W = L, rather than A (W Q_kᵀ): one product.
#include "supports.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace wbcspec {

namespace {

// Below this fraction of the rows' Frobenius norm a singular value is no direction (the
// reference's tolerance).
constexpr double kRankTolerance = 1e-6;

double smallest_singular_bound(const Eigen::HouseholderQR<Eigen::MatrixXd>& qr, Eigen::Index k);

// Orthonormal columns (c x r) spanning the numerically independent columns of `reduced_t`
// (c x m), the transposed rows of a level in the free basis; `scale` sets the tolerance.
Eigen::MatrixXd independent_columns(const Eigen::MatrixXd& reduced_t, double scale) {
  const Eigen::Index c = reduced_t.rows(), m = reduced_t.cols();
  const double tolerance = kRankTolerance * scale;
  // QR of the taller of reduced_t and its transpose: R (k x k, k = min(c, m)) has their
  // singular values.
  const bool wide = m > c;
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(
      wide ? Eigen::MatrixXd(reduced_t.transpose()) : reduced_t);
  if (smallest_singular_bound(qr, std::min(c, m)) > 2.0 * tolerance) {
    // Full rank k: all m rows' directions (the QR's Q), or, with more rows than free
    // directions, the whole free space.
    if (wide) return Eigen::MatrixXd::Identity(c, c);
    return qr.householderQ() * Eigen::MatrixXd::Identity(c, m);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(reduced_t.transpose(), Eigen::ComputeThinV);
  const Eigen::VectorXd& singular = svd.singularValues();
  Eigen::Index rank = 0;
  while (rank < singular.size() && singular[rank] > tolerance) ++rank;
  return svd.matrixV().leftCols(rank);
}

// σ_min(R) ≥ 1 / ‖R⁻¹‖_F for the k x k upper triangle R of `qr`; 0 for a singular R.
double smallest_singular_bound(const Eigen::HouseholderQR<Eigen::MatrixXd>& qr, Eigen::Index k) {
  const Eigen::MatrixXd upper = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd inverse =
      upper.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(k, k));
  const double bound = 1.0 / inverse.norm();
  return std::isfinite(bound) ? bound : 0.0;
}

}  // namespace

std::tuple<std::vector<Matrix>, std::vector<Matrix>> level_directions(
    const MatrixRef& whitening, const MatrixRef& mass_whitening,
    const std::vector<Matrix>& jacobians) {
  const Eigen::Index n = whitening.rows();
  // Plain copies: products with the inputs' runtime strides would miss Eigen's fast kernels.
  const Eigen::MatrixXd whitening_copy = whitening, mass_whitening_copy = mass_whitening;
  std::vector<Matrix> directions(jacobians.size()), force_maps(jacobians.size());
  // Tᵀ: the directions taken so far (columns), and its QR (whose trailing Q columns are N).
  Eigen::MatrixXd taken_t(n, 0);
  Eigen::HouseholderQR<Eigen::MatrixXd> taken_qr;
  bool taken_qr_current = false;  // computed only for a level that needs N
  for (std::size_t index = 0; index < jacobians.size(); ++index) {
    const Matrix& jacobian = jacobians[index];
    const Eigen::Index taken = taken_t.cols(), left = n - taken;
    directions[index] = Matrix(0, n);
    force_maps[index] = Matrix(n, 0);
    if (jacobian.rows() == 0 || left == 0) continue;
    const Eigen::MatrixXd rows_t = (jacobian * whitening_copy).transpose();
    const double scale = std::max(rows_t.norm(), 1e-300);
    Eigen::MatrixXd own_t;  // n x r
    bool found = false;
    if (taken > 0 && jacobian.rows() <= left) {
      // The usual level: its rows, taken off T as the reference takes them, (I − Tᵀ T) rowsᵀ,
      // keep all of their directions; then they are the QR's Q (no basis N needed).
      const Eigen::MatrixXd projected_t = rows_t - taken_t * (taken_t.transpose() * rows_t);
      Eigen::HouseholderQR<Eigen::MatrixXd> qr(projected_t);
      if (smallest_singular_bound(qr, projected_t.cols()) > 2.0 * kRankTolerance * scale) {
        own_t = qr.householderQ() * Eigen::MatrixXd::Identity(n, projected_t.cols());
        found = true;
      }
    }
    if (!found && taken == 0) {
      own_t = independent_columns(rows_t, scale);
    } else if (!found) {
      if (!taken_qr_current) {
        taken_qr.compute(taken_t);
        taken_qr_current = true;
      }
      // Nᵀ rowsᵀ: the trailing rows of Qᵀ rowsᵀ.
      const Eigen::MatrixXd coordinates = taken_qr.householderQ().adjoint() * rows_t;
      const Eigen::MatrixXd own_free = independent_columns(coordinates.bottomRows(left), scale);
      Eigen::MatrixXd padded = Eigen::MatrixXd::Zero(n, own_free.cols());
      padded.bottomRows(left) = own_free;
      own_t = taken_qr.householderQ() * padded;
    }
    const Eigen::Index rank = own_t.cols();
    if (rank == 0) continue;
    force_maps[index] = mass_whitening_copy * own_t;
    directions[index] = own_t.transpose();
    Eigen::MatrixXd grown(n, taken + rank);
    grown << taken_t, own_t;
    taken_t.swap(grown);
    taken_qr_current = false;
  }
  return {std::move(directions), std::move(force_maps)};
}

double support_margin(const MatrixRef& points, const VectorRef& point) {
  using Point = std::array<double, 2>;
  // Rounded to a nanometre as numpy's round (rint(x 10⁹) / 10⁹), sorted, duplicates dropped.
  std::vector<Point> unique;
  unique.reserve(points.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    unique.push_back({std::rint(points(i, 0) * 1e9) / 1e9, std::rint(points(i, 1) * 1e9) / 1e9});
  std::sort(unique.begin(), unique.end());
  unique.erase(std::unique(unique.begin(), unique.end()), unique.end());
  const double no_area = std::numeric_limits<double>::quiet_NaN();
  if (unique.size() < 3) return no_area;
  const auto cross = [](const Point& o, const Point& a, const Point& b) {
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  };
  // Andrew's monotone chain, each half without its last point: counter-clockwise vertices.
  std::vector<Point> hull;
  const auto chain = [&](auto first, auto last) {
    const std::size_t start = hull.size();
    for (auto it = first; it != last; ++it) {
      while (hull.size() >= start + 2 && cross(hull[hull.size() - 2], hull.back(), *it) <= 1e-15)
        hull.pop_back();
      hull.push_back(*it);
    }
    hull.pop_back();
  };
  chain(unique.begin(), unique.end());
  chain(unique.rbegin(), unique.rend());
  if (hull.size() < 3) return no_area;
  double margin = std::numeric_limits<double>::infinity();
  for (std::size_t e = 0; e < hull.size(); ++e) {
    const Point& from = hull[e];
    const Point& to = hull[(e + 1) % hull.size()];
    // The outward unit normal of a counter-clockwise edge: the edge turned by −90°.
    double nx = to[1] - from[1], ny = -(to[0] - from[0]);
    const double length = std::sqrt(nx * nx + ny * ny);
    nx /= length;
    ny /= length;
    const double offset = nx * from[0] + ny * from[1];
    margin = std::min(margin, offset - (nx * point[0] + ny * point[1]));
  }
  return margin;
}

}  // namespace wbcspec

// The supports' giving way in Eigen (see supports.hpp). What differs from the numpy reference:
//
// * The rows of a level are taken off the directions already taken (T, orthonormal rows) by
//   expressing them in an orthonormal basis N of what is left (N Nᵀ = I − Tᵀ T): rows N, m x c
//   with c = n − directions taken, has the singular values of the reference's rows (I − Tᵀ T),
//   so the same rank decisions, and fewer columns. N is the trailing columns of a Householder QR
//   of Tᵀ, applied as its reflections (never formed).
// * A level whose rows N certainly have full rank k = min(m, c) gets its directions from a
//   Householder QR instead of an SVD: R (k x k) of the QR of (rows N)ᵀ or of rows N, whichever is
//   taller, has their singular values, σ_min ≥ 1 / ‖R⁻¹‖_F, and when that bound is above twice
//   the tolerance the SVD's decision (all k kept) is certain. The directions are then the QR's Q
//   (m ≤ c) or the whole free space N (m > c): a rotation within the level of the SVD's right
//   singular vectors, the same span, which is all the giving way depends on. Any other level (a
//   rank it may lose) takes the SVD.
#include "supports.hpp"

#include <algorithm>
#include <cmath>

namespace wbcspec {

namespace {

// Below this fraction of the rows' Frobenius norm a singular value is no direction (the
// reference's tolerance).
constexpr double kRankTolerance = 1e-6;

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
  const Eigen::Index k = std::min(c, m);
  const Eigen::MatrixXd upper = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd inverse =
      upper.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(k, k));
  const double bound = 1.0 / inverse.norm();
  if (std::isfinite(bound) && bound > 2.0 * tolerance) {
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

}  // namespace

std::tuple<std::vector<Matrix>, std::vector<Matrix>> level_directions(
    const MatrixRef& whitening, const MatrixRef& mass_matrix,
    const std::vector<Matrix>& jacobians) {
  const Eigen::Index n = whitening.rows();
  // Plain copies: products with the inputs' runtime strides would miss Eigen's fast kernels.
  const Eigen::MatrixXd whitening_copy = whitening, mass_copy = mass_matrix;
  std::vector<Matrix> directions(jacobians.size()), force_maps(jacobians.size());
  // Tᵀ: the directions taken so far (columns), and its QR (whose trailing Q columns are N).
  Eigen::MatrixXd taken_t(n, 0);
  Eigen::HouseholderQR<Eigen::MatrixXd> taken_qr;
  for (std::size_t index = 0; index < jacobians.size(); ++index) {
    const Matrix& jacobian = jacobians[index];
    const Eigen::Index taken = taken_t.cols(), left = n - taken;
    directions[index] = Matrix(0, n);
    force_maps[index] = Matrix(n, 0);
    if (jacobian.rows() == 0 || left == 0) continue;
    const Eigen::MatrixXd rows_t = (jacobian * whitening_copy).transpose();
    const double scale = std::max(rows_t.norm(), 1e-300);
    Eigen::MatrixXd own_t;  // n x r
    if (taken == 0) {
      own_t = independent_columns(rows_t, scale);
    } else {
      // Nᵀ rowsᵀ: the trailing rows of Qᵀ rowsᵀ.
      const Eigen::MatrixXd coordinates = taken_qr.householderQ().adjoint() * rows_t;
      const Eigen::MatrixXd own_free = independent_columns(coordinates.bottomRows(left), scale);
      Eigen::MatrixXd padded = Eigen::MatrixXd::Zero(n, own_free.cols());
      padded.bottomRows(left) = own_free;
      own_t = taken_qr.householderQ() * padded;
    }
    const Eigen::Index rank = own_t.cols();
    if (rank == 0) continue;
    force_maps[index] = mass_copy * (whitening_copy * own_t);
    directions[index] = own_t.transpose();
    Eigen::MatrixXd grown(n, taken + rank);
    grown << taken_t, own_t;
    taken_t.swap(grown);
    if (taken_t.cols() < n) taken_qr.compute(taken_t);
  }
  return {std::move(directions), std::move(force_maps)};
}

}  // namespace wbcspec

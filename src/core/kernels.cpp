#include "kernels.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace wbcspec {

namespace {

using Solver = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>;

// X Xᵀ, its lower triangle only: Eigen's LLT and self-adjoint eigensolver read no other, and the
// product costs half the full one.
template <typename Rows>
Eigen::MatrixXd gram_lower(const Rows& rows) {
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(rows.rows(), rows.rows());
  gram.selfadjointView<Eigen::Lower>().rankUpdate(rows);
  return gram;
}

// The smallest eigenvalue of a symmetric matrix (its lower triangle read). A level's own block is
// a few rows (a point's 3, a pose's 6): fixed-size solvers there, which run the same algorithm
// without the dynamic one's allocations.
template <int Size>
double least_fixed(const Eigen::MatrixXd& gram) {
  const Eigen::Matrix<double, Size, Size> fixed = gram;
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, Size, Size>>(fixed,
                                                                          Eigen::EigenvaluesOnly)
      .eigenvalues()[0];
}

double least_eigenvalue(const Eigen::MatrixXd& gram) {
  switch (gram.rows()) {
    case 1: return gram(0, 0);
    case 2: return least_fixed<2>(gram);
    case 3: return least_fixed<3>(gram);
    case 6: return least_fixed<6>(gram);
    default: return Solver(gram, Eigen::EigenvaluesOnly).eigenvalues()[0];
  }
}

// C² smoothstep in log₁₀ σ over one decade below √high: 1 at λ ≥ high, 0 at λ ≤ high / 100.
double rank_blend(double eigenvalue, double high) {
  double u = 1.0 + 0.5 * std::log10(std::max(eigenvalue, 1e-300) / high);
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
}

// A level's kept directions (eigenvalues above the band's low end) and how much of each to invert.
struct Kept {
  bool any = false;
  bool fully = true;      // every kept direction fully controlled (no fraction below one)
  Vector eigenvalues;     // kept λ, ascending
  Eigen::MatrixXd vectors;
  Vector controlled;      // per kept direction c (only when not fully)
  Vector inverse;         // c / max(λ, floor²)
};

Kept kept_directions(const Vector& eigenvalues, const Eigen::MatrixXd& eigenvectors,
                     const VectorRef& activation, const Band& band) {
  Kept kept;
  const Eigen::Index count = eigenvalues.size();
  Eigen::Index first = 0;
  if (!(eigenvalues[0] > band.low)) {
    // Ascending: the dropped directions (λ ≤ low) come first.
    while (first < count && eigenvalues[first] <= band.low) ++first;
  }
  if (first == count) return kept;
  kept.any = true;
  const Eigen::Index size = count - first;
  kept.eigenvalues = eigenvalues.tail(size);
  kept.vectors = eigenvectors.rightCols(size);
  const bool full_rank = kept.eigenvalues[0] >= band.high;
  if (activation.size() == 0) {
    if (!full_rank) {
      kept.fully = false;
      kept.controlled = kept.eigenvalues.unaryExpr([&](double l) { return rank_blend(l, band.high); });
    }
  } else {
    kept.fully = false;
    kept.controlled = kept.vectors.cwiseAbs2().transpose() * activation;
    if (!full_rank) {
      for (Eigen::Index i = 0; i < size; ++i)
        kept.controlled[i] *= rank_blend(kept.eigenvalues[i], band.high);
    }
  }
  if (kept.fully && kept.eigenvalues[0] >= band.floor) {
    kept.inverse = kept.eigenvalues.cwiseInverse();
  } else {
    kept.inverse = kept.eigenvalues.cwiseMax(band.floor).cwiseInverse();
    if (!kept.fully) kept.inverse = kept.inverse.cwiseProduct(kept.controlled);
  }
  return kept;
}

// Eq. (28)'s force: the level's own (unprojected) inertia, no compensation of the levels above.
Vector eq28_force(const Matrix& scaled, const Matrix& projected, const Matrix& whitened,
                  const Vector& scale, const VectorRef& command, const VectorRef& drift,
                  const VectorRef& activation, const VectorRef& bias_whitened, const Band& band) {
  Solver solver(gram_lower(scaled));
  const Kept kept = kept_directions(solver.eigenvalues(), solver.eigenvectors(), activation, band);
  if (!kept.any) return Vector::Zero(projected.cols());
  const Vector own = scale.cwiseProduct(command + whitened * bias_whitened - drift);
  const Vector along = kept.inverse.cwiseProduct(kept.vectors.transpose() * own);
  return projected.transpose() * (kept.vectors * along);
}

}  // namespace

std::tuple<bool, Matrix, Matrix> whiten(const MatrixRef& mass_matrix) {
  const Eigen::Index n = mass_matrix.rows();
  Eigen::LLT<Eigen::MatrixXd> factor(mass_matrix);
  if (factor.info() != Eigen::Success) return {false, Matrix(), Matrix()};
  Matrix lower = factor.matrixL();
  // W = L⁻ᵀ = U⁻¹ with U = Lᵀ: one triangular solve against the identity.
  Matrix whitening = Matrix::Identity(n, n);
  factor.matrixU().solveInPlace(whitening);
  return {true, std::move(whitening), std::move(lower)};
}

Vector row_scale(const Matrix& whitened, const std::vector<int>& bounds,
                 const std::vector<double>& factors) {
  Vector scale = Vector::Zero(whitened.rows());
  for (std::size_t s = 0; s + 1 < bounds.size(); ++s) {
    const int start = bounds[s], rows = bounds[s + 1] - bounds[s];
    const double mean = whitened.middleRows(start, rows).squaredNorm() / rows;
    if (factors[s] > 0.0 && mean > 1e-24)
      scale.segment(start, rows).setConstant(factors[s] / std::sqrt(mean));
  }
  return scale;
}

bool upper_triangular(const MatrixRef& whitening) {
  const Eigen::Index n = whitening.rows();
  if (whitening.cols() != n) return false;
  for (Eigen::Index i = 1; i < n; ++i)
    for (Eigen::Index j = 0; j < i; ++j)
      if (whitening(i, j) != 0.0) return false;
  return true;
}

namespace {

// Per row of J the column of its one nonzero entry when that entry is 1 (a posture's or a joint
// limit's selection of joints); empty when any row is not such a selection.
std::vector<Eigen::Index> selected_columns(const MatrixRef& jacobian) {
  std::vector<Eigen::Index> columns;
  columns.reserve(static_cast<std::size_t>(jacobian.rows()));
  for (Eigen::Index i = 0; i < jacobian.rows(); ++i) {
    Eigen::Index column = -1;
    for (Eigen::Index j = 0; j < jacobian.cols(); ++j) {
      const double entry = jacobian(i, j);
      if (entry == 0.0) continue;
      if (entry != 1.0 || column >= 0) return {};
      column = j;
    }
    if (column < 0) return {};
    columns.push_back(column);
  }
  return columns;
}

}  // namespace

Matrix whiten_rows(const MatrixRef& jacobian, const MatrixRef& whitening, bool upper) {
  Matrix whitened(jacobian.rows(), whitening.cols());
  // A selection's rows of J W are rows of W, exactly the product's (1·w plus zeros), for a
  // finite W.
  const std::vector<Eigen::Index> columns = selected_columns(jacobian);
  if (!columns.empty()) {
    for (std::size_t i = 0; i < columns.size(); ++i)
      whitened.row(static_cast<Eigen::Index>(i)) = whitening.row(columns[i]);
    return whitened;
  }
  if (upper) {
    whitened.noalias() = jacobian * whitening.triangularView<Eigen::Upper>();
  } else {
    whitened.noalias() = jacobian * whitening;
  }
  return whitened;
}

std::tuple<int, Matrix, Matrix, Vector> exact_leading_levels(
    const MatrixRef& jacobian, const MatrixRef& whitening, const VectorRef& bias_whitened,
    const VectorRef& command, const VectorRef& drift, const std::vector<int>& segment_bounds,
    const std::vector<double>& segment_factors, const std::vector<int>& level_bounds,
    double exact_eigenvalue, const MatrixRef& free_above, const VectorRef& whitened_force) {
  WhitenedRows rows{whiten_rows(jacobian, whitening, upper_triangular(whitening)), Vector()};
  rows.scale = row_scale(rows.whitened, segment_bounds, segment_factors);
  return exact_leading_levels(rows, bias_whitened, command, drift, level_bounds,
                              exact_eigenvalue, free_above, whitened_force);
}

std::tuple<int, Matrix, Matrix, Vector> exact_leading_levels(
    const WhitenedRows& rows_in, const VectorRef& bias_whitened, const VectorRef& command,
    const VectorRef& drift, const std::vector<int>& level_bounds, double exact_eigenvalue,
    const MatrixRef& free_above, const VectorRef& whitened_force) {
  const Matrix& whitened = rows_in.whitened;
  const Vector& scale = rows_in.scale;
  const Eigen::Index n = whitened.cols();
  const auto nothing = [&] { return std::tuple<int, Matrix, Matrix, Vector>{0, Matrix(), Matrix(), Vector()}; };
  // B̂ = Ŝ J̃ Z: below levels that left a projector Z, the rows in what they leave.
  const Matrix normalized = free_above.size() == 0
                                ? Matrix(scale.asDiagonal() * whitened)
                                : Matrix(scale.asDiagonal() * whitened * free_above);
  const Eigen::MatrixXd gram = gram_lower(normalized);
  int levels = static_cast<int>(level_bounds.size()) - 1;
  Eigen::LLT<Eigen::MatrixXd> factor(gram);
  // A singular level fails the whole factorization; the levels above it may still be exact.
  while (factor.info() != Eigen::Success && levels > 1) {
    --levels;
    const int rows = level_bounds[levels];
    factor.compute(gram.topLeftCorner(rows, rows));
  }
  if (factor.info() != Eigen::Success) return nothing();
  const Eigen::MatrixXd lower = factor.matrixL();
  Vector smallest(levels);
  int done = 0;
  for (; done < levels; ++done) {
    const int begin = level_bounds[done], size = level_bounds[done + 1] - begin;
    const Eigen::MatrixXd block = lower.block(begin, begin, size, size);
    const double least = least_eigenvalue(gram_lower(block));
    if (least < exact_eigenvalue) break;
    smallest[done] = std::sqrt(least);
  }
  if (done == 0) return nothing();
  // The leading block of a Cholesky factor is the leading block's factor.
  const int rows = level_bounds[done];
  const Eigen::MatrixXd inverse_lower =
      lower.topLeftCorner(rows, rows).triangularView<Eigen::Lower>().solve(
          Eigen::MatrixXd::Identity(rows, rows));
  const Matrix directions = inverse_lower * normalized.topRows(rows);
  // t = Ŝ (F* − ẍ⁻): what is left for the levels once the levels above and the bias have acted.
  const Vector target =
      whitened_force.size() == 0
          ? Vector(scale.head(rows).cwiseProduct(command.head(rows) +
                                                 whitened.topRows(rows) * bias_whitened -
                                                 drift.head(rows)))
          : Vector(scale.head(rows).cwiseProduct(
                command.head(rows) -
                (whitened.topRows(rows) * (whitened_force - bias_whitened) + drift.head(rows))));
  const Vector along = inverse_lower * target;
  Matrix forces(n, done);
  for (int level = 0; level < done; ++level) {
    const int begin = level_bounds[level], size = level_bounds[level + 1] - begin;
    forces.col(level) = directions.middleRows(begin, size).transpose() * along.segment(begin, size);
  }
  // What is left: Z − Qᵀ Q.
  Matrix free = -directions.transpose() * directions;
  if (free_above.size() == 0) {
    free.diagonal().array() += 1.0;
  } else {
    free += free_above;
  }
  return {done, std::move(forces), std::move(free), smallest.head(done)};
}

LevelStep descend_level(const MatrixRef& jacobian, const MatrixRef& whitening,
                        const VectorRef& command, const VectorRef& drift,
                        const VectorRef& activation, const std::vector<int>& segment_bounds,
                        const std::vector<double>& segment_factors,
                        const VectorRef& whitened_force, const VectorRef& bias_whitened,
                        const MatrixRef& free, int free_rank, bool compensated,
                        const Band& band) {
  WhitenedRows rows{whiten_rows(jacobian, whitening, upper_triangular(whitening)), Vector()};
  rows.scale = row_scale(rows.whitened, segment_bounds, segment_factors);
  return descend_level(rows, command, drift, activation, whitened_force, bias_whitened, free,
                       free_rank, compensated, band);
}

LevelStep descend_level(const WhitenedRows& rows, const VectorRef& command,
                        const VectorRef& drift, const VectorRef& activation,
                        const VectorRef& whitened_force, const VectorRef& bias_whitened,
                        const MatrixRef& free, int free_rank, bool compensated,
                        const Band& band) {
  const Matrix& whitened = rows.whitened;
  const Vector& scale = rows.scale;
  const Eigen::Index n = whitened.cols();
  const int dim = static_cast<int>(whitened.rows());
  const bool identity = free.size() == 0;
  LevelStep step{0, Vector(), Matrix(), free_rank, 0, 0, 0.0};
  const Matrix scaled = scale.asDiagonal() * whitened;
  const Matrix projected = identity ? scaled : Matrix(scaled * free);
  Vector target;
  if (compensated) {
    // Ŝ (F* − ẍ⁻): what is left for the level once the levels above and the bias have acted.
    const Vector induced = whitened * (whitened_force - bias_whitened) + drift;
    target = scale.cwiseProduct(command - induced);
  }
  if (free_rank >= 0 && dim > free_rank && activation.size() == 0) {
    // The level takes all of the free space when B̂ᵀ B̂ + (I − Z) − λ_e I is positive definite.
    Eigen::MatrixXd shifted = gram_lower(projected.transpose());
    if (identity) {
      shifted.diagonal().array() -= band.exact;
    } else {
      shifted -= free;
      shifted.diagonal().array() += 1.0 - band.exact;
    }
    Eigen::LLT<Eigen::MatrixXd> test(shifted);
    if (test.info() == Eigen::Success) {
      shifted.diagonal().array() += band.exact;
      Eigen::LLT<Eigen::MatrixXd> normal(shifted);
      step.force = compensated ? Vector(normal.solve(projected.transpose() * target))
                               : eq28_force(scaled, projected, whitened, scale, command, drift,
                                            activation, bias_whitened, band);
      step.kind = 1;
      step.rank = free_rank;
      step.dropped = dim - free_rank;
      step.free_rank = 0;
      return step;
    }
  }
  Solver solver(gram_lower(projected));
  const Vector& eigenvalues = solver.eigenvalues();
  const Kept kept = kept_directions(eigenvalues, solver.eigenvectors(), activation, band);
  // The diagnostics: counts above the band's low end or controlled at least one half.
  int at_or_below_low = 0, below_midpoint = 0;
  for (Eigen::Index i = 0; i < eigenvalues.size(); ++i) {
    at_or_below_low += eigenvalues[i] <= band.low;
    below_midpoint += eigenvalues[i] < band.midpoint;
  }
  step.dropped = below_midpoint;  // dim − controllable
  step.smallest = dim ? std::sqrt(std::max(eigenvalues[0], 0.0)) : 0.0;
  if (!kept.any) {
    step.rank = dim - at_or_below_low;
    step.force = Vector::Zero(n);
    return step;
  }
  step.rank = kept.fully ? dim - at_or_below_low
                         : static_cast<int>((kept.controlled.array() >= 0.5).count());
  const Vector sigma = kept.eigenvalues.cwiseSqrt();
  // Orthonormal directions of the level in the free space: B̂ᵀ u_i / σ_i.
  const Eigen::MatrixXd basis =
      projected.transpose() * (kept.vectors * sigma.cwiseInverse().asDiagonal());
  Vector force;
  if (compensated) {
    force = basis * sigma.cwiseProduct(kept.inverse).cwiseProduct(kept.vectors.transpose() * target);
  } else {
    force = eq28_force(scaled, projected, whitened, scale, command, drift, activation,
                       bias_whitened, band);
  }
  const bool projector = identity || free_rank >= 0;
  if (!projector) force = free * force;
  // Z ← Z (I − V diag(s) Vᵀ), s = 1 − √(1 − c): the directions leave as far as they are taken.
  Eigen::MatrixXd taken;
  if (kept.fully) {
    taken = basis;
    if (free_rank >= 0) step.free_rank = free_rank - static_cast<int>(sigma.size());
  } else {
    const Vector share =
        (1.0 - (1.0 - kept.controlled.array()).max(0.0).sqrt()).matrix();
    taken = basis * share.asDiagonal();
    step.free_rank = -1;
  }
  if (!projector) taken = free * taken;
  step.free = identity ? Matrix(Matrix::Identity(n, n)) : Matrix(free);
  step.free.noalias() -= taken * basis.transpose();
  step.force = std::move(force);
  step.kind = 2;
  return step;
}

std::tuple<bool, Vector> least_norm_wrench(const MatrixRef& base_columns, const VectorRef& metric,
                                           const VectorRef& base_force) {
  // scaled = J_bᵀ D (b x k).
  const Eigen::MatrixXd scaled = base_columns.transpose() * metric.asDiagonal();
  Eigen::LLT<Eigen::MatrixXd> gram(scaled * scaled.transpose());
  if (gram.info() != Eigen::Success) return {false, Vector()};
  return {true, metric.cwiseProduct(scaled.transpose() * gram.solve(base_force))};
}

std::tuple<Vector, Vector> joint_acceleration_bounds(
    const VectorRef& q, const VectorRef& v, const MatrixRef& mass_matrix, const VectorRef& bias,
    const IndicesRef& q_indices, const IndicesRef& v_indices, const VectorRef& lower,
    const VectorRef& upper, const VectorRef& max_speed, const VectorRef& torque_limits,
    double period, double braking_fraction, double max_braking) {
  const Eigen::Index count = v_indices.size();
  Vector lower_bound(count), upper_bound(count);
  const auto sign = [](double x) { return static_cast<double>((x > 0.0) - (x < 0.0)); };
  for (Eigen::Index j = 0; j < count; ++j) {
    const Eigen::Index qi = q_indices[j], vi = v_indices[j];
    const double speed = v[vi];
    const double spare = std::max(torque_limits[j] - std::abs(bias[vi]), 0.0);
    // A joint without torque to spare still gets a small braking allowance.
    const double braking = std::max(
        std::min(braking_fraction * spare / mass_matrix(vi, vi), max_braking), 1.0);
    const double ahead = speed * period;
    const double upper_left = upper[j] - q[qi] - ahead;
    const double lower_left = q[qi] - lower[j] + ahead;
    const double upper_speed =
        sign(upper_left) * std::min(std::sqrt(2.0 * braking * std::abs(upper_left)), max_speed[j]);
    const double lower_speed =
        sign(lower_left) * std::min(std::sqrt(2.0 * braking * std::abs(lower_left)), max_speed[j]);
    double high = std::max((upper_speed - speed) / period, -2.0 * braking);
    double low = std::min((-lower_speed - speed) / period, 2.0 * braking);
    if (low > high) {  // both sides cannot hold: the middle
      const double middle = 0.5 * (low + high);
      low = high = middle;
    }
    lower_bound[j] = low;
    upper_bound[j] = high;
  }
  return {std::move(lower_bound), std::move(upper_bound)};
}

bool breaks_bounds(const VectorRef& commanded, const VectorRef& limits,
                   const MatrixRef& whitening, const IndicesRef& v_indices,
                   const VectorRef& whitened_total, const VectorRef& bias_whitened,
                   const VectorRef& lower, const VectorRef& upper) {
  // A relative tolerance: a torque at its limit to rounding is not past it.
  for (Eigen::Index i = 0; i < commanded.size(); ++i) {
    const double limit = limits[i] + 1e-9 * limits[i];
    if (commanded[i] > limit || commanded[i] < -limit) return true;
  }
  const Vector force = whitened_total - bias_whitened;
  for (Eigen::Index j = 0; j < v_indices.size(); ++j) {
    const double acceleration = whitening.row(v_indices[j]).dot(force);
    if (acceleration > upper[j] || acceleration < lower[j]) return true;
  }
  return false;
}

BoundsCheck::BoundsCheck(Indices q_indices, Indices v_indices, Vector lower, Vector upper,
                         Vector max_speed, Vector joint_torque_limits, double period,
                         double braking_fraction, double max_braking, Vector limits)
    : q_indices_(std::move(q_indices)),
      v_indices_(std::move(v_indices)),
      lower_(std::move(lower)),
      upper_(std::move(upper)),
      max_speed_(std::move(max_speed)),
      joint_torque_limits_(std::move(joint_torque_limits)),
      period_(period),
      braking_fraction_(braking_fraction),
      max_braking_(max_braking),
      limits_(std::move(limits)) {}

bool BoundsCheck::breaks(const VectorRef& q, const VectorRef& v, const MatrixRef& mass_matrix,
                         const VectorRef& bias, const VectorRef& commanded,
                         const MatrixRef& whitening, const VectorRef& whitened_total,
                         const VectorRef& bias_whitened) const {
  const auto [lower, upper] = joint_acceleration_bounds(
      q, v, mass_matrix, bias, q_indices_, v_indices_, lower_, upper_, max_speed_,
      joint_torque_limits_, period_, braking_fraction_, max_braking_);
  return breaks_bounds(commanded, limits_, whitening, v_indices_, whitened_total, bias_whitened,
                       lower, upper);
}

}  // namespace wbcspec

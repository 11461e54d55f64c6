// The numeric core of the prioritized controller (wbcspec.controller), in Eigen.
//
// Each function is the compiled twin of the numpy function of the same name in wbcspec/core.py,
// which stays the reference (tests/test_core.py compares the two on random inputs). The math and
// its units are in the docstrings there and in wbcspec.controller's module docstring; here, only
// what the C++ does differently.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <tuple>
#include <vector>

namespace wbcspec {

// numpy arrays are row-major: the results are too, so they reach Python without a copy.
using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Vector = Eigen::VectorXd;
// Inputs of any layout and stride (numpy's C order, eigenpy's Fortran order, slices) without a copy.
using AnyStride = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
using MatrixRef = Eigen::Ref<const Matrix, 0, AnyStride>;
using VectorRef = Eigen::Ref<const Vector, 0, AnyStride>;

// The rank decisions' constants of a controller (λ = σ², normalized singular values squared).
struct Band {
  double low;        // below: dropped (rank_threshold²)
  double high;       // above: fully controlled ((10 rank_threshold)²)
  double midpoint;   // the blend at one half (10 rank_threshold²)
  double floor;      // singular_floor²
  double exact;      // max(floor, high): controlled exactly at and above
};

// (W, A W) with W = L⁻ᵀ, L the Cholesky factor of A (so W Wᵀ = A⁻¹ and A W = L); false when A is
// not positive definite.
std::tuple<bool, Matrix, Matrix> whiten(const MatrixRef& mass_matrix);

// Per row S: per behavior (segment [bounds[s], bounds[s + 1])) its factor over the RMS row norm.
Vector row_scale(const Matrix& whitened, const std::vector<int>& bounds,
                 const std::vector<double>& factors);

// Whether W is upper triangular, as W = L⁻ᵀ is (`whiten`): its rows J W then cost a triangular
// product, about two thirds of a dense one at a humanoid's size.
bool upper_triangular(const MatrixRef& whitening);

// J̃ = J W, with the triangular product when `upper` (W upper triangular).
Matrix whiten_rows(const MatrixRef& jacobian, const MatrixRef& whitening, bool upper);

// A level's whitened rows J̃ = J W and their scale Ŝ (`row_scale`): made once per stacked level
// and tick, and shared by every branch of a blend that descends through it.
struct WhitenedRows {
  Matrix whitened;
  Vector scale;
};

// The leading exact levels, stacked: (done, forces n x done, Z, smallest σ per level done),
// below levels that left the orthogonal projector `free` (size 0: Z = I, no level above) and the
// force `whitened_force` (size 0: none).
std::tuple<int, Matrix, Matrix, Vector> exact_leading_levels(
    const MatrixRef& jacobian, const MatrixRef& whitening, const VectorRef& bias_whitened,
    const VectorRef& command, const VectorRef& drift, const std::vector<int>& segment_bounds,
    const std::vector<double>& segment_factors, const std::vector<int>& level_bounds,
    double exact_eigenvalue, const MatrixRef& free, const VectorRef& whitened_force);

// The same, from the stacked levels' whitened rows and scales.
std::tuple<int, Matrix, Matrix, Vector> exact_leading_levels(
    const WhitenedRows& rows, const VectorRef& bias_whitened, const VectorRef& command,
    const VectorRef& drift, const std::vector<int>& level_bounds, double exact_eigenvalue,
    const MatrixRef& free, const VectorRef& whitened_force);

// What one level of the descent did.
struct LevelStep {
  int kind;          // 0: no direction kept (Z unchanged); 1: took all of the free space; 2: else
  Vector force;      // the level's whitened force (n)
  Matrix free;       // the new Z (kind 2; empty otherwise)
  int free_rank;     // rank of Z while it is an orthogonal projector, −1 once it is not
  int rank;          // directions controlled (fraction at least one half)
  int dropped;       // directions uncontrollable (rank blend below one half)
  double smallest;   // smallest normalized singular value (0 for a level that filled Z)
};

// One level of the descent (`PrioritizedController._descend`'s level body). `free` of zero size
// stands for Z = I; `activation` of zero size for every row fully active; `free_rank` −1 for a Z
// that is no orthogonal projector.
LevelStep descend_level(const MatrixRef& jacobian, const MatrixRef& whitening,
                        const VectorRef& command, const VectorRef& drift,
                        const VectorRef& activation, const std::vector<int>& segment_bounds,
                        const std::vector<double>& segment_factors,
                        const VectorRef& whitened_force, const VectorRef& bias_whitened,
                        const MatrixRef& free, int free_rank, bool compensated,
                        const Band& band);

// The same, from the level's whitened rows and scale.
LevelStep descend_level(const WhitenedRows& rows, const VectorRef& command,
                        const VectorRef& drift, const VectorRef& activation,
                        const VectorRef& whitened_force, const VectorRef& bias_whitened,
                        const MatrixRef& free, int free_rank, bool compensated,
                        const Band& band);

// The supports' least weighted-norm wrench f = D (J_bᵀ D)ᵀ (J_bᵀ D² J_b)⁻¹ Γ_b, from the supports'
// base columns J_b (k x b), the metric D (k) and Γ_b (b); false when J_b is rank deficient.
std::tuple<bool, Vector> least_norm_wrench(const MatrixRef& base_columns, const VectorRef& metric,
                                           const VectorRef& base_force);

// Indices into q or v (numpy's int64), of any stride.
using Indices = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 1>;
using IndicesRef = Eigen::Ref<const Indices, 0, AnyStride>;

// The joints' acceleration bounds (`wbcspec.control.bounds.JointBounds.acceleration_bounds`):
// per bounded joint (q at q_indices, v and A_ii and h_i at v_indices) the (lower, upper) q̈ that
// keep it inside [lower, upper] (the margins applied) and below max_speed, braking with
// braking_fraction of the torque its bias leaves it, at most max_braking, looking one period ahead.
std::tuple<Vector, Vector> joint_acceleration_bounds(
    const VectorRef& q, const VectorRef& v, const MatrixRef& mass_matrix, const VectorRef& bias,
    const IndicesRef& q_indices, const IndicesRef& v_indices, const VectorRef& lower,
    const VectorRef& upper, const VectorRef& max_speed, const VectorRef& torque_limits,
    double period, double braking_fraction, double max_braking);

// Whether the paper's torque breaks a bound: a torque limit (beyond 1e-9 of it), or a bounded
// joint's acceleration v̇_i = (W (ũ − h̃))_i outside [lower_i, upper_i].
bool breaks_bounds(const VectorRef& commanded, const VectorRef& limits,
                   const MatrixRef& whitening, const IndicesRef& v_indices,
                   const VectorRef& whitened_total, const VectorRef& bias_whitened,
                   const VectorRef& lower, const VectorRef& upper);

// The bounds check of one controller, its constant arrays held once: `joint_acceleration_bounds`
// at the state, then `breaks_bounds` of the paper's torque against them and the torque limits,
// in one call per tick (the arrays' conversions cost more than the check).
class BoundsCheck {
 public:
  BoundsCheck(Indices q_indices, Indices v_indices, Vector lower, Vector upper, Vector max_speed,
              Vector joint_torque_limits, double period, double braking_fraction,
              double max_braking, Vector limits);
  bool breaks(const VectorRef& q, const VectorRef& v, const MatrixRef& mass_matrix,
              const VectorRef& bias, const VectorRef& commanded, const MatrixRef& whitening,
              const VectorRef& whitened_total, const VectorRef& bias_whitened) const;

 private:
  Indices q_indices_, v_indices_;
  Vector lower_, upper_, max_speed_, joint_torque_limits_;
  double period_, braking_fraction_, max_braking_;
  Vector limits_;
};

}  // namespace wbcspec

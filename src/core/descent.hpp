// The whole descent of one tick in Eigen: the compiled twin of `Hierarchy.solve` in
// wbcspec/control/descent.py (the numpy reference: the math, the blends and their guarantees are
// in that module's notes). Python evaluates the behaviors once per tick and gives each level its
// candidate rows (`DescentStack::set_level`); the stacking under the blend decisions
// (`stack_level` and `decide_rows` of wbcspec/control/stacking.py), the blends' branches, the
// leading exact levels and the level-by-level steps then run here, in one call.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <tuple>
#include <utility>
#include <vector>

#include "kernels.hpp"

namespace wbcspec {

// What a tick's descent gives the controller.
struct DescentResult {
  Matrix level_forces;  // per level (n x levels) its whitened force Wᵀ Γ_k
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> counts;  // per level dim, rank, dropped
  Vector smallest;        // per level its smallest normalized σ
  Vector free_force;      // the free space's whitened force
  int stacks = 1;         // the stacks descended (2^m for m blends)
  Matrix level_torques;   // A W times level_forces: per level its generalized force Γ_k
  Vector generalized;     // Γ = Σ Γ_k + A W (free force)
  Vector whitened_total;  // Wᵀ Γ
  Vector bias_whitened;   // h̃ = Wᵀ h
  Vector free_target;     // (A W)ᵀ (−K_d v) + h̃: what the free space is driven to
};

class DescentStack {
 public:
  // `compensated`: per level whether it compensates the levels above (eq. 19; else eq. 28);
  // `rows_alone`: per level whether each row is scaled on its own (`Level.rows_scaled_alone`).
  DescentStack(int nv, const Band& band, bool leading_together, std::vector<bool> compensated,
               std::vector<bool> rows_alone, int max_blends);

  // The level's candidate rows at this tick: its behaviors whose schedule activation is above
  // zero, in the level's order, each with its rows' count, √weight, schedule activation and
  // per row its activation (1 for a behavior without row activations; none given: all 1).
  void set_level(int index, Matrix jacobian, Vector drift, Vector command, Vector activation,
                 std::vector<int> behavior_rows, std::vector<double> sqrt_weights,
                 std::vector<double> scheduled);

  // What the shortcuts took since the stack was made: (levels solved as leading exact levels,
  // of those below a blend, levels that took all of the free space by one Cholesky factorization).
  std::tuple<long, long, long> shortcuts() const {
    return {leading_levels_, leading_in_branch_, fills_};
  }

  // Every level's outcome and the free space's force (`Hierarchy.solve`) at the state's
  // W = L⁻ᵀ, A W = L, bias h and velocity v, the free space damped by `damping` [1/s]; and the
  // products the controller makes of them (`PrioritizedController.compute`).
  DescentResult solve(const MatrixRef& whitening, const MatrixRef& mass_whitening,
                      const VectorRef& bias, const VectorRef& velocity, double damping);

 private:
  // A level's acting rows under some blend decisions (`StackedLevel`).
  struct Stacked {
    Matrix jacobian;
    Vector drift, command;
    Vector activation;  // empty: every row fully active
    std::vector<int> segment_bounds;
    std::vector<double> segment_factors;
    // J̃ = J W and Ŝ, at the tick's W: every branch through the level reads them.
    WhitenedRows rows;
  };
  using StackedPtr = std::shared_ptr<const Stacked>;
  struct Level {
    Matrix jacobian;
    Vector drift, command, activation;
    std::vector<int> behavior_rows;
    std::vector<double> sqrt_weights, scheduled;
    // No partial schedule and no row in its ramp: the stack is the same under every decision,
    // made once per tick (on first use; none when the level has no acting row).
    bool undecided_free = false;
    bool stacked_once = false;
    StackedPtr stacked;
  };
  // Blend decisions: (key, fully active); a key is a behavior's schedule or one of its rows.
  using Choices = std::vector<std::pair<std::int64_t, bool>>;
  struct Blend {
    std::int64_t key;
    double activation;
  };
  struct Carried {
    Matrix free;    // empty: Z = I
    int free_rank;  // −1: Z no orthogonal projector
    Vector whitened_force;
  };
  struct Outcome {
    int dim = 0, rank = 0, dropped = 0;
    double smallest = 0.0;
    Vector force;
  };
  struct Descent {
    std::vector<Outcome> outcomes;
    Vector free_force;
  };

  // The stacked level, or the first undecided blend it needs (`stack_level`); nullopt and no
  // blend for a level with no acting row. A level that no decision concerns is stacked once.
  std::pair<StackedPtr, std::optional<Blend>> stack(int index, const Choices& choices);
  std::pair<StackedPtr, std::optional<Blend>> stack_decided(int index,
                                                            const Choices& choices) const;
  Descent descend(int start, Carried carried, const Choices& choices);
  // The leading exact levels from `start`, when Z = I (`Hierarchy.exact_leading_levels`):
  // (the first level not done, their outcomes, what they leave); nullopt when none is.
  std::optional<std::tuple<int, std::vector<Outcome>, Carried>> leading(int start,
                                                                        const Carried& carried,
                                                                        const Choices& choices);
  std::pair<Outcome, Carried> step(int index, const Stacked& stacked, const Carried& carried);
  Outcome empty() const;

  int nv_;
  Band band_;
  bool leading_together_;
  std::vector<bool> compensated_, rows_alone_;
  int max_blends_;
  std::vector<Level> levels_;
  int stacks_ = 0;  // the stacks descended at this tick
  long leading_levels_ = 0, leading_in_branch_ = 0, fills_ = 0;
  // The tick's state (set by `solve`).
  Matrix whitening_;
  bool upper_ = false;  // W upper triangular (`upper_triangular`)
  Vector bias_whitened_, free_target_;
};

}  // namespace wbcspec

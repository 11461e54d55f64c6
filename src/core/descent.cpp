// The whole descent of one tick (see descent.hpp). Each step mirrors the reference's in
// wbcspec/control/descent.py and stacking.py, in the same order and with the same decisions, so
// that the torques agree with it to rounding (tests/test_core.py).
#include "descent.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace wbcspec {

namespace {

// A blend's key: a behavior's schedule (row −1) or one of its barrier rows, within its level.
std::int64_t blend_key(int level, int behavior, int row) {
  return (static_cast<std::int64_t>(level) << 40) | (static_cast<std::int64_t>(behavior) << 20) |
         static_cast<std::int64_t>(row + 1);
}

// The decision on `key` in `choices`: 1 fully active, 0 absent, −1 undecided.
int decision(const std::vector<std::pair<std::int64_t, bool>>& choices, std::int64_t key) {
  for (const auto& [decided, value] : choices)
    if (decided == key) return value ? 1 : 0;
  return -1;
}

}  // namespace

DescentStack::DescentStack(int nv, const Band& band, bool leading_together,
                           std::vector<bool> compensated, std::vector<bool> rows_alone,
                           int max_blends)
    : nv_(nv),
      band_(band),
      leading_together_(leading_together),
      compensated_(std::move(compensated)),
      rows_alone_(std::move(rows_alone)),
      max_blends_(max_blends),
      levels_(compensated_.size()) {}

void DescentStack::set_level(int index, Matrix jacobian, Vector drift, Vector command,
                             Vector activation, std::vector<int> behavior_rows,
                             std::vector<double> sqrt_weights, std::vector<double> scheduled) {
  Level& level = levels_.at(static_cast<std::size_t>(index));
  // Inconsistent sizes would read past the arrays: refused (a ValueError in Python).
  const Eigen::Index rows = command.size();
  long counted = 0;
  for (const int count : behavior_rows) counted += count;
  if (jacobian.rows() != rows || jacobian.cols() != nv_ || drift.size() != rows ||
      (activation.size() != 0 && activation.size() != rows) || counted != rows ||
      sqrt_weights.size() != behavior_rows.size() || scheduled.size() != behavior_rows.size())
    throw std::invalid_argument("DescentStack.set_level: inconsistent sizes of level " +
                                std::to_string(index));
  level.jacobian = std::move(jacobian);
  level.drift = std::move(drift);
  level.command = std::move(command);
  // No activations given: every row fully active.
  level.activation = activation.size() == 0 && level.command.size() != 0
                         ? Vector(Vector::Ones(level.command.size()))
                         : std::move(activation);
  level.behavior_rows = std::move(behavior_rows);
  level.sqrt_weights = std::move(sqrt_weights);
  level.scheduled = std::move(scheduled);
  level.undecided_free =
      std::all_of(level.scheduled.begin(), level.scheduled.end(),
                  [](double a) { return a >= 1.0; }) &&
      (level.activation.array() <= 0.0 || level.activation.array() >= 1.0).all();
  level.stacked_once = false;
  level.stacked.reset();
}

std::pair<DescentStack::StackedPtr, std::optional<DescentStack::Blend>> DescentStack::stack(
    int index, const Choices& choices) {
  Level& level = levels_[static_cast<std::size_t>(index)];
  if (!level.undecided_free) return stack_decided(index, choices);
  if (!level.stacked_once) {
    level.stacked = stack_decided(index, choices).first;
    level.stacked_once = true;
  }
  return {level.stacked, std::nullopt};
}

std::pair<DescentStack::StackedPtr, std::optional<DescentStack::Blend>>
DescentStack::stack_decided(int index, const Choices& choices) const {
  const Level& level = levels_[static_cast<std::size_t>(index)];
  const bool may_blend = static_cast<int>(choices.size()) < max_blends_;
  // Per acting behavior: its kept rows (indices into the level's), their activations, whether
  // any is partial, and its √weight.
  struct Group {
    std::vector<int> rows;
    Vector activation;
    bool partial;
    double sqrt_weight;
  };
  std::vector<Group> groups;
  int first = 0;
  for (std::size_t b = 0; b < level.behavior_rows.size(); ++b) {
    const int count = level.behavior_rows[b], start = first;
    first += count;
    const double scheduled = level.scheduled[b];
    // A partial schedule is blended, or, beyond the blends allowed, enters by soft removal.
    double soft_schedule = 1.0;
    if (scheduled < 1.0) {
      const int choice = decision(choices, blend_key(index, static_cast<int>(b), -1));
      if (choice < 0 && may_blend)
        return {nullptr, Blend{blend_key(index, static_cast<int>(b), -1), scheduled}};
      if (choice == 0) continue;
      if (choice < 0) soft_schedule = scheduled;
    }
    // The barrier rows in their ramp, as decided (`decide_rows`).
    Vector activation = level.activation.segment(start, count);
    for (int row = 0; row < count; ++row) {
      const double a = activation[row];
      if (!(a > 0.0 && a < 1.0)) continue;
      const int choice = decision(choices, blend_key(index, static_cast<int>(b), row));
      if (choice < 0) {
        if (may_blend) return {nullptr, Blend{blend_key(index, static_cast<int>(b), row), a}};
        continue;
      }
      activation[row] = choice ? 1.0 : 0.0;
    }
    bool partial = count > 0 && activation.minCoeff() < 1.0;
    if (soft_schedule < 1.0) {
      activation = partial ? Vector(soft_schedule * activation)
                           : Vector(Vector::Constant(count, soft_schedule));
      partial = true;
    }
    Group group{{}, Vector(), partial, level.sqrt_weights[b]};
    if (partial) {
      // Rows of zero activation are left out; the rest, all fully active, are no partial rows.
      std::vector<double> kept;
      for (int row = 0; row < count; ++row) {
        if (activation[row] > 0.0) {
          group.rows.push_back(start + row);
          kept.push_back(activation[row]);
        }
      }
      if (group.rows.empty()) continue;
      group.activation = Eigen::Map<const Vector>(kept.data(), static_cast<Eigen::Index>(kept.size()));
      if (group.activation.minCoeff() >= 1.0) group.partial = false;
    } else {
      for (int row = 0; row < count; ++row) group.rows.push_back(start + row);
    }
    groups.push_back(std::move(group));
  }
  if (groups.empty()) return {nullptr, std::nullopt};
  auto made = std::make_shared<Stacked>();
  Stacked& stacked = *made;
  int rows = 0;
  bool any_partial = false;
  for (const Group& group : groups) {
    rows += static_cast<int>(group.rows.size());
    any_partial = any_partial || group.partial;
  }
  stacked.jacobian.resize(rows, level.jacobian.cols());
  stacked.drift.resize(rows);
  stacked.command.resize(rows);
  if (any_partial) stacked.activation.resize(rows);
  int row = 0;
  double largest = 0.0;
  for (const Group& group : groups) largest = std::max(largest, group.sqrt_weight);
  const bool single = groups.size() == 1 && !rows_alone_[static_cast<std::size_t>(index)];
  stacked.segment_bounds.push_back(0);
  for (const Group& group : groups) {
    const int begin = row;
    for (std::size_t k = 0; k < group.rows.size(); ++k, ++row) {
      const int source = group.rows[k];
      stacked.jacobian.row(row) = level.jacobian.row(source);
      stacked.drift[row] = level.drift[source];
      stacked.command[row] = level.command[source];
      if (any_partial) stacked.activation[row] = group.partial ? group.activation[k] : 1.0;
    }
    // `segment_factors`: a lone behavior's factor is 1 (0 at zero weight), else √w / max √w.
    const double factor = single ? (group.sqrt_weight > 0.0 ? 1.0 : 0.0)
                                 : (group.sqrt_weight > 0.0 ? group.sqrt_weight / largest : 0.0);
    if (rows_alone_[static_cast<std::size_t>(index)]) {
      for (int r = begin; r < row; ++r) {
        stacked.segment_bounds.push_back(r + 1);
        stacked.segment_factors.push_back(factor);
      }
    } else {
      stacked.segment_bounds.push_back(row);
      stacked.segment_factors.push_back(factor);
    }
  }
  stacked.rows.whitened = whiten_rows(stacked.jacobian, whitening_, upper_);
  stacked.rows.scale =
      row_scale(stacked.rows.whitened, stacked.segment_bounds, stacked.segment_factors);
  return {std::move(made), std::nullopt};
}

DescentStack::Outcome DescentStack::empty() const {
  Outcome outcome;
  outcome.force = Vector::Zero(nv_);
  return outcome;
}

std::optional<std::tuple<int, std::vector<DescentStack::Outcome>, DescentStack::Carried>>
DescentStack::leading(int start, const Carried& carried, const Choices& choices) {
  // From Z = I, or from the orthogonal projector the levels above left (its rank known).
  if (carried.free_rank <= 0) return std::nullopt;
  const bool above = carried.free.size() != 0;
  std::vector<StackedPtr> stacks;
  std::vector<int> indices;
  std::vector<int> empty_levels;
  int rows = 0;
  const int count = static_cast<int>(levels_.size());
  for (int index = start; index < count; ++index) {
    auto [stacked, blending] = stack(index, choices);
    if (!stacked && !blending) {
      empty_levels.push_back(index);
      continue;
    }
    if (blending || !stacked || stacked->activation.size() != 0) break;
    rows += static_cast<int>(stacked->command.size());
    if (rows > carried.free_rank) break;
    stacks.push_back(std::move(stacked));
    indices.push_back(index);
  }
  if (stacks.empty()) return std::nullopt;
  rows = 0;
  for (const StackedPtr& stacked : stacks) rows += static_cast<int>(stacked->command.size());
  // The levels' whitened rows and scales, stacked (a behavior's scale is its level's).
  WhitenedRows together{Matrix(rows, nv_), Vector(rows)};
  Vector command(rows), drift(rows);
  std::vector<int> level_bounds{0};
  rows = 0;
  for (const StackedPtr& pointer : stacks) {
    const Stacked& stacked = *pointer;
    const auto size = stacked.command.size();
    together.whitened.middleRows(rows, size) = stacked.rows.whitened;
    together.scale.segment(rows, size) = stacked.rows.scale;
    command.segment(rows, size) = stacked.command;
    drift.segment(rows, size) = stacked.drift;
    rows += static_cast<int>(size);
    level_bounds.push_back(rows);
  }
  auto [done, forces, free, smallest] =
      exact_leading_levels(together, bias_whitened_, command, drift, level_bounds, band_.exact,
                           carried.free, above ? carried.whitened_force : Vector());
  if (done == 0) return std::nullopt;
  const int end = indices[static_cast<std::size_t>(done - 1)] + 1;
  leading_levels_ += end - start;
  leading_in_branch_ += start > 0;
  std::vector<Outcome> outcomes;
  std::size_t next = 0;
  for (int index = start; index < end; ++index) {
    if (next < static_cast<std::size_t>(done) && indices[next] == index) {
      Outcome outcome;
      outcome.dim = outcome.rank = static_cast<int>(stacks[next]->command.size());
      outcome.smallest = smallest[static_cast<Eigen::Index>(next)];
      outcome.force = forces.col(static_cast<Eigen::Index>(next));
      outcomes.push_back(std::move(outcome));
      ++next;
    } else {
      outcomes.push_back(empty());
    }
  }
  Vector force = forces.col(0);
  for (int column = 1; column < done; ++column) force += forces.col(column);
  if (above) force = carried.whitened_force + force;
  Carried left{std::move(free), carried.free_rank - level_bounds[static_cast<std::size_t>(done)],
               std::move(force)};
  return std::make_tuple(end, std::move(outcomes), std::move(left));
}

std::pair<DescentStack::Outcome, DescentStack::Carried> DescentStack::step(
    int index, const Stacked& stacked, const Carried& carried) {
  Outcome outcome;
  const int dim = static_cast<int>(stacked.command.size());
  outcome.dim = dim;
  if (carried.free_rank == 0) {
    // The levels above have taken every direction.
    outcome.dropped = dim;
    outcome.force = Vector::Zero(nv_);
    return {std::move(outcome), carried};
  }
  LevelStep level = descend_level(
      stacked.rows, stacked.command, stacked.drift, stacked.activation, carried.whitened_force,
      bias_whitened_, carried.free, carried.free_rank,
      compensated_[static_cast<std::size_t>(index)], band_);
  outcome.rank = level.rank;
  outcome.dropped = level.dropped;
  outcome.smallest = level.smallest;
  if (level.kind == 0) {
    outcome.force = Vector::Zero(nv_);
    return {std::move(outcome), carried};
  }
  Carried left{Matrix(), 0, carried.whitened_force + level.force};
  if (level.kind == 1) {
    ++fills_;
    left.free = Matrix::Zero(nv_, nv_);
  } else {
    left.free = std::move(level.free);
    left.free_rank = level.free_rank < 0 ? -1 : level.free_rank;
  }
  outcome.force = std::move(level.force);
  return {std::move(outcome), std::move(left)};
}

DescentStack::Descent DescentStack::descend(int start, Carried carried, const Choices& choices) {
  Descent descent;
  if (leading_together_) {
    if (auto done = leading(start, carried, choices)) {
      auto& [end, outcomes, left] = *done;
      descent.outcomes = std::move(outcomes);
      start = end;
      carried = std::move(left);
    }
  }
  const int count = static_cast<int>(levels_.size());
  for (int index = start; index < count; ++index) {
    auto [stacked, blending] = stack(index, choices);
    if (blending) {
      // Γ(a) = (1 − a) Γ(stack without it) + a Γ(stack with it fully active).
      const double a = blending->activation;
      Choices absent_choices = choices, present_choices = choices;
      absent_choices.emplace_back(blending->key, false);
      present_choices.emplace_back(blending->key, true);
      Descent absent = descend(index, carried, absent_choices);
      Descent present = descend(index, carried, present_choices);
      for (std::size_t i = 0; i < present.outcomes.size(); ++i) {
        Outcome& with_it = present.outcomes[i];
        with_it.force = with_it.force * a + (1.0 - a) * absent.outcomes[i].force;
        descent.outcomes.push_back(std::move(with_it));
      }
      descent.free_force = a * present.free_force + (1.0 - a) * absent.free_force;
      return descent;
    }
    if (!stacked) {
      descent.outcomes.push_back(empty());
      continue;
    }
    auto [outcome, left] = step(index, *stacked, carried);
    descent.outcomes.push_back(std::move(outcome));
    carried = std::move(left);
  }
  ++stacks_;
  // What no level controls: Z Zᵀ (ũ_free − ũ) in the space the levels leave.
  if (carried.free_rank == 0) {
    descent.free_force = Vector::Zero(nv_);
  } else {
    const Vector remainder = free_target_ - carried.whitened_force;
    descent.free_force = carried.free.size() == 0
                             ? remainder
                             : Vector(carried.free * (carried.free.transpose() * remainder));
  }
  return descent;
}

DescentResult DescentStack::solve(const MatrixRef& whitening, const MatrixRef& mass_whitening,
                                  const VectorRef& bias, const VectorRef& velocity,
                                  double damping) {
  const Eigen::Index n = nv_;
  if (whitening.rows() != n || whitening.cols() != n || mass_whitening.rows() != n ||
      mass_whitening.cols() != n || bias.size() != n || velocity.size() != n)
    throw std::invalid_argument("DescentStack.solve: inconsistent sizes");
  whitening_ = whitening;
  upper_ = upper_triangular(whitening_);
  DescentResult result;
  result.bias_whitened.noalias() = whitening_.transpose() * bias;
  result.free_target.noalias() = mass_whitening.transpose() * (-damping * velocity);
  result.free_target += result.bias_whitened;
  bias_whitened_ = result.bias_whitened;
  free_target_ = result.free_target;
  stacks_ = 0;
  Descent descent = descend(0, Carried{Matrix(), nv_, Vector::Zero(nv_)}, {});
  const auto count = static_cast<Eigen::Index>(descent.outcomes.size());
  result.level_forces.resize(n, count);
  result.counts.resize(count, 3);
  result.smallest.resize(count);
  for (Eigen::Index i = 0; i < count; ++i) {
    const Outcome& outcome = descent.outcomes[static_cast<std::size_t>(i)];
    result.level_forces.col(i) = outcome.force;
    result.counts.row(i) << outcome.dim, outcome.rank, outcome.dropped;
    result.smallest[i] = outcome.smallest;
  }
  result.free_force = std::move(descent.free_force);
  result.stacks = stacks_;
  result.level_torques.noalias() = mass_whitening * result.level_forces;
  // The levels' sums column after column, as numpy's and Python's sums of a few columns add
  // them: the free space's remainder Γ − Σ Γ_k is then its own force to rounding.
  result.generalized = Vector::Zero(n);
  result.whitened_total = Vector::Zero(n);
  for (Eigen::Index i = 0; i < count; ++i) {
    result.generalized += result.level_torques.col(i);
    result.whitened_total += result.level_forces.col(i);
  }
  result.generalized.noalias() += mass_whitening * result.free_force;
  result.whitened_total += result.free_force;
  return result;
}

}  // namespace wbcspec

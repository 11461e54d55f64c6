// The behaviors' command in Eigen: the compiled twin of `Task.command` and
// `Task.compute_potential` (wbcspec/tasks/base.py, the reference; the math and units are in that
// module's notes).
#pragma once

#include <tuple>
#include <vector>

#include "kernels.hpp"

namespace wbcspec {

// Rows [start, stop) whose desired velocity is bounded together at `limit` in the norm of order
// `order` (2 or ∞), the task's unit per second (`Task.speed_groups`).
using SpeedGroup = std::tuple<int, int, double, double>;

// (F*, U): F* = ẍ_ref + K_p e + K_d (ẋ_ref − ẋ), the desired velocity ẋ_d = ẋ_ref + (K_p / K_d) e
// of each speed group scaled to at most its limit (ν = min(1, V_max / ‖ẋ_d‖),
// F* = ν² ẍ_ref + K_d (ν ẋ_d − ẋ) on its rows), and U = ½ K_p ‖e‖². ẋ_ref and ẍ_ref of size 0:
// a set-point (no feed-forward). The operations are the reference's, in its order.
std::tuple<Vector, double> task_command(const VectorRef& error, const VectorRef& velocity,
                                        const VectorRef& velocity_reference,
                                        const VectorRef& acceleration_reference,
                                        double stiffness, double damping,
                                        const std::vector<SpeedGroup>& groups);

}  // namespace wbcspec

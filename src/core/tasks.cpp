#include "tasks.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace wbcspec {

std::tuple<Vector, double> task_command(const VectorRef& error, const VectorRef& velocity,
                                        const VectorRef& velocity_reference,
                                        const VectorRef& acceleration_reference,
                                        double stiffness, double damping,
                                        const std::vector<SpeedGroup>& groups) {
  const Eigen::Index m = error.size();
  const bool reference = velocity_reference.size() != 0;
  if (velocity.size() != m || (reference && (velocity_reference.size() != m ||
                                             acceleration_reference.size() != m)))
    throw std::invalid_argument("task_command: inconsistent sizes");
  Vector command(m);
  if (reference) {
    command = (acceleration_reference + stiffness * error) +
              damping * (velocity_reference - velocity);
  } else {
    command = stiffness * error - damping * velocity;
  }
  const double potential = 0.5 * stiffness * error.squaredNorm();
  if (groups.empty()) return {std::move(command), potential};
  Vector desired = (stiffness / damping) * error;
  if (reference) desired += velocity_reference;
  for (const auto& [start, stop, limit, order] : groups) {
    if (start < 0 || stop > m || start > stop)
      throw std::invalid_argument("task_command: a speed group outside the rows");
    const Eigen::Index rows = stop - start;
    const auto part = desired.segment(start, rows);
    const double speed = std::isinf(order) ? (rows ? part.cwiseAbs().maxCoeff() : 0.0)
                                           : std::sqrt(part.squaredNorm());
    if (speed <= limit) continue;
    const double scale = limit / speed;
    // A trajectory followed ν times as fast has ν² its acceleration.
    if (reference) {
      command.segment(start, rows) =
          scale * scale * acceleration_reference.segment(start, rows) +
          damping * (scale * part - velocity.segment(start, rows));
    } else {
      command.segment(start, rows) = damping * (scale * part - velocity.segment(start, rows));
    }
  }
  return {std::move(command), potential};
}

}  // namespace wbcspec

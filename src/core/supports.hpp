// The supports in Eigen: the compiled twins of `SupportSplit._level_directions`
// (wbcspec/control/supports.py) and of the support polygon's margin (wbcspec/control/soles.py),
// the numpy references; the math is in their docstrings and the modules' notes.
#pragma once

#include <tuple>
#include <vector>

#include "kernels.hpp"

namespace wbcspec {

// Per level (the supports first) Q_k, orthonormal whitened directions (rows) of its own rows
// J_k W, orthogonal to those of the supports and of every level above it, and its force map
// A W Q_kᵀ (n x r_k), from the state's W and A W. A level with no rows (zero of them in `jacobians`) or no direction left
// gets empty matrices; level 0's are returned like the others (the caller drops them).
std::tuple<std::vector<Matrix>, std::vector<Matrix>> level_directions(
    const MatrixRef& whitening, const MatrixRef& mass_whitening,
    const std::vector<Matrix>& jacobians);

// The signed distance [m] of a ground point to the nearest edge line of the support polygon, the
// convex hull of the 2D `points` (k x 2, any further columns ignored) rounded to a nanometre
// (> 0 inside): `polygon_margin(support_polygon(points), point)` of
// wbcspec/control/soles.py, the reference, by the same monotone chain; NaN when the hull has no
// area.
double support_margin(const MatrixRef& points, const VectorRef& point);

}  // namespace wbcspec

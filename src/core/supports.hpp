// The supports' giving way in Eigen: the compiled twin of
// `SupportSplit._level_directions` (wbcspec/control/supports.py, the numpy reference; the math is
// in its docstring and the module's notes).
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

}  // namespace wbcspec

// Python bindings of the numeric core (wbcspec._core); the numpy twins are in wbcspec/core.py.
#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include "descent.hpp"

#include "kernels.hpp"
#ifdef WBCSPEC_WITH_PINOCCHIO
#include "model_state.hpp"
#endif
#include "supports.hpp"
#include "tasks.hpp"

namespace nb = nanobind;
using namespace nb::literals;

NB_MODULE(_core, module) {
  module.doc() = "The controller's numeric core in Eigen; wbcspec.core has the numpy reference.";

  nb::class_<wbcspec::Band>(module, "Band")
      .def(nb::init<double, double, double, double, double>(), "low"_a, "high"_a, "midpoint"_a,
           "floor"_a, "exact"_a)
      .def_ro("low", &wbcspec::Band::low)
      .def_ro("high", &wbcspec::Band::high)
      .def_ro("midpoint", &wbcspec::Band::midpoint)
      .def_ro("floor", &wbcspec::Band::floor)
      .def_ro("exact", &wbcspec::Band::exact);

  module.def("whiten", &wbcspec::whiten, "mass_matrix"_a);
  using ExactLeading = std::tuple<int, wbcspec::Matrix, wbcspec::Matrix, wbcspec::Vector> (*)(
      const wbcspec::MatrixRef&, const wbcspec::MatrixRef&, const wbcspec::VectorRef&,
      const wbcspec::VectorRef&, const wbcspec::VectorRef&, const std::vector<int>&,
      const std::vector<double>&, const std::vector<int>&, double, const wbcspec::MatrixRef&,
      const wbcspec::VectorRef&);
  module.def("exact_leading_levels", static_cast<ExactLeading>(&wbcspec::exact_leading_levels),
             "jacobian"_a, "whitening"_a,
             "bias_whitened"_a, "command"_a, "drift"_a, "segment_bounds"_a, "segment_factors"_a,
             "level_bounds"_a, "exact_eigenvalue"_a, "free"_a, "whitened_force"_a);
  module.def(
      "descend_level",
      [](const wbcspec::MatrixRef& jacobian, const wbcspec::MatrixRef& whitening,
         const wbcspec::VectorRef& command, const wbcspec::VectorRef& drift,
         const wbcspec::VectorRef& activation, const std::vector<int>& segment_bounds,
         const std::vector<double>& segment_factors, const wbcspec::VectorRef& whitened_force,
         const wbcspec::VectorRef& bias_whitened, const wbcspec::MatrixRef& free, int free_rank,
         bool compensated, const wbcspec::Band& band) {
        wbcspec::LevelStep step = wbcspec::descend_level(
            jacobian, whitening, command, drift, activation, segment_bounds, segment_factors,
            whitened_force, bias_whitened, free, free_rank, compensated, band);
        return nb::make_tuple(step.kind, std::move(step.force), std::move(step.free),
                              step.free_rank, step.rank, step.dropped, step.smallest);
      },
      "jacobian"_a, "whitening"_a, "command"_a, "drift"_a, "activation"_a, "segment_bounds"_a,
      "segment_factors"_a, "whitened_force"_a, "bias_whitened"_a, "free"_a, "free_rank"_a,
      "compensated"_a, "band"_a);
  module.def("joint_acceleration_bounds", &wbcspec::joint_acceleration_bounds, "q"_a, "v"_a,
             "mass_matrix"_a, "bias"_a, "q_indices"_a, "v_indices"_a, "lower"_a, "upper"_a,
             "max_speed"_a, "torque_limits"_a, "period"_a, "braking_fraction"_a,
             "max_braking"_a);
  module.def("breaks_bounds", &wbcspec::breaks_bounds, "commanded"_a, "limits"_a, "whitening"_a,
             "v_indices"_a, "whitened_total"_a, "bias_whitened"_a, "lower"_a, "upper"_a);
  nb::class_<wbcspec::BoundsCheck>(module, "BoundsCheck")
      .def(nb::init<wbcspec::Indices, wbcspec::Indices, wbcspec::Vector, wbcspec::Vector,
                    wbcspec::Vector, wbcspec::Vector, double, double, double, wbcspec::Vector>(),
           "q_indices"_a, "v_indices"_a, "lower"_a, "upper"_a, "max_speed"_a,
           "joint_torque_limits"_a, "period"_a, "braking_fraction"_a, "max_braking"_a,
           "limits"_a)
      .def("breaks", &wbcspec::BoundsCheck::breaks, "q"_a, "v"_a, "mass_matrix"_a, "bias"_a,
           "commanded"_a, "whitening"_a, "whitened_total"_a, "bias_whitened"_a);
  module.def("least_norm_wrench", &wbcspec::least_norm_wrench, "base_columns"_a, "metric"_a,
             "base_force"_a);
  module.def("level_directions", &wbcspec::level_directions, "whitening"_a, "mass_whitening"_a,
             "jacobians"_a);
  nb::class_<wbcspec::DescentStack>(module, "DescentStack")
      .def(nb::init<int, const wbcspec::Band&, bool, std::vector<bool>, std::vector<bool>, int>(),
           "nv"_a, "band"_a, "leading_together"_a, "compensated"_a, "rows_alone"_a,
           "max_blends"_a)
      .def("set_level", &wbcspec::DescentStack::set_level, "index"_a, "jacobian"_a, "drift"_a,
           "command"_a, "activation"_a, "behavior_rows"_a, "sqrt_weights"_a, "scheduled"_a)
      .def_prop_ro("shortcuts", &wbcspec::DescentStack::shortcuts)
      .def(
          "solve",
          [](wbcspec::DescentStack& stack, const wbcspec::MatrixRef& whitening,
             const wbcspec::MatrixRef& mass_whitening, const wbcspec::VectorRef& bias,
             const wbcspec::VectorRef& velocity, double damping) {
            wbcspec::DescentResult r =
                stack.solve(whitening, mass_whitening, bias, velocity, damping);
            // One array for the tick's vectors and matrices, columns [level forces | level
            // torques | free force | Γ | Wᵀ Γ | h̃ | free target] (wbcspec.control.descent
            // takes views of it): nanobind makes each returned array through numpy's buffer
            // protocol, about a microsecond apiece.
            const Eigen::Index n = r.free_force.size(), levels = r.level_forces.cols();
            // Column-major: each column a contiguous vector.
            Eigen::MatrixXd packed(n, 2 * levels + 5);
            packed.leftCols(levels) = r.level_forces;
            packed.middleCols(levels, levels) = r.level_torques;
            packed.col(2 * levels) = r.free_force;
            packed.col(2 * levels + 1) = r.generalized;
            packed.col(2 * levels + 2) = r.whitened_total;
            packed.col(2 * levels + 3) = r.bias_whitened;
            packed.col(2 * levels + 4) = r.free_target;
            nb::list counts, smallest;
            for (Eigen::Index k = 0; k < levels; ++k) {
              counts.append(nb::make_tuple(r.counts(k, 0), r.counts(k, 1), r.counts(k, 2)));
              smallest.append(r.smallest(k));
            }
            return nb::make_tuple(std::move(packed), counts, smallest, r.stacks);
          },
          "whitening"_a, "mass_whitening"_a, "bias"_a, "velocity"_a, "damping"_a);
  module.def("task_command", &wbcspec::task_command, "error"_a, "velocity"_a,
             "velocity_reference"_a, "acceleration_reference"_a, "stiffness"_a, "damping"_a,
             "groups"_a);
#ifdef WBCSPEC_WITH_PINOCCHIO
  using wbcspec::ModelDescription;
  nb::class_<ModelDescription>(module, "ModelDescription")
      .def(nb::init<>())
      .def_rw("nq", &ModelDescription::nq)
      .def_rw("nv", &ModelDescription::nv)
      .def_rw("joint_names", &ModelDescription::joint_names)
      .def_rw("joint_types", &ModelDescription::joint_types)
      .def_rw("parents", &ModelDescription::parents)
      .def_rw("q_indices", &ModelDescription::q_indices)
      .def_rw("v_indices", &ModelDescription::v_indices)
      .def_rw("joint_placements", &ModelDescription::joint_placements)
      .def_rw("axes", &ModelDescription::axes)
      .def_rw("inertias", &ModelDescription::inertias)
      .def_rw("armature", &ModelDescription::armature)
      .def_rw("gravity", &ModelDescription::gravity)
      .def_rw("frame_names", &ModelDescription::frame_names)
      .def_rw("frame_joints", &ModelDescription::frame_joints)
      .def_rw("frame_parents", &ModelDescription::frame_parents)
      .def_rw("frame_types", &ModelDescription::frame_types)
      .def_rw("frame_placements", &ModelDescription::frame_placements);
  // One packed vector per call (`ModelState::update`'s layout; wbcspec.state views its parts):
  // nanobind makes each returned array through numpy's buffer protocol, about a microsecond
  // apiece.
  nb::class_<wbcspec::ModelState>(module, "ModelState")
      .def(nb::init<const ModelDescription&, double, const wbcspec::Vector&>(), "description"_a,
           "com_fraction"_a, "com_fixed"_a)
      .def_prop_ro("nq", &wbcspec::ModelState::nq)
      .def_prop_ro("nv", &wbcspec::ModelState::nv)
      .def("track", &wbcspec::ModelState::track, "frame_id"_a)
      .def("frames", &wbcspec::ModelState::frames)
      .def("update", &wbcspec::ModelState::update, "q"_a, "v"_a);
#endif
  module.def("support_margin", &wbcspec::support_margin, "points"_a, "point"_a);
}

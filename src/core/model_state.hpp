// The robot's Pinocchio quantities at a state, computed in C++: the compiled twin of the
// Pinocchio calls of `RobotState.update` (wbcspec/state.py, the reference, which documents the
// quantities, their conventions and units). Pinocchio's algorithms are compiled here from its
// headers (its templates, no link to its library) over a model rebuilt from the Python model's
// arrays, restricted to the joint types `JointType` lists; `RobotState` uses Pinocchio's Python
// bindings for a model with any other joint. This header has no Pinocchio in it, so that the
// bindings do not parse Pinocchio's headers.
#pragma once

#include <memory>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "kernels.hpp"

namespace wbcspec {

// The joint types the compiled model rebuilds (codes shared with wbcspec/state.py).
enum JointType : int {
  kFreeFlyer = 0,
  kRevoluteX = 1,
  kRevoluteY = 2,
  kRevoluteZ = 3,
  kRevoluteUnaligned = 4,
  kPrismaticX = 5,
  kPrismaticY = 6,
  kPrismaticZ = 7,
  kPrismaticUnaligned = 8,
};

// The Python model's description (`wbcspec.state._model_description`): per joint after the
// universe its type, parent, first indices in q and v, placement in its parent [R row-major | p]
// (12) and axis (3, for the unaligned types); per body (the universe's first) its inertia
// [mass | lever (3) | rotational inertia at the lever, row-major (9)]; per frame after the
// universe its name, parent joint and frame, type and placement (12).
struct ModelDescription {
  int nq = 0, nv = 0;
  std::vector<std::string> joint_names;
  std::vector<int> joint_types, parents, q_indices, v_indices;
  Matrix joint_placements, axes, inertias;
  Vector armature, gravity;  // gravity: the spatial [linear; angular] acceleration (6)
  std::vector<std::string> frame_names;
  std::vector<int> frame_joints, frame_parents, frame_types;
  Matrix frame_placements;
};

// What `ModelState::update` gives, packed in one fresh vector per update (the previous state's
// stays as it was; `RobotState` views its parts), row-major matrices:
//   [A (nv x nv, armature included) | W = L⁻ᵀ | A W = L (`whiten`) | b + g (nv) | c (3) | ċ (3)
//    | c̈ at zero joint acceleration (3) | J_c (3 x nv) | the tracked frames]
// the CoM's scaled as `RobotState` scales Pinocchio's (c = fraction c_P + fixed); the frames'
// part (`frames`), k tracked frames in their slots' order:
//   [per frame its [linear; angular] Jacobian (6 x nv) | per frame its velocity (6) | per frame
//    its drift J̇ v (6) | per frame its rotation (3 x 3) | per frame its position (3)]
// in world-aligned axes at the frame's origin.
inline Eigen::Index state_size(Eigen::Index nv) { return 3 * nv * nv + 4 * nv + 9; }
inline Eigen::Index frames_size(Eigen::Index nv, Eigen::Index frames) {
  return frames * (6 * nv + 24);
}

struct ModelStateImpl;  // Pinocchio's model and data (model_state.cpp)

class ModelState {
 public:
  // `com_fraction` and `com_fixed`: the robot's CoM is com_fraction times Pinocchio's (which
  // leaves out a mass welded to the universe) plus com_fixed [m].
  ModelState(const ModelDescription& description, double com_fraction, const Vector& com_fixed);
  ~ModelState();
  ModelState(const ModelState&) = delete;
  ModelState& operator=(const ModelState&) = delete;

  // The frame's slot in the frames' arrays from the next `update` on (its own if tracked).
  int track(int frame_id);
  // Every quantity at (q, v), in one pass: crba, nonLinearEffects, forwardKinematics(q, v, 0),
  // computeJointJacobians, updateFramePlacements, centerOfMass(ACCELERATION),
  // jacobianCenterOfMass, the whitening, and the tracked frames' quantities: (whether A is
  // positive definite, the packed quantities; W and L are zero when it is not).
  std::pair<bool, Vector> update(const VectorRef& q, const VectorRef& v);
  // The tracked frames' part of the packed quantities at the last update's state (after `track`
  // between updates).
  Vector frames();
  int nq() const;
  int nv() const;

 private:
  // The tracked frames' part of the packed quantities, into `out` (frames_size long).
  void write_frames(Eigen::Ref<Vector> out);
  std::unique_ptr<ModelStateImpl> impl_;
  std::vector<int> frame_ids_;
  double com_fraction_;
  Vector com_fixed_;
};

}  // namespace wbcspec

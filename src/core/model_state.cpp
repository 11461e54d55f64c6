// The compiled model's construction and update (see model_state.hpp). Pinocchio's headers are
// parsed here only.
#include "model_state.hpp"

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include <stdexcept>
#include <string>

#include "joint_collection.hpp"

namespace wbcspec {

namespace {

using Collection = JointCollectionTpl<double, 0>;
using Model = pinocchio::ModelTpl<double, 0, JointCollectionTpl>;
using Data = pinocchio::DataTpl<double, 0, JointCollectionTpl>;
using JointModel = pinocchio::JointModelTpl<double, 0, JointCollectionTpl>;

void check(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("ModelState: " + what);
}

JointModel make_joint(int type, const Eigen::Vector3d& axis) {
  switch (type) {
    case kFreeFlyer: return Collection::JointModelFreeFlyer();
    case kRevoluteX: return Collection::JointModelRX();
    case kRevoluteY: return Collection::JointModelRY();
    case kRevoluteZ: return Collection::JointModelRZ();
    case kRevoluteUnaligned: {
      Collection::JointModelRevoluteUnaligned joint;
      joint.axis = axis;  // the Python model's axis as it is (no normalization)
      return joint;
    }
    case kPrismaticX: return Collection::JointModelPX();
    case kPrismaticY: return Collection::JointModelPY();
    case kPrismaticZ: return Collection::JointModelPZ();
    case kPrismaticUnaligned: {
      Collection::JointModelPrismaticUnaligned joint;
      joint.axis = axis;
      return joint;
    }
    default: throw std::invalid_argument("ModelState: unknown joint type " + std::to_string(type));
  }
}

pinocchio::SE3 placement(const Matrix& rows, Eigen::Index row) {
  Eigen::Matrix3d rotation;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) rotation(i, j) = rows(row, 3 * i + j);
  return pinocchio::SE3(rotation, rows.row(row).segment<3>(9).transpose());
}

Model build(const ModelDescription& d) {
  const std::size_t joints = d.joint_types.size();
  check(d.parents.size() == joints && d.q_indices.size() == joints &&
            d.v_indices.size() == joints && d.joint_names.size() == joints &&
            static_cast<std::size_t>(d.joint_placements.rows()) == joints &&
            d.joint_placements.cols() == 12 && static_cast<std::size_t>(d.axes.rows()) == joints &&
            d.axes.cols() == 3,
        "inconsistent joint arrays");
  check(static_cast<std::size_t>(d.inertias.rows()) == joints + 1 && d.inertias.cols() == 13,
        "inconsistent inertias");
  Model model;
  for (std::size_t k = 0; k < joints; ++k) {
    const std::size_t index = k + 1;
    check(d.parents[k] >= 0 && static_cast<std::size_t>(d.parents[k]) < index,
          "a joint's parent after it");
    const auto added = model.addJoint(static_cast<std::size_t>(d.parents[k]),
                                      make_joint(d.joint_types[k], d.axes.row(k).transpose()),
                                      placement(d.joint_placements, static_cast<Eigen::Index>(k)),
                                      d.joint_names[k]);
    check(added == index, "a joint's index");
    check(model.idx_qs[index] == d.q_indices[k] && model.idx_vs[index] == d.v_indices[k],
          "joint " + d.joint_names[k] + ": its indices in q and v");
  }
  check(model.nq == d.nq && model.nv == d.nv, "nq and nv");
  for (std::size_t i = 0; i <= joints; ++i) {
    const auto row = d.inertias.row(static_cast<Eigen::Index>(i));
    Eigen::Matrix3d rotational;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) rotational(a, b) = row[4 + 3 * a + b];
    model.inertias[i] = pinocchio::Inertia(row[0], row.segment<3>(1).transpose(),
                                           pinocchio::Symmetric3(rotational));
  }
  check(d.armature.size() == model.nv && d.gravity.size() == 6, "armature and gravity");
  model.armature = d.armature;
  model.gravity = pinocchio::Motion(d.gravity.head<3>(), d.gravity.tail<3>());
  const std::size_t frames = d.frame_names.size();
  check(d.frame_joints.size() == frames && d.frame_parents.size() == frames &&
            d.frame_types.size() == frames &&
            static_cast<std::size_t>(d.frame_placements.rows()) == frames &&
            d.frame_placements.cols() == 12,
        "inconsistent frame arrays");
  for (std::size_t k = 0; k < frames; ++k) {
    check(d.frame_joints[k] >= 0 && static_cast<std::size_t>(d.frame_joints[k]) <= joints,
          "a frame's joint");
    const auto added = model.addFrame(
        pinocchio::Frame(d.frame_names[k], static_cast<std::size_t>(d.frame_joints[k]),
                         static_cast<std::size_t>(d.frame_parents[k]),
                         placement(d.frame_placements, static_cast<Eigen::Index>(k)),
                         pinocchio::FrameType(d.frame_types[k])),
        false);  // the inertias are the Python model's, bodies' included
    check(added == k + 1, "frame " + d.frame_names[k] + ": its index");
  }
  return model;
}

}  // namespace

struct ModelStateImpl {
  explicit ModelStateImpl(Model built)
      : model(std::move(built)), data(model), zero(Eigen::VectorXd::Zero(model.nv)) {}
  Model model;
  Data data;
  Eigen::VectorXd zero;
  // getFrameJacobian writes only the columns of the joints that move the frame: the rest of
  // each tracked frame's block stays zero from here.
  std::vector<Data::Matrix6x> jacobians;
};

ModelState::ModelState(const ModelDescription& description, double com_fraction,
                       const Vector& com_fixed)
    : impl_(std::make_unique<ModelStateImpl>(build(description))),
      com_fraction_(com_fraction),
      com_fixed_(com_fixed) {
  check(com_fixed_.size() == 3, "com_fixed");
}

ModelState::~ModelState() = default;

int ModelState::nq() const { return impl_->model.nq; }
int ModelState::nv() const { return impl_->model.nv; }

int ModelState::track(int frame_id) {
  check(frame_id >= 0 && frame_id < impl_->model.nframes, "frame id out of range");
  for (std::size_t slot = 0; slot < frame_ids_.size(); ++slot)
    if (frame_ids_[slot] == frame_id) return static_cast<int>(slot);
  frame_ids_.push_back(frame_id);
  impl_->jacobians.push_back(Data::Matrix6x::Zero(6, impl_->model.nv));
  return static_cast<int>(frame_ids_.size()) - 1;
}

void ModelState::write_frames(Eigen::Ref<Vector> out) {
  using pinocchio::LOCAL_WORLD_ALIGNED;
  const Model& model = impl_->model;
  Data& data = impl_->data;
  const Eigen::Index nv = model.nv;
  const auto count = static_cast<Eigen::Index>(frame_ids_.size());
  double* const jacobians = out.data();
  double* const velocities = jacobians + 6 * nv * count;
  double* const drifts = velocities + 6 * count;
  double* const rotations = drifts + 6 * count;
  double* const translations = rotations + 9 * count;
  for (Eigen::Index k = 0; k < count; ++k) {
    const auto id = static_cast<pinocchio::FrameIndex>(frame_ids_[static_cast<std::size_t>(k)]);
    auto& jacobian = impl_->jacobians[static_cast<std::size_t>(k)];
    pinocchio::getFrameJacobian(model, data, id, LOCAL_WORLD_ALIGNED, jacobian);
    Eigen::Map<Matrix>(jacobians + 6 * nv * k, 6, nv) = jacobian;
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(velocities + 6 * k) =
        pinocchio::getFrameVelocity(model, data, id, LOCAL_WORLD_ALIGNED).toVector();
    Eigen::Map<Eigen::Matrix<double, 6, 1>>(drifts + 6 * k) =
        pinocchio::getFrameClassicalAcceleration(model, data, id, LOCAL_WORLD_ALIGNED)
            .toVector();
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rotations + 9 * k) =
        data.oMf[id].rotation();
    Eigen::Map<Eigen::Vector3d>(translations + 3 * k) = data.oMf[id].translation();
  }
}

Vector ModelState::frames() {
  Vector out(frames_size(impl_->model.nv, static_cast<Eigen::Index>(frame_ids_.size())));
  write_frames(out);
  return out;
}

std::pair<bool, Vector> ModelState::update(const VectorRef& q_in, const VectorRef& v_in) {
  const Model& model = impl_->model;
  Data& data = impl_->data;
  check(q_in.size() == model.nq && v_in.size() == model.nv, "q and v sizes");
  const Eigen::VectorXd q = q_in, v = v_in;
  const Eigen::Index nv = model.nv;
  Vector out(state_size(nv) + frames_size(nv, static_cast<Eigen::Index>(frame_ids_.size())));
  double* const mass_matrix = out.data();
  double* const whitening = mass_matrix + nv * nv;
  double* const mass_whitening = whitening + nv * nv;
  double* const bias = mass_whitening + nv * nv;
  double* const com = bias + nv;
  double* const com_jacobian = com + 9;
  // crba fills the upper triangle, armature included; the Python binding's copy is symmetric.
  pinocchio::crba(model, data, q);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  Eigen::Map<Matrix>(mass_matrix, nv, nv) = data.M;
  Eigen::Map<Vector>(bias, nv) = pinocchio::nonLinearEffects(model, data, q, v);
  pinocchio::forwardKinematics(model, data, q, v, impl_->zero);
  pinocchio::computeJointJacobians(model, data);
  pinocchio::updateFramePlacements(model, data);
  // centerOfMass's result, read before jacobianCenterOfMass recomputes data.com[0] (rounded
  // otherwise).
  const Eigen::Vector3d position =
      pinocchio::centerOfMass(model, data, pinocchio::ACCELERATION, false);
  Eigen::Map<Eigen::Vector3d>{com} = com_fraction_ * position + com_fixed_;
  Eigen::Map<Eigen::Vector3d>(com + 3) = com_fraction_ * data.vcom[0];
  Eigen::Map<Eigen::Vector3d>(com + 6) = com_fraction_ * data.acom[0];
  Eigen::Map<Matrix>(com_jacobian, 3, nv) =
      com_fraction_ * pinocchio::jacobianCenterOfMass(model, data, false);
  auto [positive, white, lower] = whiten(data.M);
  if (positive) {
    Eigen::Map<Matrix>(whitening, nv, nv) = white;
    Eigen::Map<Matrix>(mass_whitening, nv, nv) = lower;
  } else {
    Eigen::Map<Matrix>(whitening, nv, nv).setZero();
    Eigen::Map<Matrix>(mass_whitening, nv, nv).setZero();
  }
  write_frames(out.tail(out.size() - state_size(nv)));
  return {positive, std::move(out)};
}

}  // namespace wbcspec

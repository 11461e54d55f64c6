// The joint collection of the compiled model (model_state.cpp): the joint types a MuJoCo or
// URDF humanoid needs, in place of Pinocchio's default collection of some twenty, which compiles
// three to five times slower for no gain at run time.
#pragma once
#include <pinocchio/multibody/joint.hpp>

namespace wbcspec {

template<typename _Scalar, int _Options>
struct JointCollectionTpl
{
  typedef _Scalar Scalar;
  static constexpr int Options = _Options;

  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
  typedef pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
  typedef pinocchio::JointModelRevoluteUnalignedTpl<Scalar, Options> JointModelRevoluteUnaligned;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
  typedef pinocchio::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
  typedef pinocchio::JointModelPrismaticUnalignedTpl<Scalar, Options> JointModelPrismaticUnaligned;
  typedef pinocchio::JointModelFreeFlyerTpl<Scalar, Options> JointModelFreeFlyer;

  typedef boost::variant<
    JointModelRX, JointModelRY, JointModelRZ, JointModelFreeFlyer, JointModelRevoluteUnaligned,
    JointModelPX, JointModelPY, JointModelPZ, JointModelPrismaticUnaligned>
    JointModelVariant;

  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
  typedef pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
  typedef pinocchio::JointDataRevoluteUnalignedTpl<Scalar, Options> JointDataRevoluteUnaligned;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
  typedef pinocchio::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
  typedef pinocchio::JointDataPrismaticUnalignedTpl<Scalar, Options> JointDataPrismaticUnaligned;
  typedef pinocchio::JointDataFreeFlyerTpl<Scalar, Options> JointDataFreeFlyer;

  typedef boost::variant<
    JointDataRX, JointDataRY, JointDataRZ, JointDataFreeFlyer, JointDataRevoluteUnaligned,
    JointDataPX, JointDataPY, JointDataPZ, JointDataPrismaticUnaligned>
    JointDataVariant;
};

}  // namespace wbcspec

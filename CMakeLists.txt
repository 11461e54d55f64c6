# The compiled numeric core of the controller, wbcspec._core (src/core/), with Eigen, bound with
# nanobind. scikit-build-core runs this from pyproject.toml (`pip install .`, `make`); a checkout
# run through PYTHONPATH builds it in place with `make core` (the module lands in wbcspec/).
cmake_minimum_required(VERSION 3.18...3.31)
project(wbcspec_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
# Release flags (-O3 -DNDEBUG) unless asked otherwise; no -march, so the module stays portable.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# nanobind's CMake package, from the nanobind Python package of the build environment.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# Eigen's headers from the cmeel-eigen wheel (a build requirement; Pinocchio's wheels use the
# same distribution), found on the interpreter's sys.path; a system Eigen otherwise.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import pathlib, sys; print(next((str(p) for p in (pathlib.Path(e, 'cmeel.prefix') for e in sys.path) if (p / 'share/eigen3/cmake').is_dir()), ''))"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE cmeel_prefix)
find_package(Eigen3 3.4 REQUIRED NO_MODULE HINTS "${cmeel_prefix}")
message(STATUS "Eigen ${Eigen3_VERSION}: ${EIGEN3_INCLUDE_DIRS}")

# NOMINSIZE: nanobind optimizes bindings for size (-Os) by default; the kernels want -O3.
nanobind_add_module(_core NOMINSIZE src/core/bindings.cpp src/core/kernels.cpp
                    src/core/supports.cpp src/core/descent.cpp src/core/tasks.cpp)
target_link_libraries(_core PRIVATE Eigen3::Eigen)
target_compile_definitions(_core PRIVATE EIGEN_MPL2_ONLY)

# The compiled robot state (src/core/model_state.cpp): Pinocchio's algorithms from its headers and
# Boost's, both from the libpinocchio wheel's prefix (a build requirement, the C++ half of `pin`),
# compiled here as templates with no link to Pinocchio's library; about 40 s of the build. Without
# those headers the module is built without it, and RobotState calls Pinocchio from Python.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import pathlib, sys; print(next((str(p) for p in (pathlib.Path(e, 'cmeel.prefix', 'include') for e in sys.path) if (p / 'pinocchio/multibody.hpp').is_file() and (p / 'boost/variant.hpp').is_file()), ''))"
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE pinocchio_include)
if(pinocchio_include)
  message(STATUS "Pinocchio's headers: ${pinocchio_include}")
  target_sources(_core PRIVATE src/core/model_state.cpp)
  target_include_directories(_core SYSTEM PRIVATE "${pinocchio_include}")
  # Pinocchio's own definitions for its Boost variants (its CMake package's), and a relaxed
  # boost::get: the reduced joint collection has no mimic joint for Pinocchio's checks to find.
  target_compile_definitions(_core PRIVATE WBCSPEC_WITH_PINOCCHIO BOOST_MPL_LIMIT_LIST_SIZE=30
    BOOST_MPL_LIMIT_VECTOR_SIZE=30 BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS
    BOOST_FUSION_INVOKE_MAX_ARITY=12 BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT)
else()
  message(WARNING "Pinocchio's headers not found: wbcspec._core without the compiled robot state")
endif()

if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION wbcspec)
  # The bundled robots go into a wheel beside the package (`wbcspec.robot.model.ROBOTS_DIR`), so
  # that `pip install .` on a cluster's machines installs them; a checkout reads robots/ itself.
  install(DIRECTORY robots/ DESTINATION wbcspec/robots)
else()
  # A build outside pip (`make core`): the module next to the package's Python files.
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${PROJECT_SOURCE_DIR}/wbcspec")
endif()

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

if(SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION wbcspec)
  # The bundled robots go into a wheel beside the package (`wbcspec.robot.model.ROBOTS_DIR`), so
  # that `pip install .` on a cluster's machines installs them; a checkout reads robots/ itself.
  install(DIRECTORY robots/ DESTINATION wbcspec/robots)
else()
  # A build outside pip (`make core`): the module next to the package's Python files.
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${PROJECT_SOURCE_DIR}/wbcspec")
endif()

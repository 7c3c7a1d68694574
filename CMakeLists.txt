# The compiled core (bipedctl.compiled._core): the per-sample work that is not the law,
# against the C++ API of the Pinocchio that pip installed (the `pin` wheel's headers and
# CMake files, found through cmeel), with Eigen from the `cmeel-eigen` wheel.
cmake_minimum_required(VERSION 3.18)
project(bipedctl_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
# The cmeel prefix of this Python's site-packages holds pin's and Eigen's CMake configs.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
find_package(nanobind CONFIG REQUIRED)
# pin's own imported targets, without pinocchioConfig.cmake: that file also asks for the
# URDF parser's headers (urdfdom_headers), which the wheels do not ship and which the
# dynamics library this module links (pinocchio_default) does not need.
find_package(Eigen3 CONFIG REQUIRED)
find_package(Boost CONFIG REQUIRED COMPONENTS serialization)
find_package(coal CONFIG REQUIRED)
include("${CMEEL_PREFIX}/lib/cmake/pinocchio/pinocchioTargets.cmake")
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import pinocchio; print(pinocchio.__version__)"
  OUTPUT_VARIABLE pinocchio_VERSION OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
  OUTPUT_VARIABLE NUMPY_INCLUDE OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)

# NOMINSIZE: nanobind would otherwise append -Os after the build type's -O3, and the
# plant step (Pinocchio's templates and the ADMM solve, instantiated here) took 84 µs a
# paper-walk-physical sample instead of 56 (benchmarks/bench_sample_cost.py --budget).
nanobind_add_module(_core NB_STATIC NOMINSIZE
                    cpp/module.cpp cpp/plants.cpp cpp/qp.cpp cpp/actuation.cpp
                    cpp/sliding.cpp cpp/hzd.cpp cpp/stretch.cpp)
target_link_libraries(_core PRIVATE pinocchio::pinocchio_default)
target_include_directories(_core PRIVATE "${NUMPY_INCLUDE}")
# One rounding per operation, as NumPy's elementwise arithmetic in the Python path.
target_compile_options(_core PRIVATE -ffp-contract=off)
target_compile_definitions(_core PRIVATE BIPEDCTL_PINOCCHIO_VERSION="${pinocchio_VERSION}")
# pin's libraries live in site-packages/cmeel.prefix/lib, two levels above this module.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
install(TARGETS _core LIBRARY DESTINATION bipedctl/compiled)

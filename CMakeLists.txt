# The compiled cascade kernel, hqp._cascade (built by scikit-build-core, see pyproject.toml).
cmake_minimum_required(VERSION 3.18...3.31)
project(hqp_cascade LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)

# nanobind ships its CMake package inside the Python package.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

# Eigen: the cmeel-eigen wheel installs it under <site-packages>/cmeel.prefix
# (the Pinocchio wheels do not ship Eigen's headers). Look in every sys.path
# entry, so both pip's isolated build environment and a plain venv work; a
# system Eigen (libeigen3-dev) is found as usual otherwise.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
    "import pathlib, sys; print(';'.join(str(p / 'cmeel.prefix') for p in map(pathlib.Path, sys.path) if (p / 'cmeel.prefix').is_dir()))"
  OUTPUT_VARIABLE HQP_CMEEL_PREFIXES OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(Eigen3 3.3 CONFIG REQUIRED HINTS ${HQP_CMEEL_PREFIXES})
message(STATUS "hqp: Eigen ${Eigen3_VERSION} from ${Eigen3_DIR}")

# The solver itself: optimised for speed (nanobind's default for modules is -Os).
add_library(hqp_cascade_core STATIC src/cpp/cascade.cpp src/cpp/factor.cpp src/cpp/active_set.cpp
  src/cpp/small_qr.cpp src/cpp/steps.cpp)
target_include_directories(hqp_cascade_core PUBLIC src/cpp)
target_link_libraries(hqp_cascade_core PUBLIC Eigen3::Eigen)
set_target_properties(hqp_cascade_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(hqp_cascade_core PRIVATE $<$<CONFIG:Release>:-O3> -Wall -Wextra)
# Single-threaded Eigen, and no eigen_assert (which would abort the process).
target_compile_definitions(hqp_cascade_core PUBLIC EIGEN_DONT_PARALLELIZE EIGEN_NO_DEBUG)

# -DHQP_KEEP_SYMBOLS=ON keeps the symbols, for profilers.
option(HQP_KEEP_SYMBOLS "Do not strip the extension" OFF)
if(HQP_KEEP_SYMBOLS)
  set(HQP_STRIP NOSTRIP)
endif()
nanobind_add_module(_cascade NOMINSIZE ${HQP_STRIP} src/cpp/bindings.cpp)
target_link_libraries(_cascade PRIVATE hqp_cascade_core)
target_compile_options(_cascade PRIVATE $<$<CONFIG:Release>:-O3>)

install(TARGETS _cascade LIBRARY DESTINATION hqp)

# The robots layer's kernel, hqp.robots._distances: closest points and rows
# J_d = n^T J_p of robot-obstacle pairs, and frame errors and their Jacobians, through
# Pinocchio's and coal's C++ API (src/cpp/robots). It is linked against the Pinocchio,
# coal and Boost of the `pin` wheel in the build environment (pyproject.toml's build
# requirements) and works on the boost.python objects of that same `pin` at run time:
# hqp.robots.distances uses it only when the versions it was built against are the ones imported.
# Without Pinocchio at build time it is skipped (the numpy reference runs).
# (Pinocchio's package looks up its own dependencies, coal's and urdfdom's, on the prefix path.)
list(APPEND CMAKE_PREFIX_PATH ${HQP_CMEEL_PREFIXES})
find_package(pinocchio CONFIG QUIET)
find_library(HQP_BOOST_PYTHON
  NAMES boost_python${Python_VERSION_MAJOR}${Python_VERSION_MINOR}
  HINTS ${HQP_CMEEL_PREFIXES} PATH_SUFFIXES lib NO_DEFAULT_PATH)
if(pinocchio_FOUND AND TARGET pinocchio::pinocchio_collision AND HQP_BOOST_PYTHON)
  message(STATUS "hqp: distance kernel against Pinocchio ${pinocchio_VERSION} (${pinocchio_DIR})")
  nanobind_add_module(_distances NOMINSIZE ${HQP_STRIP} src/cpp/robots/distances.cpp
    src/cpp/robots/frames.cpp src/cpp/robots/limits.cpp)
  target_link_libraries(_distances PRIVATE pinocchio::pinocchio_collision ${HQP_BOOST_PYTHON})
  target_include_directories(_distances PRIVATE src/cpp)  # buffer.hpp
  target_compile_options(_distances PRIVATE $<$<CONFIG:Release>:-O3>)
  target_compile_definitions(_distances PRIVATE EIGEN_NO_DEBUG)
  # site-packages/hqp/robots/_distances.so finds the pin wheel's libraries in
  # site-packages/cmeel.prefix/lib (they are loaded already once pinocchio is imported).
  set_target_properties(_distances PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")
  install(TARGETS _distances LIBRARY DESTINATION hqp/robots)
else()
  message(STATUS "hqp: Pinocchio (the pin wheel) not found at build time: no distance kernel, "
    "hqp.robots uses its numpy reference")
endif()

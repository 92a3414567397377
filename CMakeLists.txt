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
  src/cpp/small_qr.cpp)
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

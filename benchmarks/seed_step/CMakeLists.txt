# seed_step: the report's seed JOG step in C++ (a measuring stick for benchmarks/bench.py, not
# part of the package). Built by benchmarks/seed_step/build.py into a cache folder; it finds
# Pinocchio's C++ library as the package's own CMakeLists.txt does: the libpinocchio wheel
# (headers and pinocchioConfig.cmake under site-packages/cmeel.prefix), Eigen from
# cmeel-eigen, nanobind from PyPI.
cmake_minimum_required(VERSION 3.18)
project(seed_step LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
if(POLICY CMP0167)
  cmake_policy(SET CMP0167 NEW)
endif()

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import nanobind; print(nanobind.cmake_dir())"
  OUTPUT_VARIABLE _seed_nanobind OUTPUT_STRIP_TRAILING_WHITESPACE)
list(APPEND CMAKE_PREFIX_PATH "${_seed_nanobind}")
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import sysconfig; print(sysconfig.get_paths()['purelib'] + '/cmeel.prefix')"
  OUTPUT_VARIABLE _seed_cmeel OUTPUT_STRIP_TRAILING_WHITESPACE)
list(APPEND CMAKE_PREFIX_PATH "${_seed_cmeel}")

find_package(nanobind CONFIG REQUIRED)
find_package(pinocchio CONFIG REQUIRED)

# NOMINSIZE: nanobind's default -Os is much slower; -O2 as the package's core, no -ffast-math
nanobind_add_module(seed_step NOMINSIZE seed_step.cpp)
target_link_libraries(seed_step PRIVATE pinocchio::pinocchio)
target_compile_options(seed_step PRIVATE -O2 -Wall)
# the module is imported from the build folder: libpinocchio through the build RPATH
set_target_properties(seed_step PROPERTIES BUILD_RPATH "${_seed_cmeel}/lib")

# The compiled core of robin_pin (robin_pin._core), built by scikit-build-core at install.
# It links Pinocchio's C++ library from the libpinocchio wheel (headers and
# pinocchioConfig.cmake under site-packages/cmeel.prefix), Eigen from cmeel-eigen, and is
# bound with nanobind. Each part of the core is one source file src/robin_core/<part>.cpp
# defining bind_<part>(); ROBIN_CORE_PARTS builds a subset (for working on one part).
cmake_minimum_required(VERSION 3.18)
project(robin_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
cmake_policy(SET CMP0167 NEW)

find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import nanobind; print(nanobind.cmake_dir())"
  OUTPUT_VARIABLE _robin_nanobind OUTPUT_STRIP_TRAILING_WHITESPACE)
list(APPEND CMAKE_PREFIX_PATH "${_robin_nanobind}")
# the cmeel.prefix folders on Python's path (the libpinocchio, cmeel-eigen ... wheels; in
# pip's isolated build environment too, which is not the interpreter's purelib)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c "import os, sys; print(';'.join(p + '/cmeel.prefix' for p in sys.path if os.path.isdir(p + '/cmeel.prefix')))"
  OUTPUT_VARIABLE _robin_cmeel OUTPUT_STRIP_TRAILING_WHITESPACE)
list(APPEND CMAKE_PREFIX_PATH ${_robin_cmeel})

find_package(nanobind CONFIG REQUIRED)
find_package(pinocchio CONFIG REQUIRED)

set(ROBIN_CORE_PARTS "" CACHE STRING "the parts to build (empty: every src/robin_core/<part>.cpp)")
if(NOT ROBIN_CORE_PARTS)
  file(GLOB _robin_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/robin_core/*.cpp")
  list(REMOVE_ITEM _robin_sources "${CMAKE_CURRENT_SOURCE_DIR}/src/robin_core/module.cpp")
  set(ROBIN_CORE_PARTS "")
  foreach(_source ${_robin_sources})
    get_filename_component(_part "${_source}" NAME_WE)
    list(APPEND ROBIN_CORE_PARTS "${_part}")
  endforeach()
endif()
list(SORT ROBIN_CORE_PARTS)
set(_robin_part_list "")
set(_robin_part_sources "")
foreach(_part ${ROBIN_CORE_PARTS})
  string(APPEND _robin_part_list "ROBIN_PART(${_part})\n")
  list(APPEND _robin_part_sources "src/robin_core/${_part}.cpp")
endforeach()
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/parts.inc" "${_robin_part_list}")

# NOMINSIZE: nanobind's default -Os made the step several times slower
nanobind_add_module(_core NOMINSIZE src/robin_core/module.cpp ${_robin_part_sources})
target_include_directories(_core PRIVATE "${CMAKE_CURRENT_BINARY_DIR}" src/robin_core)
target_link_libraries(_core PRIVATE pinocchio::pinocchio)
# -fno-optimize-strlen: keeps g++ from folding malloc + memset (Eigen's Zero) into calloc,
# which skips glibc's thread cache (a slower allocation on every zeroed temporary)
target_compile_options(_core PRIVATE -O2 -Wall -fno-optimize-strlen)
# the sources' fingerprint, for a test that the installed core is the checkout's build: the
# SHA-256 of the sorted sources' SHA-256 hex digests, one per line
file(GLOB _robin_files "${CMAKE_CURRENT_SOURCE_DIR}/src/robin_core/*.[ch]pp")
list(SORT _robin_files)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_robin_files})
set(_robin_digests "")
foreach(_file ${_robin_files})
  file(SHA256 "${_file}" _digest)
  string(APPEND _robin_digests "${_digest}\n")
endforeach()
string(SHA256 ROBIN_CORE_SOURCES "${_robin_digests}")
target_compile_definitions(_core PRIVATE ROBIN_PINOCCHIO_VERSION="${pinocchio_VERSION}"
                                         ROBIN_CORE_SOURCES="${ROBIN_CORE_SOURCES}")
# the installed module finds libpinocchio in the environment's cmeel.prefix (pinocchio's
# Python package has loaded it already when robin_pin imports the core)
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _core LIBRARY DESTINATION robin_pin)
# the robot as data: description/ is the robin_description package (xacro, SRDF, paths)
install(DIRECTORY description/ DESTINATION robin_description
        PATTERN "__pycache__" EXCLUDE PATTERN "*.pyc" EXCLUDE)

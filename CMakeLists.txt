cmake_minimum_required(VERSION 3.25)
project(rbs VERSION 0.1.0 DESCRIPTION "A rule-based safety shield for learning agents" LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RBS_BUILD_TESTS "Build the Catch2 test binaries and register them with ctest" ON)
option(RBS_BUILD_BENCHMARKS "Build the benchmark programs in bench/" OFF)
option(RBS_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RBS_WERROR "Treat compiler warnings as errors" OFF)
option(RBS_BUILD_FUZZERS "Build the libFuzzer targets in fuzz/ (clang; instruments everything)" OFF)

# Determinism and the shield's exactness: no fused multiply-add contraction, no fast-math.
add_compile_options(-ffp-contract=off -fno-fast-math -Wall -Wextra)
if(RBS_WERROR)
  add_compile_options(-Werror)
endif()
# Sanitizers (README, "Sanitizers and fuzzing"): ASan + UBSan on every target, any UB aborts.
# The fuzz targets need the same instrumentation, so RBS_BUILD_FUZZERS implies it and one build
# serves both the sanitized test suite and the fuzzers (`make sanitize`, `make fuzz`).
if(RBS_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "RBS_BUILD_FUZZERS needs clang: -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage for libFuzzer on all code; only fuzz/ links libFuzzer's main (-fsanitize=fuzzer).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(RBS_SANITIZE OR RBS_BUILD_FUZZERS)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -gline-tables-only)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(Z3 REQUIRED IMPORTED_TARGET z3)   # Debian's libz3 4.8.12 ships no CMake config
find_package(SQLite3 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)

# The Python module (python/): on by default when Debian's pybind11 and the Python headers are
# found. The interpreter is the system's /usr/bin/python3 (whose headers and numpy match
# Debian's pybind11), not a python3 earlier on PATH such as a pyenv shim; pass
# -DPython3_EXECUTABLE=... to choose another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter of the rbs module")
endif()
find_package(Python3 3.9 COMPONENTS Interpreter Development.Module QUIET)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
if(pybind11_FOUND AND Python3_FOUND)
  set(rbs_python_default ON)
else()
  set(rbs_python_default OFF)
endif()
option(RBS_BUILD_PYTHON "Build the Python module rbs (python/; needs pybind11-dev, python3-dev)"
       ${rbs_python_default})
if(RBS_BUILD_PYTHON)
  if(NOT pybind11_FOUND OR NOT Python3_FOUND)
    message(FATAL_ERROR "RBS_BUILD_PYTHON needs pybind11-dev and python3-dev "
                        "(scripts/install-deps.sh installs them)")
  endif()
  # The static libraries are linked into the module, a shared object.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

configure_file(loop/version.h.in ${CMAKE_BINARY_DIR}/generated/rbs/version.h @ONLY)

add_subdirectory(json)
add_subdirectory(sim)
add_subdirectory(rulebase)
add_subdirectory(solver)
add_subdirectory(rl)
add_subdirectory(audit)
add_subdirectory(loop)
add_subdirectory(experiment)
add_subdirectory(cli)
add_subdirectory(examples)
include(cmake/rbsInstall.cmake)

if(RBS_BUILD_TESTS)
  find_package(Catch2 2.13 REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RBS_BUILD_PYTHON)  # after enable_testing(): it registers the pytest suites
  add_subdirectory(python)
endif()
if(RBS_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(RBS_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# mrobs — MR damper relative-velocity observer: firmware, host simulator, offline tools, tests.
# Configure through the presets in CMakePresets.json (or `tools/mrobs build`).
cmake_minimum_required(VERSION 3.25)
project(mrobs VERSION 0.1.0 LANGUAGES C CXX ASM)

set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

# Test names are prefixed by the tree they come from (host., asan., arm.), so one ctest run
# over the aggregated trees (see cmake/MrobsTesting.cmake) shows where each test ran.
set(MROBS_TEST_PREFIX "host" CACHE STRING "Prefix of every ctest name in this build tree")
option(MROBS_SYSTEM_TESTS "Register Python, vcan0, LCM and integration tests in this tree" OFF)
# Tests that run no binary of this tree (static analysis of the sources, the coverage tree, the
# libFuzzer builds, pure-Python synthesis and metric checks) are registered once, in host-release;
# host-asan turns this off and runs every other system test against its ASan+UBSan binaries.
option(MROBS_TREE_INDEPENDENT_TESTS "Register the tests that use no binary of this tree" ON)
option(MROBS_AGGREGATE_TREES "Also run the tests of build/host-asan and build/cortex-m4f from this tree" OFF)
set(MROBS_PYTHON "${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH "Python of the project venv")

# ASan/UBSan tree: tests that replace the allocator themselves (LD_PRELOAD malloc counting) cannot
# run there (ASan owns malloc); they run in host-release.
string(FIND "${CMAKE_C_FLAGS}" "-fsanitize=address" _mrobs_asan_pos)
if(_mrobs_asan_pos GREATER -1)
  set(MROBS_SANITIZED ON)
else()
  set(MROBS_SANITIZED OFF)
endif()

include(MrobsFirmwareFlags)
include(MrobsTesting)
include(MrobsLcm OPTIONAL)
include(MrobsArm OPTIONAL)
include(MrobsGuards OPTIONAL)
include(MrobsStaticAnalysis OPTIONAL)
include(MrobsCoverage OPTIONAL)

if(CMAKE_CROSSCOMPILING)
  set(MROBS_HOST OFF)
else()
  set(MROBS_HOST ON)
endif()

# One folder per component. Each is optional while the tree grows.
foreach(component firmware gains host_sim tools test)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${component}/CMakeLists.txt")
    add_subdirectory(${component})
  endif()
endforeach()

mrobs_finish_aggregation()

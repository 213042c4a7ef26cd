# libFuzzer targets (test/fuzz/README.md): built with Debian's clang (-fsanitize=fuzzer,address,
# undefined) from the firmware and replay sources directly — the tree's own compiler is gcc, and
# libFuzzer needs clang's coverage instrumentation in every object it explores — and run by
# tools/fuzz/mrobs_fuzz.py, 60 s each from the committed corpus as ctest `host.fuzz.<target>`.
# Only in the tree that runs the system tests (host-release). There the fuzzer toolchain is
# required: `tools/mrobs setup` installs it (clang-14, libclang-rt-14-dev), so a missing one is a
# broken setup and configure fails instead of silently dropping the tests. -DMROBS_FUZZ=OFF
# opts out explicitly.
if(NOT MROBS_HOST OR NOT MROBS_SYSTEM_TESTS OR NOT MROBS_TREE_INDEPENDENT_TESTS)
  return()
endif()
option(MROBS_FUZZ "Build and run the libFuzzer targets of test/fuzz (needs clang + libFuzzer)" ON)
if(NOT MROBS_FUZZ)
  message(STATUS "test/fuzz: MROBS_FUZZ=OFF: libFuzzer targets and host.fuzz.* tests not registered")
  return()
endif()

find_program(MROBS_FUZZ_CC NAMES clang-14 clang DOC "clang with libFuzzer (test/fuzz)")
set(_fuzz_flags -g -O1 -std=c99 -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined
                -fno-sanitize-recover=all -ffp-contract=off -Wall -Wextra)
set(_probe_dir "${CMAKE_CURRENT_BINARY_DIR}/probe")
set(_probe_ok FALSE)
if(MROBS_FUZZ_CC)
  file(MAKE_DIRECTORY "${_probe_dir}")
  file(WRITE "${_probe_dir}/probe.c"
    "#include <stddef.h>\n#include <stdint.h>\n"
    "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { (void)d; return n > 1000000u; }\n")
  execute_process(
    COMMAND ${MROBS_FUZZ_CC} ${_fuzz_flags} probe.c -o probe
    WORKING_DIRECTORY "${_probe_dir}" RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _out)
  if(_rc EQUAL 0)
    execute_process(COMMAND "${_probe_dir}/probe" -runs=1 WORKING_DIRECTORY "${_probe_dir}"
                    RESULT_VARIABLE _rc OUTPUT_VARIABLE _out2 ERROR_VARIABLE _out2)
    if(_rc EQUAL 0)
      set(_probe_ok TRUE)
    else()
      set(_out "${_out2}")
    endif()
  endif()
endif()
if(NOT _probe_ok)
  string(REGEX REPLACE "\n.*" "" _first "${_out}")
  message(FATAL_ERROR "test/fuzz: no clang with libFuzzer (MROBS_FUZZ_CC='${MROBS_FUZZ_CC}': ${_first}): "
                      "run `tools/mrobs setup` (Debian packages clang-14 libclang-rt-14-dev), "
                      "or configure with -DMROBS_FUZZ=OFF to build without the fuzz tests")
endif()
message(STATUS "test/fuzz: libFuzzer with ${MROBS_FUZZ_CC}")

set(_src "${PROJECT_SOURCE_DIR}")
set(_gen "${PROJECT_BINARY_DIR}/firmware/can/generated")
set(_inc -I${CMAKE_CURRENT_SOURCE_DIR} -I${_src}/firmware/core/include -I${_src}/firmware/can/include
         -I${_src}/firmware/app/include -I${_gen} -I${_src}/gains/default -I${_src}/gains/robust
         -I${_src}/tools/replay)
file(GLOB _headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h ${_src}/firmware/*/include/mrobs/*.h
     ${_src}/gains/default/*.h ${_src}/gains/robust/*.h)
set(_core ${_src}/firmware/core/src/observer.c ${_src}/gains/default/mrobs_gains_default.c)
set(_can ${_src}/firmware/can/src/can_e2e.c ${_src}/firmware/can/src/can_frame.c ${_src}/firmware/can/src/can_msgs.c
         ${_gen}/mrobs_can.c ${_src}/firmware/app/src/app.c)

# mrobs_fuzz_target(<name> SOURCES ... [DEFINES ...] [DEPENDS ...]) -> executable fuzz_<name>
function(mrobs_fuzz_target name)
  cmake_parse_arguments(F "" "" "SOURCES;DEFINES;DEPENDS" ${ARGN})
  set(exe "${CMAKE_CURRENT_BINARY_DIR}/fuzz_${name}")
  add_custom_command(
    OUTPUT "${exe}"
    COMMAND ${MROBS_FUZZ_CC} ${_fuzz_flags} ${_inc} ${F_DEFINES} ${F_SOURCES} -lm -o "${exe}"
    DEPENDS ${F_SOURCES} ${_headers} ${F_DEPENDS}
    COMMENT "clang -fsanitize=fuzzer,address,undefined: fuzz_${name}"
    VERBATIM)
  add_custom_target(mrobs_fuzz_${name} ALL DEPENDS "${exe}")  # target name != output file name (ninja)
  foreach(dep IN LISTS F_DEPENDS)
    if(TARGET ${dep})
      add_dependencies(mrobs_fuzz_${name} ${dep})
    endif()
  endforeach()
  # 60 s from the committed corpus (tools/fuzz/mrobs_fuzz.py: fails on any crash, leak,
  # timeout, sanitizer report or contract violation; prints executions and cov/ft).
  mrobs_add_test(NAME fuzz.${name}
    COMMAND ${MROBS_PYTHON} ${_src}/tools/fuzz/mrobs_fuzz.py --target ${name} --seconds 60 --no-build
            --build-dir ${PROJECT_BINARY_DIR}
    LABELS fuzz TIMEOUT 150 WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endfunction()

mrobs_fuzz_target(can_rx
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_can_rx.c ${_can} ${_core}
  DEPENDS mrobs_can_generated ${_gen}/mrobs_can.h ${_gen}/mrobs_can_e2e_cfg.h)
mrobs_fuzz_target(gain_table
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_gain_table.c ${_core}
  DEFINES -DMROBS_HAVE_DEFAULT_GAINS
  DEPENDS ${_src}/tools/replay/replay.c)
mrobs_fuzz_target(replay_csv
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_replay_csv.c ${_core}
  DEFINES -DMROBS_HAVE_DEFAULT_GAINS
  DEPENDS ${_src}/tools/replay/replay.c)
mrobs_fuzz_target(observer_step
  SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_observer_step.c ${_core} ${_src}/gains/robust/mrobs_gains_robust.c)

# The four 60 s runs: two at a time (one core each; the machine has two).
set_tests_properties(${MROBS_TEST_PREFIX}.fuzz.can_rx ${MROBS_TEST_PREFIX}.fuzz.gain_table
                     ${MROBS_TEST_PREFIX}.fuzz.replay_csv ${MROBS_TEST_PREFIX}.fuzz.observer_step
                     PROPERTIES PROCESSORS 1)

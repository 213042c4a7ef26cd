# Line coverage of firmware/ by the firmware's own C tests (issue 7, "Static analysis").
#
# A separate tree build/coverage (Ninja, Debug, `--coverage -O0`, MROBS_SYSTEM_TESTS OFF, test
# prefix `coverage.`) builds only the firmware libraries and their unit/golden test programs,
# zeroes the counters, runs those tests, and gcovr (PyPI, pinned in tools/setup/requirements.txt)
# reports firmware/ (generated/ excluded):
#   out/coverage/index.html (+ per-file pages), out/coverage/coverage.json (gcovr JSON),
#   out/coverage/summary.json (gcovr summary), out/coverage/folders.json + folders.txt (the table).
# Fails when firmware/core has less than MROBS_COV_FAIL_UNDER (90) % of its lines covered, or when
# a test fails. Which tests: coverage.(core|can|golden|baselines|security).* of that tree, i.e. the
# C unit tests of the core, CAN/E2E, app, FlexCAN driver fake, Linux-port logic, baselines, the
# golden traces and the security unit tests (frame rejection, privilege drop); then (MROBS_COV_VCAN, default ON) the instrumented mrobs-ecu over vcan0 through the vcan
# harness with test/can/vcan_ecu_check.py (lock-step with faults, real time, queue drops, interface
# errors), which covers firmware/port/linux/src/{ecu_main,socketcan}.c. Sources no test runs (the
# S32K144 startup/board code, the QEMU MPS2 harness) are listed as not exercised.
#
# Configure mode (included from the top-level CMakeLists.txt): target `coverage` and, in the
# host-release tree (MROBS_SYSTEM_TESTS), ctest host.coverage.firmware. Script mode:
#   cmake -DMROBS_COV_SOURCE_DIR=<src> -DMROBS_COV_PYTHON=<venv python> [-DMROBS_COV_BUILD_DIR=..]
#         [-DMROBS_COV_OUT_DIR=..] [-DMROBS_COV_FAIL_UNDER=90] [-DMROBS_COV_VCAN=OFF] -P cmake/MrobsCoverage.cmake

# --------------------------------------------------------------------------- script mode
if(CMAKE_SCRIPT_MODE_FILE AND DEFINED MROBS_COV_SOURCE_DIR)
  set(src "${MROBS_COV_SOURCE_DIR}")
  set(tag "coverage")
  if(NOT MROBS_COV_BUILD_DIR)
    set(MROBS_COV_BUILD_DIR "${src}/build/coverage")
  endif()
  if(NOT MROBS_COV_OUT_DIR)
    set(MROBS_COV_OUT_DIR "${src}/out/coverage")
  endif()
  if(NOT MROBS_COV_FAIL_UNDER)
    set(MROBS_COV_FAIL_UNDER 90)
  endif()
  set(bld "${MROBS_COV_BUILD_DIR}")
  set(out "${MROBS_COV_OUT_DIR}")
  string(TIMESTAMP t0 "%s")

  if(NOT MROBS_COV_PYTHON OR NOT EXISTS "${MROBS_COV_PYTHON}")
    message(FATAL_ERROR "${tag}: python '${MROBS_COV_PYTHON}' not found: run tools/mrobs setup")
  endif()
  execute_process(COMMAND "${MROBS_COV_PYTHON}" -m gcovr --version RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${tag}: gcovr missing in ${MROBS_COV_PYTHON}: run tools/mrobs setup (tools/setup/requirements.txt)")
  endif()

  # 1. configure (again only when these settings change; later builds re-run CMake by themselves
  #    when a CMakeLists.txt changes). -lm: at -O0 GCC does not expand the sqrtf/fabsf builtins
  #    the optimised firmware relies on, so the calls go to libm (same IEEE results).
  set(cfg_args -G Ninja -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_C_FLAGS=--coverage -O0" "-DCMAKE_CXX_FLAGS=--coverage -O0"
      "-DCMAKE_EXE_LINKER_FLAGS=--coverage" -DCMAKE_C_STANDARD_LIBRARIES=-lm -DCMAKE_CXX_STANDARD_LIBRARIES=-lm
      -DMROBS_TEST_PREFIX=coverage -DMROBS_SYSTEM_TESTS=OFF -DMROBS_AGGREGATE_TREES=OFF
      "-DMROBS_PYTHON=${MROBS_COV_PYTHON}")
  string(SHA256 cfg_hash "${cfg_args}")
  set(stamp "${bld}/mrobs-coverage-configure.sha256")
  set(old_hash "")
  if(EXISTS "${stamp}")
    file(READ "${stamp}" old_hash)
  endif()
  if(NOT EXISTS "${bld}/CMakeCache.txt" OR NOT old_hash STREQUAL cfg_hash)
    execute_process(COMMAND "${CMAKE_COMMAND}" -S "${src}" -B "${bld}" ${cfg_args}
      RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
    if(NOT rc EQUAL 0)
      message(NOTICE "${log}")
      message(FATAL_ERROR "${tag}: configuring ${bld} failed (exit ${rc})")
    endif()
    file(WRITE "${stamp}" "${cfg_hash}")
  endif()

  # 2. build the firmware libraries' test programs only (not host_sim, tools, the damper fit)
  set(targets mrobs_test_core test_can_e2e test_can_app test_can_ecu_logic test_flexcan_fake
              mrobs_golden_check mrobs_test_baselines test_security_rx_rejects test_security_privilege)
  if(NOT DEFINED MROBS_COV_VCAN)
    set(MROBS_COV_VCAN ON)
  endif()
  if(MROBS_COV_VCAN)
    list(APPEND targets mrobs-ecu)
  endif()
  execute_process(COMMAND "${CMAKE_COMMAND}" --build "${bld}" -j 2 --target ${targets}
    RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
  if(NOT rc EQUAL 0)
    string(LENGTH "${log}" len)
    if(len GREATER 8000)
      math(EXPR from "${len} - 8000")
      string(SUBSTRING "${log}" ${from} -1 log)
    endif()
    message(NOTICE "${log}")
    message(FATAL_ERROR "${tag}: building ${targets} in ${bld} failed (exit ${rc})")
  endif()
  string(TIMESTAMP t1 "%s")

  # 3. zero the counters, 4. run the tests
  file(GLOB_RECURSE old LIST_DIRECTORIES false "${bld}/*.gcda")
  if(old)
    file(REMOVE ${old})
  endif()
  set(test_re "^coverage\\.(core|can|golden|baselines|security)\\.")
  execute_process(COMMAND ctest --test-dir "${bld}" -R "${test_re}" -E "undefined_symbols" -j 2
      --output-on-failure --no-tests=error
    RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
  string(REGEX MATCH "[0-9]+% tests passed, [0-9]+ tests? failed out of [0-9]+" ctest_line "${log}")
  if(NOT rc EQUAL 0)
    message(NOTICE "${log}")
    message(FATAL_ERROR "${tag}: the instrumented tests failed (${ctest_line})")
  endif()
  # 4b. mrobs-ecu itself (main loop, SocketCAN) over a real vcan0: test/can/vcan_ecu_check.py in the
  #     vcan harness (QEMU guest on CI), with the firmware object folders exported writable so the
  #     guest's process writes its .gcda files there (at its clean exit after SIGTERM/SIGINT)
  set(vcan_note "")
  set(vcan_rc null)
  if(MROBS_COV_VCAN)
    set(ecu "${bld}/firmware/port/linux/mrobs-ecu")
    set(run "${bld}/vcan-ecu-check")
    file(REMOVE_RECURSE "${run}")
    file(MAKE_DIRECTORY "${run}")
    execute_process(COMMAND "${MROBS_COV_PYTHON}" "${src}/tools/vcan/mrobs_vcan.py" run --timeout 240 --out "${run}"
        --writable "${bld}/firmware" --
        "${MROBS_COV_PYTHON}" "${src}/test/can/vcan_ecu_check.py" --ecu "${ecu}" --out "${run}"
      WORKING_DIRECTORY "${src}" RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
    set(vcan_rc ${rc})
    if(rc EQUAL 0)
      set(vcan_note " + test/can/vcan_ecu_check.py over vcan0")
    else()
      # Its pass/fail is host.can.ecu_vcan's business (timing in the emulated guest is load
      # dependent); here it only feeds counters. Said in the table and the JSON, never hidden.
      string(REGEX MATCH "vcan_ecu_check: FAIL: [^\n]*" why "${log}")
      if(why STREQUAL "")
        string(REGEX MATCH "mrobs-vcan: error: [^\n]*" why "${log}")
      endif()
      message(NOTICE "${tag}: warning: vcan_ecu_check.py with the instrumented mrobs-ecu exited ${rc} (${why}); "
                     "the port/linux figures are from that partial run")
      set(vcan_note " + test/can/vcan_ecu_check.py over vcan0 (FAILED, exit ${rc}: partial run)")
    endif()
  endif()
  string(TIMESTAMP t2 "%s")

  # 5. gcovr over firmware/ (generated/ excluded)
  file(REMOVE_RECURSE "${out}")
  file(MAKE_DIRECTORY "${out}")
  execute_process(COMMAND "${MROBS_COV_PYTHON}" -m gcovr --root "${src}" --object-directory "${bld}"
      --filter "${src}/firmware/" --exclude ".*/generated/.*" -j 2
      --json "${out}/coverage.json" --json-summary "${out}/summary.json"
      # search only the firmware libraries' and the test programs' objects (not CMake's probes)
      "${bld}/firmware" "${bld}/test"
      --html-details "${out}/index.html" --html-title "mrobs firmware line coverage"
    WORKING_DIRECTORY "${src}" RESULT_VARIABLE rc OUTPUT_VARIABLE log ERROR_VARIABLE log)
  if(NOT rc EQUAL 0)
    message(NOTICE "${log}")
    message(FATAL_ERROR "${tag}: gcovr failed (exit ${rc})")
  endif()

  # 6. per-folder table from the summary (line_total / line_covered per file)
  file(READ "${out}/summary.json" js)
  string(JSON nfiles LENGTH "${js}" files)
  set(folders core can app baselines port/linux port/cortex-m4f)
  foreach(fo IN LISTS folders)
    string(MAKE_C_IDENTIFIER "${fo}" id)
    set(tot_${id} 0)
    set(cov_${id} 0)
    set(files_${id} "")
  endforeach()
  set(seen "")
  if(nfiles GREATER 0)
    math(EXPR last "${nfiles} - 1")
    foreach(i RANGE ${last})
      string(JSON fn GET "${js}" files ${i} filename)
      string(JSON lt GET "${js}" files ${i} line_total)
      string(JSON lc GET "${js}" files ${i} line_covered)
      list(APPEND seen "${fn}")
      foreach(fo IN LISTS folders)
        string(FIND "${fn}" "firmware/${fo}/" at)
        if(at EQUAL 0)
          string(MAKE_C_IDENTIFIER "${fo}" id)
          math(EXPR tot_${id} "${tot_${id}} + ${lt}")
          math(EXPR cov_${id} "${cov_${id}} + ${lc}")
          get_filename_component(base "${fn}" NAME)
          list(APPEND files_${id} "${base}")
          break()
        endif()
      endforeach()
    endforeach()
  endif()
  # firmware C sources that no test touched (no .gcda): listed, never silently missing
  file(GLOB_RECURSE all_c LIST_DIRECTORIES false RELATIVE "${src}" "${src}/firmware/*.c")
  list(FILTER all_c EXCLUDE REGEX "/generated/")
  set(unexercised "")
  foreach(f IN LISTS all_c)
    list(FIND seen "${f}" at)
    if(at EQUAL -1)
      list(APPEND unexercised "${f}")
    endif()
  endforeach()

  # _mrobs_cov_pad(<out> <text> <width>): right-aligned in width, left-aligned for a negative width
  function(_mrobs_cov_pad out text width)
    string(LENGTH "${text}" l)
    set(w ${width})
    if(w LESS 0)
      math(EXPR w "0 - ${w}")
    endif()
    set(pad "")
    if(l LESS w)
      math(EXPR n "${w} - ${l}")
      string(REPEAT " " ${n} pad)
    endif()
    if(width LESS 0)
      set(${out} "${text}${pad}" PARENT_SCOPE)
    else()
      set(${out} "${pad}${text}" PARENT_SCOPE)
    endif()
  endfunction()
  set(table "firmware line coverage (gcovr ${bld}, tests ${test_re}: ${ctest_line}${vcan_note})\n")
  string(APPEND table "folder                     lines  covered       %   files\n")
  set(jrows "")
  set(core_pct 0)
  foreach(fo IN LISTS folders)
    string(MAKE_C_IDENTIFIER "${fo}" id)
    if(tot_${id} GREATER 0)
      math(EXPR pm "(${cov_${id}} * 1000 + ${tot_${id}} / 2) / ${tot_${id}}")
      math(EXPR pi "${pm} / 10")
      math(EXPR pf "${pm} % 10")
      set(pct "${pi}.${pf}")
      set(jpct "${pct}")
    else()
      set(pct "-")
      set(jpct "null")
      set(pm 0)
    endif()
    if(fo STREQUAL "core")
      set(core_pm "${pm}")
      set(core_pct "${pct}")
    endif()
    list(JOIN files_${id} " " fl)
    _mrobs_cov_pad(c1 "firmware/${fo}" -26)
    _mrobs_cov_pad(c2 "${tot_${id}}" 6)
    _mrobs_cov_pad(c3 "${cov_${id}}" 9)
    _mrobs_cov_pad(c4 "${pct}" 8)
    string(APPEND table "${c1}${c2}${c3}${c4}   ${fl}\n")
    if(NOT jrows STREQUAL "")
      string(APPEND jrows ",\n")
    endif()
    string(APPEND jrows "    {\"folder\": \"firmware/${fo}\", \"lines\": ${tot_${id}}, \"covered\": ${cov_${id}}, \"percent\": ${jpct}}")
  endforeach()
  string(JSON all_t GET "${js}" line_total)
  string(JSON all_c2 GET "${js}" line_covered)
  set(all_p "-")
  if(all_t GREATER 0)
    math(EXPR apm "(${all_c2} * 1000 + ${all_t} / 2) / ${all_t}")
    math(EXPR api "${apm} / 10")
    math(EXPR apf "${apm} % 10")
    set(all_p "${api}.${apf}")
  endif()
  string(APPEND table "firmware (all): ${all_t} lines, ${all_c2} covered, ${all_p} %\n")
  list(JOIN unexercised ", " unx)
  if(unexercised)
    string(APPEND table "not run by any of these tests (S32K144 image / QEMU MPS2 harness only): ${unx}\n")
  endif()
  string(TIMESTAMP t3 "%s")
  math(EXPR d_build "${t1} - ${t0}")
  math(EXPR d_test "${t2} - ${t1}")
  math(EXPR d_gcovr "${t3} - ${t2}")
  math(EXPR d_all "${t3} - ${t0}")
  string(APPEND table "time: ${d_all} s (configure+build ${d_build} s, tests incl. vcan ${d_test} s, gcovr ${d_gcovr} s); html: ${out}/index.html\n")
  file(WRITE "${out}/folders.txt" "${table}")
  set(ujson "")
  foreach(f IN LISTS unexercised)
    if(NOT ujson STREQUAL "")
      string(APPEND ujson ", ")
    endif()
    string(APPEND ujson "\"${f}\"")
  endforeach()
  file(WRITE "${out}/folders.json" "{\n  \"folders\": [\n${jrows}\n  ],\n  \"firmware\": {\"lines\": ${all_t}, \"covered\": ${all_c2}, \"percent\": ${all_p}},\n  \"not_exercised\": [${ujson}],\n  \"vcan_ecu_check_rc\": ${vcan_rc},\n  \"fail_under_core_percent\": ${MROBS_COV_FAIL_UNDER},\n  \"seconds\": ${d_all}\n}\n")
  message(NOTICE "${table}")
  math(EXPR need_pm "${MROBS_COV_FAIL_UNDER} * 10")
  if(core_pm LESS need_pm)
    message(FATAL_ERROR "${tag}: firmware/core line coverage ${core_pct} % is below ${MROBS_COV_FAIL_UNDER} %")
  endif()
  message(STATUS "${tag}: ok: firmware/core ${core_pct} % >= ${MROBS_COV_FAIL_UNDER} %")
  return()
endif()

# --------------------------------------------------------------------------- configure mode
include_guard(GLOBAL)
if(CMAKE_CROSSCOMPILING)
  return()
endif()
set(_mrobs_cov_cmd ${CMAKE_COMMAND} -DMROBS_COV_SOURCE_DIR=${CMAKE_SOURCE_DIR} -DMROBS_COV_PYTHON=${MROBS_PYTHON}
    -DMROBS_COV_BUILD_DIR=${CMAKE_SOURCE_DIR}/build/coverage -DMROBS_COV_OUT_DIR=${CMAKE_SOURCE_DIR}/out/coverage
    -DMROBS_COV_FAIL_UNDER=90 -P ${CMAKE_CURRENT_LIST_FILE})
add_custom_target(coverage COMMAND ${_mrobs_cov_cmd} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} USES_TERMINAL
  COMMENT "firmware/ line coverage (build/coverage, out/coverage)" VERBATIM)
if(MROBS_SYSTEM_TESTS AND MROBS_TREE_INDEPENDENT_TESTS)
  mrobs_add_test(NAME coverage.firmware COMMAND ${_mrobs_cov_cmd} LABELS coverage static_analysis vcan TIMEOUT 600
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  # it boots the vcan guest (vcan_ecu_check), so it takes the guest lock (mrobs_guest_test); it
  # compiles on two cores, but beside one other test rather than alone (RUN_SERIAL until
  # 2026-12-22: the guest chain waited for it anyway, and the other ctest job idled for 41-125 s)
  mrobs_guest_test(${MROBS_TEST_PREFIX}.coverage.firmware 90)
endif()

# ctest is the one test runner. Every test is registered through mrobs_add_test so its name
# carries the tree prefix (host., asan., arm.) and a label per kind.
enable_testing()

# mrobs_add_test(NAME <name> COMMAND <cmd...> [LABELS <l...>] [TIMEOUT <s>] [WORKING_DIRECTORY <d>])
function(mrobs_add_test)
  cmake_parse_arguments(T "" "NAME;TIMEOUT;WORKING_DIRECTORY" "COMMAND;LABELS" ${ARGN})
  if(NOT T_WORKING_DIRECTORY)
    set(T_WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
  endif()
  set(full "${MROBS_TEST_PREFIX}.${T_NAME}")
  add_test(NAME ${full} COMMAND ${T_COMMAND} WORKING_DIRECTORY ${T_WORKING_DIRECTORY})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  set_tests_properties(${full} PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${MROBS_TEST_PREFIX};${T_LABELS}")
endfunction()

# mrobs_add_pytest(NAME <name> PATH <file-or-dir> [LABELS ...] [TIMEOUT s]): pytest as a ctest test.
function(mrobs_add_pytest)
  cmake_parse_arguments(T "" "NAME;PATH;TIMEOUT" "LABELS;ARGS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  mrobs_add_test(NAME ${T_NAME}
    COMMAND ${CMAKE_COMMAND} -E env MROBS_BUILD_DIR=${CMAKE_BINARY_DIR} MROBS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
            ${MROBS_PYTHON} -m pytest -q -p no:cacheprovider ${T_PATH} ${T_ARGS}
    LABELS python ${T_LABELS} TIMEOUT ${T_TIMEOUT}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
endfunction()

# The host-release tree also runs the tests of the sibling trees, so that `ctest` there (and
# `tools/mrobs test`) is one run with one summary line. CTest's subdirs() in an included
# file pulls the other trees' CTestTestfile.cmake in.
function(mrobs_finish_aggregation)
  if(NOT MROBS_AGGREGATE_TREES)
    return()
  endif()
  set(inc "${CMAKE_BINARY_DIR}/mrobs_aggregate_trees.cmake")
  file(WRITE "${inc}" "# generated: tests of the sibling build trees\n")
  foreach(tree host-asan cortex-m4f)
    file(APPEND "${inc}"
      "if(EXISTS \"${CMAKE_SOURCE_DIR}/build/${tree}/CTestTestfile.cmake\")\n"
      "  subdirs(\"${CMAKE_SOURCE_DIR}/build/${tree}\")\n"
      "else()\n"
      "  message(FATAL_ERROR \"build/${tree} is not configured: run tools/mrobs build\")\n"
      "endif()\n")
  endforeach()
  set_property(DIRECTORY "${CMAKE_SOURCE_DIR}" APPEND PROPERTY TEST_INCLUDE_FILES "${inc}")
endfunction()

# mrobs_guest_test(<full test name>): a test that boots the vcan harness's QEMU guest. One guest at
# a time (a lock, not RUN_SERIAL): the guest runs QEMU's instruction-count clock with sleep=off
# (tools/vcan), so what its tests measure (latency, deadline misses, frame counts) is guest time and
# does not depend on a CPU-bound test running beside it on the other core; what does change from
# boot to boot (the phase between the ECU's and host_sim's 1 kHz timers) changes with or without
# that neighbour. Running the guest chain (~20 min of a CI run) beside the CPU-bound tests instead
# of alone is what keeps the suite inside its time budget.
# The chain is the suite's critical path: its tests get COST 1000 + their CI seconds (default 25),
# above every other test, so ctest (which starts the highest COST first when the tree has no
# CTestCostData yet, as in CI) keeps one job on the guest from the start to the end and fills
# the other with the rest, longest first.
function(mrobs_guest_test name)
  set(cost 25)
  if(ARGC GREATER 1)
    set(cost ${ARGV1})
  endif()
  math(EXPR cost "1000 + ${cost}")
  set_tests_properties(${name} PROPERTIES RESOURCE_LOCK mrobs_vcan_guest COST ${cost})
endfunction()

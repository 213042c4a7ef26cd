# tools/mrobs bench: host throughput binary (the rest of the figures come from the ARM tree and
# the golden/reference checks, gathered by mrobs_bench.py).
# The estimator runners of the scenario matrix (tools/bench/matrix.py, another component's
# files): host mrobs-bench-run and the cortex-m4f mrobs_bench_steps.elf. test/baselines adds them
# itself while this line is missing; the global property keeps it to one add_subdirectory.
get_property(_runner_added GLOBAL PROPERTY MROBS_BENCH_RUNNER_ADDED)
if(NOT _runner_added AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/runner/CMakeLists.txt AND TARGET mrobs_baselines)
  add_subdirectory(runner)
endif()

if(NOT MROBS_HOST)
  return()
endif()
add_executable(mrobs-bench-core bench_core.c)
target_link_libraries(mrobs-bench-core PRIVATE mrobs_core)
target_compile_options(mrobs-bench-core PRIVATE ${MROBS_HOST_WARNINGS})
if(TARGET mrobs_gains_default)
  target_link_libraries(mrobs-bench-core PRIVATE mrobs_gains_default)
  target_compile_definitions(mrobs-bench-core PRIVATE MROBS_HAVE_DEFAULT_GAINS)
endif()
if(MROBS_SYSTEM_TESTS)
  mrobs_add_pytest(NAME bench.report PATH tools/bench/tests LABELS bench TIMEOUT 240)
endif()

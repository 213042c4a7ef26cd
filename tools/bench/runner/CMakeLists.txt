# tools/bench/runner: the estimator runners of `tools/mrobs bench` (tools/bench/matrix.py).
#   host:       mrobs-bench-run   one estimator (ts | ekf | hpf) over a host_sim CSV
#   cortex-m4f: mrobs_bench_steps.elf   steps one estimator over a trace for count_insns.py
# Added by tools/bench/CMakeLists.txt, or (until that line exists) by test/baselines: the
# global property keeps it to one add_subdirectory per tree.
set_property(GLOBAL PROPERTY MROBS_BENCH_RUNNER_ADDED TRUE)
if(MROBS_HOST)
  add_executable(mrobs-bench-run mrobs_bench_run.c)
  target_link_libraries(mrobs-bench-run PRIVATE mrobs_baselines mrobs_core mrobs_gains_default m)
  target_compile_options(mrobs-bench-run PRIVATE ${MROBS_HOST_WARNINGS})
else()
  include(MrobsArm OPTIONAL)
  if(COMMAND mrobs_add_arm_executable)
    mrobs_add_arm_executable(NAME mrobs_bench_steps SOURCES arm_steps.c
      LIBS mrobs_baselines mrobs_core mrobs_gains_default)
    target_compile_options(mrobs_bench_steps PRIVATE -Wall -Wextra -Werror)
  endif()
endif()

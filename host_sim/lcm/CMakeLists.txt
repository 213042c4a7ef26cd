# host_sim LCM telemetry types (truth, estimate, CAN statistics), generated with lcm-gen at build
# time (cmake/MrobsLcm.cmake): C library mrobs_telemetry_lcm for mrobs-hostsim, Python package
# `mrobs` under the build tree for the demo, the plotter and the tests.
if(NOT MROBS_HOST OR NOT MROBS_LCM_FOUND)
  return()
endif()
mrobs_lcm_gen(TARGET mrobs_telemetry_lcm
  LCM_FILES truth_t.lcm estimate_t.lcm can_stats_t.lcm
  PYTHON_OUT ${CMAKE_BINARY_DIR}/python/lcmtypes)

# System tests of the whole CAN path (tools/mrobs demo over vcan0: host_sim + mrobs-ecu as two
# processes, candump cross-check, LCM log). Timing-sensitive (one emulated CPU): run serially.
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()

mrobs_add_pytest(NAME integration.demo_vcan PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_demo_vcan.py
                 LABELS integration vcan TIMEOUT 600 ARGS -s)
set_tests_properties(${MROBS_TEST_PREFIX}.integration.demo_vcan PROPERTIES RUN_SERIAL TRUE)

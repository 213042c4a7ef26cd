# vcan0 harness smoke tests (tools/vcan/mrobs_vcan.py): can-utils round trip, a 1 kHz burst of
# 10,000 frames from a C sender, and the harness's own exit-code/failure behaviour.
# One guest at a time (mrobs_guest_test, cmake/MrobsTesting.cmake).
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()

foreach(tool can_burst_tx can_burst_rx)
  add_executable(${tool} ${tool}.c)
  set_target_properties(${tool} PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  target_compile_options(${tool} PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Werror)
  target_link_libraries(${tool} PRIVATE m)
endforeach()

# the can-utils round trip and the harness's own behaviour run no binary of this tree: once, in
# host-release (MROBS_TREE_INDEPENDENT_TESTS); the burst runs this tree's sender/receiver
set(_vcan_tests burst_1khz_10000 test_vcan_burst.py 240 22)
if(MROBS_TREE_INDEPENDENT_TESTS)
  list(APPEND _vcan_tests candump_roundtrip test_vcan_candump.py 180 12
       harness_exit_codes test_vcan_harness.py 420 57)
endif()
while(_vcan_tests)
  list(POP_FRONT _vcan_tests name file timeout cost)   # cost: seconds in CI
  mrobs_add_pytest(NAME vcan.${name} PATH ${CMAKE_CURRENT_SOURCE_DIR}/${file} LABELS vcan TIMEOUT ${timeout} ARGS -s)
  mrobs_guest_test(${MROBS_TEST_PREFIX}.vcan.${name} ${cost})
endwhile()

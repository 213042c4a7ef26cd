# Soak (issue 7): tools/mrobs soak = host_sim + mrobs-ecu in real-time 1 kHz operation over vcan0,
# bars: 0 frames lost, 0 deadline misses, flat memory (tools/soak/README.md).
#   host.soak.bars  the soak's bar and memory logic on recorded stats (no CAN; seconds)
#   host.soak.60s   the 60-second soak in the vcan guest, same bars as the 10-minute one (2-5 min)
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()

if(MROBS_TREE_INDEPENDENT_TESTS) # recorded stats, no binary
  mrobs_add_pytest(NAME soak.bars PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_soak_bars.py TIMEOUT 60)
endif()
# ASan+UBSan tree: a 15 s memory-safety soak (test_soak_60s.py docstring: the real-time and memory
# bars are the release build's and are only reported there)
if(MROBS_SANITIZED)
  set(_soak soak.15s)
else()
  set(_soak soak.60s)
endif()
mrobs_add_pytest(NAME ${_soak} PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_soak_60s.py
                 LABELS vcan TIMEOUT 1100 ARGS -s)   # wall time = this host's emulation speed: 125-294 s measured
# never beside another guest; its latency and deadline bars are guest time (mrobs_guest_test)
if(MROBS_SANITIZED)
  mrobs_guest_test(${MROBS_TEST_PREFIX}.${_soak} 80)
else()
  mrobs_guest_test(${MROBS_TEST_PREFIX}.${_soak} 200)
endif()

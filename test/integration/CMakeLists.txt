# System tests of the whole CAN path (tools/mrobs demo over vcan0: host_sim + mrobs-ecu as two
# processes, candump cross-check, LCM log). One guest at a time (mrobs_guest_test).
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()

mrobs_add_pytest(NAME integration.demo_vcan PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_demo_vcan.py
                 LABELS integration vcan TIMEOUT 600 ARGS -s)
mrobs_guest_test(${MROBS_TEST_PREFIX}.integration.demo_vcan 90)
# the ECU's stored bias over three drives (three guest boots, ~75 s)
mrobs_add_pytest(NAME integration.bias_store_vcan PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_bias_store_vcan.py
                 LABELS integration vcan TIMEOUT 600 ARGS -s)
mrobs_guest_test(${MROBS_TEST_PREFIX}.integration.bias_store_vcan 75)

# Allocation test: the malloc-counting LD_PRELOAD shim (test-only). Not in the ASan tree: ASan
# replaces malloc itself and refuses a preloaded allocator (host-release runs it).
if(MROBS_SANITIZED)
  return()
endif()
add_library(mrobs_malloc_count SHARED malloc_count.c)
target_link_libraries(mrobs_malloc_count PRIVATE ${CMAKE_DL_LIBS})

target_compile_options(mrobs_malloc_count PRIVATE -Wall -Wextra -Werror)
mrobs_add_pytest(NAME integration.alloc_free PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_alloc_free.py
                 LABELS integration vcan TIMEOUT 300 ARGS -s)
mrobs_guest_test(${MROBS_TEST_PREFIX}.integration.alloc_free 36)

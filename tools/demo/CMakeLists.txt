# tools/demo: the demo front end (Python). Its offline part, the candump -> replay CSV converter,
# is tested here without any CAN; the demo itself is tested in test/integration (vcan0).
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()
mrobs_add_pytest(NAME demo.candump_to_csv PATH ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_candump_to_csv.py
                 LABELS unit TIMEOUT 60)

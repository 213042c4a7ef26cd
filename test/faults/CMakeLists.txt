# The fault-injection campaign's quick subset (tools/faults, tools/mrobs faults --quick) over a real
# vcan0 in one guest boot, plus independent checks of what it measured (test_faults_quick.py).
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()
mrobs_add_pytest(NAME faults.quick PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_faults_quick.py
                 LABELS vcan faults TIMEOUT 700 ARGS -s)   # 79-209 s measured (asan)
mrobs_guest_test(${MROBS_TEST_PREFIX}.faults.quick 140)
# the campaign's measurements on synthetic records with independently known answers (no CAN)
if(MROBS_TREE_INDEPENDENT_TESTS)
  mrobs_add_pytest(NAME faults.metrics PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_faults_metrics.py
                   LABELS unit faults TIMEOUT 60)
endif()
# the vehicle file's sprung-only outage limit against the study that chose it (core over mrobs-replay)
mrobs_add_test(NAME faults.outage_study
  COMMAND ${CMAKE_COMMAND} -E env MROBS_BUILD_DIR=${CMAKE_BINARY_DIR}
          ${MROBS_PYTHON} ${CMAKE_SOURCE_DIR}/tools/faults/outage_study.py --check-vehicle
  LABELS faults python TIMEOUT 300
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
# the outage restart (observer.h): after a 100 ms unsprung outage on the observer's own plant the
# largest error once VALID again stays below 10 mm/s (2.6-5.2 measured with the bias hold, 18.6-27.4
# without it, 2026-12-21), two roads, both sensor sets
mrobs_add_test(NAME faults.after_reinit
  COMMAND ${CMAKE_COMMAND} -E env MROBS_BUILD_DIR=${CMAKE_BINARY_DIR}
          ${MROBS_PYTHON} ${CMAKE_SOURCE_DIR}/tools/faults/outage_study.py --after-reinit --quick
          --check-after-reinit 0.010
  LABELS faults python TIMEOUT 300
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
# a blackout of every input (vcan0 down) shorter than the outage limit: on the observer's own plant
# the largest error within 200 ms after a 5-sample blackout stays below 3 mm/s (0.9-1.1 measured on
# the two paper roads, 2026-12-21; the gap fill and the unsprung gap closure of gain_table.h carry it)
mrobs_add_test(NAME faults.after_blackout
  COMMAND ${CMAKE_COMMAND} -E env MROBS_BUILD_DIR=${CMAKE_BINARY_DIR}
          ${MROBS_PYTHON} ${CMAKE_SOURCE_DIR}/tools/faults/outage_study.py --after-blackout --quick
          --check-after-blackout 0.003
  LABELS faults python TIMEOUT 300
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})

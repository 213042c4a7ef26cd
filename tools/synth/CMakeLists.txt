# tools/synth: `tools/mrobs synth` (Python). Tests only; nothing to build.
if(MROBS_HOST AND MROBS_SYSTEM_TESTS AND MROBS_TREE_INDEPENDENT_TESTS)
  # unit tests of the T-S model, the certificate check, the writers and bad-input handling
  mrobs_add_pytest(NAME synth.pytest PATH tools/synth/tests LABELS synth TIMEOUT 600)   # ~100 s expected in CI (98-180 s before 2026-12-22)
  set_tests_properties(${MROBS_TEST_PREFIX}.synth.pytest PROPERTIES COST 120)
  # the committed gains/<name>/ sets are exactly what the tool generates from their recorded inputs
  mrobs_add_test(NAME synth.check
    COMMAND ${CMAKE_COMMAND} -E env MROBS_SOURCE_DIR=${CMAKE_SOURCE_DIR}
            ${MROBS_PYTHON} ${CMAKE_SOURCE_DIR}/tools/synth/mrobs_synth.py --check -q
    LABELS synth python TIMEOUT 300 WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
endif()

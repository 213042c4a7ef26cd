# LCM harness smoke test (cmake/MrobsLcm.cmake): C publisher (lcm-gen types, _encode into a static
# buffer + lcm_publish) -> Python subscriber over udpm:// in an isolated network, plus a file:// log
# read back with lcm.EventLog. Host tree only.
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS))
  return()
endif()

mrobs_lcm_gen(TARGET mrobs_smoke_lcm LCM_FILES mrobs_smoke.lcm PYTHON_OUT ${CMAKE_CURRENT_BINARY_DIR}/lcmtypes)

add_executable(lcm_smoke_pub lcm_smoke_pub.c)
set_target_properties(lcm_smoke_pub PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(lcm_smoke_pub PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wshadow -Werror)
target_link_libraries(lcm_smoke_pub PRIVATE mrobs_smoke_lcm)

# The netns variant's multicast runs on the host in real time: serial. The guest variant also
# proves LCM works inside the vcan guest (the demo's host_sim + ECU run there): one guest at a time.
foreach(where netns guest)
  mrobs_add_pytest(NAME lcm.udpm_file_smoke_${where} PATH ${CMAKE_CURRENT_SOURCE_DIR}/test_lcm_smoke.py
                   LABELS lcm TIMEOUT 300 ARGS -s -k ${where})
endforeach()
set_tests_properties(${MROBS_TEST_PREFIX}.lcm.udpm_file_smoke_netns PROPERTIES RUN_SERIAL TRUE)
mrobs_guest_test(${MROBS_TEST_PREFIX}.lcm.udpm_file_smoke_guest)
set_tests_properties(${MROBS_TEST_PREFIX}.lcm.udpm_file_smoke_guest PROPERTIES LABELS "${MROBS_TEST_PREFIX};python;lcm;vcan")

# Security checks (issue 7, "Security"):
#   security.rx_rejects          wrong-DLC / wrong-data-id frames are rejected, counted, and never
#                                change the estimate (C, host and asan trees);
#   security.privilege           mrobs_privilege_drop: ids, groups, capabilities, no-new-privs, bad
#                                values (C, forked children, needs root);
#   security.tools_no_exec       tools/ and host_sim/ never eval/exec/unpickle or run a shell from
#                                input (check_no_exec.py + exec_allowlist.txt), and its meta-test;
#   security.ecu_unprivileged    mrobs-ecu runs as uid 65534 with no capabilities, and drops root
#                                after opening its socket (--run-as), against mrobs-hostsim over
#                                vcan0 in lock-step (vcan harness).
if(NOT MROBS_HOST)
  return()
endif()

if(TARGET mrobs_gains_default)
  add_executable(test_security_rx_rejects test_rx_rejects.c)
  target_link_libraries(test_security_rx_rejects PRIVATE mrobs_app mrobs_gains_default m)
  target_compile_options(test_security_rx_rejects PRIVATE ${MROBS_HOST_WARNINGS})
  mrobs_add_test(NAME security.rx_rejects COMMAND test_security_rx_rejects LABELS security can unit TIMEOUT 60)
endif()

# the privilege drop itself (firmware/port/linux/src/privilege.c) in forked children; needs root
# (CI runs as root), exit 77 = skipped otherwise
if(TARGET mrobs-ecu)
  set(_priv_src ${CMAKE_SOURCE_DIR}/firmware/port/linux/src)
  add_executable(test_security_privilege test_privilege.c ${_priv_src}/privilege.c)
  target_include_directories(test_security_privilege PRIVATE ${_priv_src})
  target_compile_definitions(test_security_privilege PRIVATE _GNU_SOURCE)
  target_compile_options(test_security_privilege PRIVATE ${MROBS_HOST_WARNINGS})
  mrobs_add_test(NAME security.privilege COMMAND test_security_privilege LABELS security unit TIMEOUT 30)
  set_tests_properties(${MROBS_TEST_PREFIX}.security.privilege PROPERTIES SKIP_RETURN_CODE 77)
endif()

if(MROBS_SYSTEM_TESTS)
  include(MrobsArm) # MROBS_ARM_PYTHON (stdlib-only helper scripts)
  set(_chk ${CMAKE_CURRENT_SOURCE_DIR}/check_no_exec.py)
  if(MROBS_TREE_INDEPENDENT_TESTS) # a scan of the sources
  mrobs_add_test(NAME security.tools_no_exec COMMAND ${MROBS_ARM_PYTHON} ${_chk}
    LABELS security TIMEOUT 60 WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  # the checker must name every unsafe call of the bad fixtures (and not the safe ones)
  set(_fx ${CMAKE_CURRENT_SOURCE_DIR}/fixtures)
  mrobs_add_test(NAME security.tools_no_exec_detects
    COMMAND ${MROBS_ARM_PYTHON} ${CMAKE_SOURCE_DIR}/tools/qemu/expect_exit.py --code 1
            --output-contains "bad_tool.py:11: eval:" --output-contains "bad_tool.py:12: yaml.load:"
            --output-contains "bad_tool.py:13: pickle.loads:" --output-contains "bad_tool.py:14: subprocess.run(shell=True):"
            --output-contains "bad_tool.py:15: os.system:" --output-contains "bad_tool.py:16: exec:"
            --output-contains "bad_tool.c:13: popen():" --output-contains "bad_tool.c:14: system():"
            --output-contains "FAIL: 9 problems"
            -- ${MROBS_ARM_PYTHON} ${_chk} --root ${_fx} --allowlist ${_fx}/empty_allowlist.txt bad_tool.py bad_tool.c
    LABELS security meta TIMEOUT 60)
  endif()
  # mrobs-ecu as uid 65534 (setpriv, and --run-as from root) against mrobs-hostsim, lock-step over
  # vcan0 in the harness's QEMU guest (~30 s, one vCPU)
  if(TARGET mrobs-ecu AND TARGET mrobs-hostsim)
    mrobs_add_pytest(NAME security.ecu_unprivileged PATH test/security/test_ecu_unprivileged.py
      LABELS security vcan TIMEOUT 300 ARGS -s)
    mrobs_guest_test(${MROBS_TEST_PREFIX}.security.ecu_unprivileged)
  endif()
endif()

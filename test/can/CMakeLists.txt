# Tests of the CAN interface (label can): E2E, codec vectors vs cantools/crccheck, the FlexCAN
# driver against a register fake, the application's behaviour, the DBC's bus load.
if(MROBS_HOST)
  # Host unit tests (also run in the asan tree).
  add_executable(test_can_e2e test_can_e2e.c)
  target_link_libraries(test_can_e2e PRIVATE mrobs_can)
  target_compile_options(test_can_e2e PRIVATE ${MROBS_HOST_WARNINGS})
  mrobs_add_test(NAME can.e2e COMMAND test_can_e2e LABELS can unit TIMEOUT 30)

  add_executable(test_can_app test_can_app.c test_gain_table.c)
  target_link_libraries(test_can_app PRIVATE mrobs_app mrobs_gains_default)
  target_compile_options(test_can_app PRIVATE ${MROBS_HOST_WARNINGS})
  mrobs_add_test(NAME can.app COMMAND test_can_app LABELS can unit TIMEOUT 60)

  if(TARGET mrobs_ecu_linux_logic)
    add_executable(test_can_ecu_logic test_can_ecu_logic.c)
    target_link_libraries(test_can_ecu_logic PRIVATE mrobs_ecu_linux_logic)
    target_compile_options(test_can_ecu_logic PRIVATE ${MROBS_HOST_WARNINGS})
    mrobs_add_test(NAME can.ecu_logic COMMAND test_can_ecu_logic LABELS can unit TIMEOUT 30)
  endif()

  # The S32K144 FlexCAN driver, compiled for the host against the register fake.
  set(_m4 ${CMAKE_SOURCE_DIR}/firmware/port/cortex-m4f)
  add_executable(test_flexcan_fake test_flexcan_fake.c flexcan_fake.c test_gain_table.c
                 ${_m4}/src/flexcan.c ${_m4}/src/ecu_port.c)
  target_include_directories(test_flexcan_fake PRIVATE ${_m4}/include)
  target_compile_definitions(test_flexcan_fake PRIVATE MROBS_REG_FAKE=1)
  target_link_libraries(test_flexcan_fake PRIVATE mrobs_app)
  target_compile_options(test_flexcan_fake PRIVATE ${MROBS_HOST_WARNINGS})
  mrobs_add_test(NAME can.flexcan_fake COMMAND test_flexcan_fake LABELS can unit TIMEOUT 30)

  add_executable(mrobs_can_vector_tool can_vector_tool.c)
  target_link_libraries(mrobs_can_vector_tool PRIVATE mrobs_can)
  target_compile_options(mrobs_can_vector_tool PRIVATE ${MROBS_HOST_WARNINGS})

  if(MROBS_SYSTEM_TESTS)
    mrobs_add_pytest(NAME can.codec_vectors PATH test/can/test_codec_vectors.py LABELS can TIMEOUT 120)
    mrobs_add_pytest(NAME can.dbc_busload PATH test/can/test_dbc_busload.py LABELS can TIMEOUT 60)
    mrobs_add_pytest(NAME can.ecu_cli PATH test/can/test_ecu_cli.py LABELS can TIMEOUT 60)
    # mrobs-ecu on a real vcan0 (QEMU guest on hosts without kernel CAN): ~30 s, one vCPU.
    mrobs_add_pytest(NAME can.ecu_vcan PATH test/can/test_ecu_vcan.py LABELS can vcan TIMEOUT 300 ARGS -s)
    mrobs_guest_test(${MROBS_TEST_PREFIX}.can.ecu_vcan 50)
  endif()
endif()

# The same E2E, application and driver-fake tests on the Cortex-M4F (qemu-system-arm
# -M mps2-an386): the C code is checked on the target's compiler, ABI and FPU as well.
if(CMAKE_CROSSCOMPILING)
  include(MrobsArm)
  mrobs_add_arm_test(NAME can.e2e SOURCES test_can_e2e.c LIBS mrobs_can LABELS can TIMEOUT 60)
  mrobs_add_arm_test(NAME can.app SOURCES test_can_app.c test_gain_table.c LIBS mrobs_app mrobs_gains_default
                     LABELS can TIMEOUT 120)
  set(_m4 ${CMAKE_SOURCE_DIR}/firmware/port/cortex-m4f)
  mrobs_add_arm_test(NAME can.flexcan_fake
                     SOURCES test_flexcan_fake.c flexcan_fake.c test_gain_table.c
                             ${_m4}/src/flexcan.c ${_m4}/src/ecu_port.c
                     LIBS mrobs_app LABELS can TIMEOUT 120)
  target_include_directories(can_flexcan_fake PRIVATE ${_m4}/include)
  target_compile_definitions(can_flexcan_fake PRIVATE MROBS_REG_FAKE=1)

  # Cost of one complete 1 kHz task (frames in, step, output out) with the default gains,
  # from QEMU's execution trace; fails above 40,000 instructions (arm_task_cost.py).
  if(EXISTS "${CMAKE_SOURCE_DIR}/gains/default/CMakeLists.txt")
    mrobs_add_arm_executable(NAME bench_app_task SOURCES bench_app_task.c
                             LIBS mrobs_app mrobs_gains_default)
    mrobs_firmware_target(bench_app_task)
    mrobs_add_test(NAME can.task_cost
      COMMAND ${MROBS_ARM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/arm_task_cost.py
              --qemu ${MROBS_QEMU_SYSTEM_ARM} --elf $<TARGET_FILE:bench_app_task> --nm ${CMAKE_NM}
              --json ${CMAKE_CURRENT_BINARY_DIR}/task_cost.json
      LABELS can arm TIMEOUT 300)
  endif()
endif()

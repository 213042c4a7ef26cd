# Cortex-M4F images under qemu-system-arm -M mps2-an386 (the port in firmware/port/qemu-mps2).
#
#   mrobs_add_arm_executable(NAME <n> SOURCES <src...> [LIBS <lib...>])
#       <n>.elf linked with the mps2-an386 startup, linker script and semihosting layer
#       (target mrobs_qemu_mps2), --gc-sections; `arm-none-eabi-size` runs after every link so
#       each firmware image's size is in the build log ("mrobs-size: <n>: text data bss").
#   mrobs_add_arm_test(NAME <n> SOURCES <src...> [LIBS <lib...>] [ARGS <a...>] [TIMEOUT <s>]
#                      [LABELS <l...>])
#       builds the image (target <n> with dots replaced by '_', file <target>.elf) and registers
#       ctest test arm.<n> (label arm) that runs it under QEMU via
#       tools/qemu/run_arm_image.py; the image's exit code (main's return value, 250 for a
#       HardFault, ...) is the test's exit code. ARGS reach the image as its semihosting command
#       line (mrobs_qemu_argv()), after the image name.
#   mrobs_arm_runner_command(<out-var> <target> [ARGS <a...>] [TIMEOUT <s>])
#       the runner command line for an image, for tests that want to wrap it (meta-tests).
#
# Instruction counting (benchmarks): MROBS_INSN_COUNT_SCRIPT (tools/qemu/count_insns.py),
# MROBS_INSN_COUNT_PLUGIN (the host-built TCG plugin .so) and target mrobs_insn_count_plugin
# (add_dependencies on it). Example test command:
#   ${MROBS_ARM_PYTHON} ${MROBS_INSN_COUNT_SCRIPT} --plugin ${MROBS_INSN_COUNT_PLUGIN}
#       --elf $<TARGET_FILE:img> --function my_fn --out per_call.txt
# All functions are no-ops on the host trees (CMAKE_CROSSCOMPILING off).
# Per directory: the variables below must be visible wherever the module is included.
include_guard(DIRECTORY)

get_filename_component(MROBS_ARM_SOURCE_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
set(MROBS_ARM_LINKER_SCRIPT "${MROBS_ARM_SOURCE_ROOT}/firmware/port/qemu-mps2/mps2_an386.ld")
set(MROBS_ARM_RUNNER "${MROBS_ARM_SOURCE_ROOT}/tools/qemu/run_arm_image.py")
set(MROBS_INSN_COUNT_SCRIPT "${MROBS_ARM_SOURCE_ROOT}/tools/qemu/count_insns.py")
set(MROBS_INSN_COUNT_PLUGIN "${CMAKE_BINARY_DIR}/tools/qemu/libmrobs_insn_count.so")
set(MROBS_ARM_DEFAULT_TIMEOUT 60)

# The runner scripts use only the standard library: the venv python if it is there, else python3.
if(DEFINED MROBS_PYTHON AND EXISTS "${MROBS_PYTHON}")
  set(MROBS_ARM_PYTHON "${MROBS_PYTHON}")
else()
  find_program(MROBS_ARM_PYTHON3 NAMES python3 REQUIRED)
  set(MROBS_ARM_PYTHON "${MROBS_ARM_PYTHON3}")
endif()

if(CMAKE_CROSSCOMPILING)
  find_program(MROBS_QEMU_SYSTEM_ARM NAMES qemu-system-arm)
  if(NOT MROBS_QEMU_SYSTEM_ARM)
    # Configure still works (images build); the runner then fails each test with this reason.
    message(WARNING "qemu-system-arm not found: arm tests will fail (run tools/mrobs setup)")
    set(MROBS_QEMU_SYSTEM_ARM "qemu-system-arm")
  endif()
  if(NOT CMAKE_SIZE)
    find_program(CMAKE_SIZE NAMES arm-none-eabi-size REQUIRED)
  endif()
endif()

function(mrobs_add_arm_executable)
  if(NOT CMAKE_CROSSCOMPILING)
    return()
  endif()
  cmake_parse_arguments(A "" "NAME" "SOURCES;LIBS" ${ARGN})
  if(NOT A_NAME OR NOT A_SOURCES)
    message(FATAL_ERROR "mrobs_add_arm_executable: NAME and SOURCES are required")
  endif()
  add_executable(${A_NAME} ${A_SOURCES})
  set_target_properties(${A_NAME} PROPERTIES SUFFIX ".elf" LINK_DEPENDS "${MROBS_ARM_LINKER_SCRIPT}")
  target_link_libraries(${A_NAME} PRIVATE ${A_LIBS} mrobs_qemu_mps2)
  # -u pulls the vector table (and with it Reset_Handler) out of the static library; newlib-nano
  # and libnosys satisfy libc references without semihosting stdio (use mrobs_semihost_*).
  target_link_options(${A_NAME} PRIVATE
    -T${MROBS_ARM_LINKER_SCRIPT} -nostartfiles --specs=nano.specs --specs=nosys.specs
    -Wl,--gc-sections -Wl,-u,mrobs_vectors -Wl,-Map=$<TARGET_FILE_DIR:${A_NAME}>/${A_NAME}.map)
  add_custom_command(TARGET ${A_NAME} POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E echo "mrobs-size: ${A_NAME}.elf (arm-none-eabi-size, bytes):"
    COMMAND ${CMAKE_SIZE} --format=berkeley $<TARGET_FILE:${A_NAME}>
    VERBATIM)
endfunction()

function(mrobs_arm_runner_command out_var target)
  cmake_parse_arguments(R "" "TIMEOUT" "ARGS" ${ARGN})
  if(NOT R_TIMEOUT)
    set(R_TIMEOUT ${MROBS_ARM_DEFAULT_TIMEOUT})
  endif()
  # QEMU gets a little less than ctest's limit so the runner can still report the timeout.
  math(EXPR qemu_timeout "${R_TIMEOUT} * 9 / 10")
  set(cmd ${MROBS_ARM_PYTHON} ${MROBS_ARM_RUNNER} --qemu ${MROBS_QEMU_SYSTEM_ARM}
          --timeout ${qemu_timeout} $<TARGET_FILE:${target}>)
  if(R_ARGS)
    list(APPEND cmd -- ${R_ARGS})
  endif()
  set(${out_var} ${cmd} PARENT_SCOPE)
endfunction()

function(mrobs_add_arm_test)
  if(NOT CMAKE_CROSSCOMPILING)
    return()
  endif()
  cmake_parse_arguments(A "" "NAME;TIMEOUT" "SOURCES;LIBS;ARGS;LABELS" ${ARGN})
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT ${MROBS_ARM_DEFAULT_TIMEOUT})
  endif()
  string(REPLACE "." "_" target "${A_NAME}")
  mrobs_add_arm_executable(NAME ${target} SOURCES ${A_SOURCES} LIBS ${A_LIBS})
  mrobs_arm_runner_command(cmd ${target} ARGS ${A_ARGS} TIMEOUT ${A_TIMEOUT})
  mrobs_add_test(NAME ${A_NAME} COMMAND ${cmd} LABELS arm ${A_LABELS} TIMEOUT ${A_TIMEOUT})
endfunction()

# QEMU harness tools: the image runner (run_arm_image.py), the instruction-count TCG plugin and
# its front end (count_insns.py). The plugin is a HOST shared object loaded by qemu-system-arm,
# so in the cross-compiling cortex-m4f tree it is built with the host C compiler directly.
include(MrobsArm)

if(CMAKE_CROSSCOMPILING)
  find_program(MROBS_HOST_CC NAMES cc gcc clang REQUIRED)
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/insn_count.c)
  add_custom_command(
    OUTPUT ${MROBS_INSN_COUNT_PLUGIN}
    COMMAND ${MROBS_HOST_CC} -std=c11 -O2 -g -Wall -Wextra -Wpedantic -Werror -fPIC -shared
            -fvisibility=hidden -o ${MROBS_INSN_COUNT_PLUGIN} ${src}
    DEPENDS ${src}
    COMMENT "Building QEMU TCG plugin libmrobs_insn_count.so (host compiler ${MROBS_HOST_CC})"
    VERBATIM)
  add_custom_target(mrobs_insn_count_plugin ALL DEPENDS ${MROBS_INSN_COUNT_PLUGIN})
endif()

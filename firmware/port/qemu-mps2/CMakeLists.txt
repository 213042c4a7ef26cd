# Test/benchmark port for qemu-system-arm -M mps2-an386: startup, linker script, semihosting.
# Cortex-M4F tree only; images link it through mrobs_add_arm_executable (cmake/MrobsArm.cmake).
include(MrobsArm)

if(CMAKE_CROSSCOMPILING)
  add_library(mrobs_qemu_mps2 STATIC startup.c semihost.c)
  target_include_directories(mrobs_qemu_mps2 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  mrobs_firmware_target(mrobs_qemu_mps2)
endif()

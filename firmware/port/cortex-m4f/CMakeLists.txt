# The mrobs ECU image for the NXP S32K144 (Cortex-M4F, FlexCAN0 with CAN FD): startup, linker
# script, board bring-up (watchdog, SOSC/SPLL 80 MHz, SysTick 1 kHz), the FlexCAN driver at
# register level, and the same application as mrobs-ecu. Cortex-M4F tree only; the driver is
# also compiled on the host against a register fake (test/can, test_flexcan_fake).
if(NOT CMAKE_CROSSCOMPILING)
  return()
endif()

set(_img mrobs-ecu-s32k144)
add_executable(${_img}
  src/startup_s32k144.c
  src/board.c
  src/flexcan.c
  src/ecu_port.c
  src/main.c)
set_target_properties(${_img} PROPERTIES SUFFIX ".elf"
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/s32k144.ld)
target_include_directories(${_img} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(${_img} PRIVATE mrobs_app)
mrobs_firmware_target(${_img})
target_link_options(${_img} PRIVATE
  -T${CMAKE_CURRENT_SOURCE_DIR}/s32k144.ld -nostartfiles --specs=nano.specs --specs=nosys.specs
  -Wl,--gc-sections -Wl,-Map=$<TARGET_FILE_DIR:${_img}>/${_img}.map)
if(EXISTS "${CMAKE_SOURCE_DIR}/gains/default/CMakeLists.txt")
  target_link_libraries(${_img} PRIVATE mrobs_gains_default)
  target_compile_definitions(${_img} PRIVATE MROBS_ECU_HAVE_DEFAULT_GAINS=1)
else()
  message(WARNING "gains/default not present: ${_img} is built without a gain table (CONFIG_FAULT)")
endif()
add_custom_command(TARGET ${_img} POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E echo "mrobs-size: ${_img}.elf (arm-none-eabi-size, bytes):"
  COMMAND ${CMAKE_SIZE} --format=berkeley $<TARGET_FILE:${_img}>
  VERBATIM)

# The image's layout, checked on the ELF: vector table at 0 with the reset vector in flash and
# the stack top in SRAM, flash configuration field at 0x400 with FSEC = 0xFE (unsecured), sizes
# within the part.
mrobs_add_test(NAME can.s32k144_image
  COMMAND ${MROBS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_image.py --elf $<TARGET_FILE:${_img}>
          --readelf ${CMAKE_READELF} --size ${CMAKE_SIZE}
  LABELS can arm TIMEOUT 60)

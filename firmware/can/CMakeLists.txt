# mrobs_can: the CAN interface of the observer ECU, from firmware/can/mrobs.dbc (single source of
# truth). Pack/unpack is generated at build time by cantools (`generate_c_source --use-round`,
# via gen_can.py, which also emits the E2E constants from the DBC attributes) into the build
# tree; nothing generated is committed. Built for the host and the Cortex-M4F trees.
set(MROBS_CAN_DBC "${CMAKE_CURRENT_SOURCE_DIR}/mrobs.dbc" CACHE INTERNAL "The mrobs DBC")
set(MROBS_CAN_GEN_DIR "${CMAKE_CURRENT_BINARY_DIR}/generated")
set(_gen_outputs ${MROBS_CAN_GEN_DIR}/mrobs_can.c ${MROBS_CAN_GEN_DIR}/mrobs_can.h
                 ${MROBS_CAN_GEN_DIR}/mrobs_can_e2e_cfg.h)
add_custom_command(
  OUTPUT ${_gen_outputs}
  COMMAND ${MROBS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/gen_can.py
          --dbc ${MROBS_CAN_DBC} --out-dir ${MROBS_CAN_GEN_DIR}
  DEPENDS ${MROBS_CAN_DBC} ${CMAKE_CURRENT_SOURCE_DIR}/gen_can.py
  COMMENT "cantools generate_c_source --use-round: mrobs.dbc -> mrobs_can.[ch], E2E constants"
  VERBATIM)
add_custom_target(mrobs_can_generated DEPENDS ${_gen_outputs})

add_library(mrobs_can STATIC
  src/can_e2e.c
  src/can_frame.c
  src/can_msgs.c
  ${MROBS_CAN_GEN_DIR}/mrobs_can.c)
add_dependencies(mrobs_can mrobs_can_generated)
target_include_directories(mrobs_can PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${MROBS_CAN_GEN_DIR})
mrobs_firmware_target(mrobs_can)
# The generated encoders call round() (--use-round).
target_link_libraries(mrobs_can PUBLIC m)

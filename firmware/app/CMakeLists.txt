# mrobs_app: the ECU application (1 kHz observer task), hardware-independent. Links the observer
# core and the CAN layer; a port (firmware/port/linux, firmware/port/cortex-m4f) supplies the
# mrobs_app_port_t functions and the gain table. Built for the host and the Cortex-M4F trees.
add_library(mrobs_app STATIC src/app.c)
target_include_directories(mrobs_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mrobs_app PUBLIC mrobs_core mrobs_can)
mrobs_firmware_target(mrobs_app)

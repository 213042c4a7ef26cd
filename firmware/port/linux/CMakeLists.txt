# mrobs-ecu: the ECU application as a Linux process on SocketCAN (host trees only).
if(NOT MROBS_HOST OR NOT CMAKE_SYSTEM_NAME STREQUAL "Linux")
  return()
endif()

# Pure-logic parts, unit-tested on the host without kernel CAN (test/can).
add_library(mrobs_ecu_linux_logic STATIC src/lockstep.c src/latency.c src/retain.c)
target_link_libraries(mrobs_ecu_linux_logic PUBLIC mrobs_core) # retain.c: mrobs_crc32
target_include_directories(mrobs_ecu_linux_logic PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
mrobs_firmware_target(mrobs_ecu_linux_logic)

add_executable(mrobs-ecu src/ecu_main.c src/socketcan.c src/privilege.c)
target_link_libraries(mrobs-ecu PRIVATE mrobs_app mrobs_ecu_linux_logic m) # m: the report's sqrt
# POSIX/Linux APIs (timerfd, clock_gettime, sigaction) on top of the C99 firmware warning set.
target_compile_definitions(mrobs-ecu PRIVATE _GNU_SOURCE)
mrobs_firmware_target(mrobs-ecu)
if(EXISTS "${CMAKE_SOURCE_DIR}/gains/default/CMakeLists.txt")
  target_link_libraries(mrobs-ecu PRIVATE mrobs_gains_default)
  target_compile_definitions(mrobs-ecu PRIVATE MROBS_ECU_HAVE_DEFAULT_GAINS=1)
else()
  message(WARNING "gains/default not present: mrobs-ecu is built without a gain table and "
                  "reports CONFIG_FAULT")
endif()

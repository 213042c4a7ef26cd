# mrobs-hostsim: the host_sim plant as a CAN node (sensors + damper controller) driving the
# observer ECU over SocketCAN; LCM telemetry when the tree has LCM (host_sim/lcm). Host only.
if(NOT MROBS_HOST)
  return()
endif()

add_executable(mrobs-hostsim src/mrobs_hostsim.c src/can_link.c src/hostsim_stats.c src/hostsim_faults.c)
target_link_libraries(mrobs-hostsim PRIVATE mrobs_plant mrobs_can m)
if(TARGET mrobs_telemetry_lcm)
  target_link_libraries(mrobs-hostsim PRIVATE mrobs_telemetry_lcm)
  target_compile_definitions(mrobs-hostsim PRIVATE MROBS_HAVE_LCM=1)
endif()
set_target_properties(mrobs-hostsim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
# SocketCAN, timerfd, CMSG: Linux/POSIX interfaces beyond C99.
target_compile_definitions(mrobs-hostsim PRIVATE _GNU_SOURCE)
target_compile_options(mrobs-hostsim PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
  -Wshadow -Werror -Wno-format-truncation -ffp-contract=off)

if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/CMakeLists.txt")
  add_subdirectory(tests)
endif()

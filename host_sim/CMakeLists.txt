# host_sim: quarter-car MR-damper plant (library mrobs_plant) and the batch CLI mrobs-sim.
# Host only (double precision, libm, stdio, cJSON). The CAN-side sim and LCM telemetry link
# mrobs_plant and drive it one step at a time (include/mrobs/plant.h).
if(NOT MROBS_HOST)
  return()
endif()

find_package(cJSON REQUIRED)   # Debian libcjson-dev (tools/setup/apt-packages.txt)

add_library(mrobs_plant STATIC
  src/plant.c
  src/road.c
  src/scenario.c
  src/sim_params.c
  src/sim_rng.c)
target_include_directories(mrobs_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mrobs_plant PUBLIC m PRIVATE cjson)
set_target_properties(mrobs_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_definitions(mrobs_plant PRIVATE _POSIX_C_SOURCE=200809L)
# Host tool (double precision, libm, stdio), but held to the firmware warning set; only
# -Wformat-truncation is off: error messages are cut to one line on purpose.
target_compile_options(mrobs_plant PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
  -Wfloat-equal -Wshadow -Werror -Wno-format-truncation -ffp-contract=off)

add_executable(mrobs-sim src/mrobs_sim_main.c)
target_link_libraries(mrobs-sim PRIVATE mrobs_plant)
set_target_properties(mrobs-sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_definitions(mrobs-sim PRIVATE _POSIX_C_SOURCE=200809L)
target_compile_options(mrobs-sim PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
  -Wfloat-equal -Wshadow -Werror -Wno-format-truncation -ffp-contract=off)

# LCM telemetry types (host_sim/lcm, generated with the project's mrobs_lcm_gen()); nothing in
# mrobs_plant depends on them.
if(COMMAND mrobs_lcm_gen AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/lcm/CMakeLists.txt")
  add_subdirectory(lcm)
endif()
# mrobs-sim --lcm-log: the truth_t log of a batch run, when the tree has the LCM types.
if(TARGET mrobs_telemetry_lcm)
  target_link_libraries(mrobs-sim PRIVATE mrobs_telemetry_lcm)
  target_compile_definitions(mrobs-sim PRIVATE MROBS_HAVE_LCM=1)
endif()

if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/CMakeLists.txt")
  add_subdirectory(tests)
endif()

# The CAN-side sim process (mrobs-hostsim), after lcm/ so it can link the telemetry types.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/can/CMakeLists.txt")
  add_subdirectory(can)
endif()

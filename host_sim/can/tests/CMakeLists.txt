# Unit tests of mrobs-hostsim's pure parts (no CAN needed).
add_executable(test_hostsim_stats test_hostsim_stats.c ../src/hostsim_stats.c)
target_include_directories(test_hostsim_stats PRIVATE ../src)
target_link_libraries(test_hostsim_stats PRIVATE m)
set_target_properties(test_hostsim_stats PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(test_hostsim_stats PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
  -Wshadow -Werror -ffp-contract=off)
mrobs_add_test(NAME hostsim.stats COMMAND test_hostsim_stats LABELS unit TIMEOUT 30)

add_executable(test_hostsim_faults test_hostsim_faults.c ../src/hostsim_faults.c)
target_include_directories(test_hostsim_faults PRIVATE ../src)
target_link_libraries(test_hostsim_faults PRIVATE mrobs_plant mrobs_can m)
set_target_properties(test_hostsim_faults PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(test_hostsim_faults PRIVATE -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion
  -Wshadow -Werror -ffp-contract=off)
mrobs_add_test(NAME hostsim.faults COMMAND test_hostsim_faults LABELS unit TIMEOUT 30)

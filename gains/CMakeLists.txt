# mrobs_add_gain_set_test(<name> [ARGS ...]): the generated table of gains/<name>/ (library
# mrobs_gains_<name>, header mrobs_gains_<name>.h) checked in memory by test_gain_set.c: CRC,
# header macros, contract fields, the core's own validation, and ARGS (a profile's envelope).
function(mrobs_add_gain_set_test name)
  cmake_parse_arguments(G "" "" "ARGS" ${ARGN})
  if(NOT MROBS_HOST OR NOT TARGET mrobs_core)
    return()
  endif()
  string(TOUPPER "${name}" up)
  set(exe test_gains_${name}_table)
  add_executable(${exe} ${PROJECT_SOURCE_DIR}/gains/test_gain_set.c)
  target_link_libraries(${exe} PRIVATE mrobs_gains_${name} mrobs_core)
  target_compile_definitions(${exe} PRIVATE
    "MROBS_GAINS_HEADER=\"mrobs_gains_${name}.h\"" MROBS_GAINS_TABLE=mrobs_gains_${name}
    MROBS_GAINS_CRC32=MROBS_GAINS_${up}_CRC32 MROBS_GAINS_N_STATES=MROBS_GAINS_${up}_N_STATES)
  mrobs_firmware_target(${exe})
  mrobs_add_test(NAME gains.${name}_table COMMAND ${exe} ${G_ARGS} LABELS synth unit TIMEOUT 10)
endfunction()

# Every sub-folder with a CMakeLists.txt is a component of this folder; each decides itself
# whether it builds for the host, for the Cortex-M4F tree, or both (MROBS_HOST).
file(GLOB _children LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/*")
list(SORT _children)
foreach(_child IN LISTS _children)
  if(IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${_child}" AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${_child}/CMakeLists.txt")
    add_subdirectory(${_child})
  endif()
endforeach()

# tools/mrobs faults: the fault-injection campaign (Python front end, guest session runner) and
# its one C helper, the corrupted gain-table blob writer. Tests: test/faults.
if(NOT MROBS_HOST)
  return()
endif()
if(EXISTS "${CMAKE_SOURCE_DIR}/gains/default/CMakeLists.txt")
  add_executable(mrobs-fault-gainblob gainblob.c)
  target_link_libraries(mrobs-fault-gainblob PRIVATE mrobs_gains_default mrobs_core m)
  target_compile_options(mrobs-fault-gainblob PRIVATE ${MROBS_HOST_WARNINGS})
  set_target_properties(mrobs-fault-gainblob PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
endif()

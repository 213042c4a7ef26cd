# mrobs_baselines: the estimators the T-S core is benchmarked against (ekf, hpf; baselines.h,
# README.md). C99, allocation-free, built for the host and the Cortex-M4F trees.
add_library(mrobs_baselines STATIC src/ekf.c src/hpf.c)
target_include_directories(mrobs_baselines PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mrobs_baselines PUBLIC mrobs_core)
mrobs_firmware_target(mrobs_baselines)
target_compile_options(mrobs_baselines PRIVATE -fstack-usage)
if(COMMAND mrobs_add_allocator_guard)
  mrobs_add_allocator_guard(mrobs_baselines)
endif()
# Like the core: no libm, no allocator, no stdio; only memcpy/memset and the core's table check.
# (not in the sanitizer tree: instrumentation adds __asan_* references)
if(CMAKE_NM AND NOT CMAKE_C_FLAGS MATCHES "sanitize"
   AND EXISTS ${PROJECT_SOURCE_DIR}/firmware/core/cmake/check_undefined_symbols.cmake)
  mrobs_add_test(NAME baselines.undefined_symbols
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:mrobs_baselines>
            -DALLOWED=memcpy,memset,mrobs_table_check
            -P ${PROJECT_SOURCE_DIR}/firmware/core/cmake/check_undefined_symbols.cmake
    LABELS baselines unit)
endif()

# mrobs_core: the observer (C99, allocation-free), built for the host and the Cortex-M4F trees.
add_library(mrobs_core STATIC src/observer.c)
target_include_directories(mrobs_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
mrobs_firmware_target(mrobs_core)
# Stack use of every function, written next to the object (observer.c.su); tools/bench reads it.
target_compile_options(mrobs_core PRIVATE -fstack-usage)
# Form 2's sqrtf is the VSQRT.F32 / sqrtss instruction in optimised builds (-fno-math-errno; the
# undefined-symbols test below proves no libm call there); unoptimised sanitizer and coverage
# builds may still call libm's sqrtf, so host links get libm.
if(MROBS_HOST)
  target_link_libraries(mrobs_core PUBLIC m)
endif()

include(MrobsGuards OPTIONAL)
if(COMMAND mrobs_add_allocator_guard)
  mrobs_add_allocator_guard(mrobs_core)
endif()

# The core may call nothing but memcpy/memset (no libm, no allocator, no stdio): checked on the
# archive of this tree (on the ARM tree this is the `nm` check of the issue).
if(CMAKE_NM AND NOT CMAKE_C_FLAGS MATCHES "sanitize")
  mrobs_add_test(NAME core.undefined_symbols
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:mrobs_core>
            -DALLOWED=memcpy,memset
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_undefined_symbols.cmake
    LABELS core unit)
endif()

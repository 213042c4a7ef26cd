# Self-test of the allocator guard (cmake/MrobsGuards.cmake), in every tree (host and ARM): a
# clean library passes; libraries that call malloc, strdup or operator new[] make the guard fail
# with a reason line naming the symbol (meta-tests require exactly that failure).
include(MrobsGuards)
include(MrobsArm) # MROBS_ARM_PYTHON (stdlib-only helper scripts)

set(expect ${MROBS_ARM_PYTHON} ${CMAKE_SOURCE_DIR}/tools/qemu/expect_exit.py)

add_library(mrobs_guard_fixture_clean STATIC guard_clean.c)
mrobs_firmware_target(mrobs_guard_fixture_clean)
mrobs_add_allocator_guard(mrobs_guard_fixture_clean)

add_library(mrobs_guard_fixture_malloc STATIC guard_uses_malloc.c)
add_library(mrobs_guard_fixture_strdup STATIC guard_uses_strdup.c)
add_library(mrobs_guard_fixture_new STATIC guard_uses_new.cpp)
foreach(lib mrobs_guard_fixture_malloc mrobs_guard_fixture_strdup)
  target_compile_options(${lib} PRIVATE ${MROBS_HOST_WARNINGS})
  set_target_properties(${lib} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
endforeach()
target_compile_options(mrobs_guard_fixture_new PRIVATE ${MROBS_HOST_WARNINGS})

# The guard exits 1 (CMake script error) and prints one reason line per offending symbol.
mrobs_allocator_guard_command(guard_malloc mrobs_guard_fixture_malloc)
mrobs_add_test(NAME guard.detects_malloc
  COMMAND ${expect} --code 1 --output-contains "guard_uses_malloc.c.o" --output-contains ": references malloc"
          --output-contains "references free" --output-contains "uses the heap (" -- ${guard_malloc}
  LABELS guard meta TIMEOUT 60)
mrobs_allocator_guard_command(guard_strdup mrobs_guard_fixture_strdup)
mrobs_add_test(NAME guard.detects_strdup
  COMMAND ${expect} --code 1 --output-contains ": references strdup" -- ${guard_strdup}
  LABELS guard meta TIMEOUT 60)
mrobs_allocator_guard_command(guard_new mrobs_guard_fixture_new)
mrobs_add_test(NAME guard.detects_operator_new
  COMMAND ${expect} --code 1 --output-contains ": references _Zna" --output-contains ": references _ZdaPv"
          -- ${guard_new}
  LABELS guard meta TIMEOUT 60)

# (No unbalanced '[' in these strings: CMake list handling would merge the arguments.)
# The static-analysis runners (cmake/MrobsStaticAnalysis.cmake) must fail on bad code: each is run
# on a deliberately bad fixture and has to fail naming the problem (host-release tree).
if(MROBS_HOST AND MROBS_SYSTEM_TESTS AND MROBS_TREE_INDEPENDENT_TESTS AND COMMAND mrobs_static_analysis_command)
  set(fx ${CMAKE_CURRENT_SOURCE_DIR}/static_analysis_fixtures)
  mrobs_static_analysis_command(sa_cmd cppcheck FILES ${fx}/bad_cppcheck.c)
  mrobs_add_test(NAME static_analysis.cppcheck_detects_bug
    COMMAND ${expect} --code 1 --output-contains "bad_cppcheck.c:9: error:" --output-contains "[arrayIndexOutOfBounds]"
            -- ${sa_cmd}
    LABELS static_analysis meta TIMEOUT 120)
  mrobs_static_analysis_command(sa_cmd clang-tidy FILES ${fx}/bad_tidy.c)
  mrobs_add_test(NAME static_analysis.clang_tidy_detects_bug
    COMMAND ${expect} --code 1 --output-contains "bad_tidy.c:8:19: error: statement should be inside braces"
            --output-contains "bad_tidy.c:10:16: error: Division by zero" -- ${sa_cmd}
    LABELS static_analysis meta TIMEOUT 120)
  mrobs_static_analysis_command(sa_cmd format-check FILES ${fx}/bad_format.c)
  mrobs_add_test(NAME static_analysis.format_check_detects_bad_style
    COMMAND ${expect} --code 1 --output-contains "bad_format.c: not formatted" -- ${sa_cmd}
    LABELS static_analysis meta TIMEOUT 60)
endif()

# Meta-tests of the MISRA runner and of the deviation register (cmake/MrobsStaticAnalysis.cmake,
# firmware/static-analysis-suppressions.txt), host-release tree: each runs the runner on a bad
# fixture (test/guards/static_analysis_fixtures/) and must see it fail, naming the problem (and,
# for the file-scoped clang-tidy deviation, pass once the register line is there).
if(NOT (MROBS_HOST AND MROBS_SYSTEM_TESTS AND MROBS_TREE_INDEPENDENT_TESTS AND COMMAND mrobs_static_analysis_command))
  return()
endif()
include(MrobsArm) # MROBS_ARM_PYTHON (stdlib-only helper scripts)
set(expect ${MROBS_ARM_PYTHON} ${CMAKE_SOURCE_DIR}/tools/qemu/expect_exit.py)
set(fx ${CMAKE_SOURCE_DIR}/test/guards/static_analysis_fixtures)

# recursion (17.2) and goto (15.1) are found and not covered by any register line
mrobs_static_analysis_command(sa_cmd misra FILES ${fx}/bad_misra.c)
mrobs_add_test(NAME static_analysis.misra_detects_violation
  COMMAND ${expect} --code 1 --output-contains "bad_misra.c:9: misra-c2012-15.1: new finding"
          --output-contains "bad_misra.c:11: misra-c2012-17.2: new finding" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 120)

# a register line that covers no finding fails the full run (stale deviations are removed)
mrobs_static_analysis_command(sa_cmd misra EXTRA_REGISTER ${fx}/register_stale.txt)
mrobs_add_test(NAME static_analysis.misra_detects_stale_register_line
  COMMAND ${expect} --code 1 --output-contains "register_stale.txt:3: misra 15.1 firmware/core/* suppresses nothing"
          --output-contains " 1 stale register lines" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 300)

# every register line needs a reason
mrobs_static_analysis_command(sa_cmd misra FILES ${fx}/bad_misra.c EXTRA_REGISTER ${fx}/register_no_reason.txt)
mrobs_add_test(NAME static_analysis.register_requires_reason
  COMMAND ${expect} --code 1 --output-contains "register_no_reason.txt:2: reason too" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 60)

# .clang-tidy's disabled checks and the register's clang-tidy lines must be the same set
mrobs_static_analysis_command(sa_cmd clang-tidy EXTRA_REGISTER ${fx}/register_tidy_unlisted.txt)
mrobs_add_test(NAME static_analysis.clang_tidy_register_mismatch
  COMMAND ${expect} --code 1
          --output-contains "lists clang-tidy readability-magic-numbers, which .clang-tidy does not disable" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 60)

# clang-tidy file-scoped deviations: tidy_reserved.c's reserved identifier fails without a register
# line and passes with one scoped to that file
mrobs_static_analysis_command(sa_cmd clang-tidy FILES ${fx}/tidy_reserved.c)
mrobs_add_test(NAME static_analysis.clang_tidy_file_scoped_needs_line
  COMMAND ${expect} --code 1 --output-contains "tidy_reserved.c:3: clang-tidy bugprone-reserved-identifier"
          --output-contains "new finding" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 60)
mrobs_static_analysis_command(sa_cmd clang-tidy FILES ${fx}/tidy_reserved.c EXTRA_REGISTER ${fx}/register_tidy_scoped.txt)
mrobs_add_test(NAME static_analysis.clang_tidy_file_scoped_deviation
  COMMAND ${expect} --code 0 --output-contains "1 findings, all covered by file-scoped lines" -- ${sa_cmd}
  LABELS static_analysis meta TIMEOUT 60)

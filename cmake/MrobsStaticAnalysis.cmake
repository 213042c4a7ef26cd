# Static analysis of firmware/ (issue 2, item 9): clang-format, cppcheck, clang-tidy.
#
# Targets (every tree): format-check (clang-format --dry-run --Werror, style from .clang-format),
# format (clang-format -i). Host trees also: cppcheck, clang-tidy, run on the firmware/ entries of
# this tree's compile_commands.json (so they see the real -I/-D/-std of each file).
# Files under any generated/ folder are exempt from all four.
# Tests (host-release tree, MROBS_SYSTEM_TESTS): host.static_analysis.format_check,
# host.static_analysis.cppcheck, host.static_analysis.clang_tidy.
#
# The same file is the runner, as a script:
#   cmake -DMROBS_SA_MODE=<format-check|format|cppcheck|clang-tidy> -DMROBS_SA_SOURCE_DIR=<src>
#         -DMROBS_SA_BUILD_DIR=<build> -DMROBS_SA_TOOL=<exe> [-DMROBS_SA_FILES=<f1|f2..>] -P <this file>
# MROBS_SA_FILES replaces the firmware/ file set (used by the meta-tests on bad fixtures).
# Sources are listed when the target/test runs, so new files are always checked.

# --------------------------------------------------------------------------- script mode
if(CMAKE_SCRIPT_MODE_FILE AND DEFINED MROBS_SA_MODE)
  set(src "${MROBS_SA_SOURCE_DIR}")
  set(tag "static-analysis ${MROBS_SA_MODE}")
  if(NOT MROBS_SA_TOOL OR NOT EXISTS "${MROBS_SA_TOOL}")
    message(FATAL_ERROR "${tag}: tool not found ('${MROBS_SA_TOOL}'): run tools/mrobs setup")
  endif()

  set(explicit OFF)
  if(DEFINED MROBS_SA_FILES AND NOT MROBS_SA_FILES STREQUAL "")
    set(explicit ON)
    string(REPLACE "|" ";" files "${MROBS_SA_FILES}")
  endif()

  if(MROBS_SA_MODE STREQUAL "format-check" OR MROBS_SA_MODE STREQUAL "format")
    if(NOT explicit)
      file(GLOB_RECURSE files LIST_DIRECTORIES false "${src}/firmware/*.c" "${src}/firmware/*.h")
      list(FILTER files EXCLUDE REGEX "/generated/")
      list(SORT files)
    endif()
    list(LENGTH files n)
    if(n EQUAL 0)
      message(FATAL_ERROR "${tag}: no C sources found under ${src}/firmware")
    endif()
    if(MROBS_SA_MODE STREQUAL "format")
      execute_process(COMMAND "${MROBS_SA_TOOL}" -i --style=file ${files} RESULT_VARIABLE rc)
      if(NOT rc EQUAL 0)
        message(FATAL_ERROR "${tag}: clang-format -i failed (exit ${rc})")
      endif()
      message(STATUS "${tag}: formatted ${n} files")
      return()
    endif()
    execute_process(COMMAND "${MROBS_SA_TOOL}" --dry-run --Werror --style=file ${files}
      RESULT_VARIABLE rc ERROR_VARIABLE err)
    if(NOT rc EQUAL 0)
      # One reason line per file, then clang-format's own detail.
      string(REGEX MATCHALL "[^\n]*: error: code should be clang-formatted" hits "${err}")
      set(bad "")
      foreach(h IN LISTS hits)
        string(REGEX REPLACE ":[0-9]+:[0-9]+: error: code should be clang-formatted$" "" f "${h}")
        list(APPEND bad "${f}")
      endforeach()
      list(REMOVE_DUPLICATES bad)
      foreach(f IN LISTS bad)
        file(RELATIVE_PATH rel "${src}" "${f}")
        message(NOTICE "${tag}: ${rel}: not formatted (fix: cmake --build <tree> --target format)")
      endforeach()
      string(LENGTH "${err}" len)
      if(len GREATER 6000)
        string(SUBSTRING "${err}" 0 6000 err)
        string(APPEND err "\n[... clang-format output cut at 6000 characters]")
      endif()
      message(NOTICE "${err}")
      list(LENGTH bad nbad)
      message(NOTICE "${tag}: FAIL: ${nbad} of ${n} files need clang-format")
      message(FATAL_ERROR "${tag} failed")
    endif()
    message(STATUS "${tag}: ok: ${n} files formatted as .clang-format says")
    return()
  endif()

  # cppcheck / clang-tidy: translation units from compile_commands.json (or MROBS_SA_FILES).
  set(work "${MROBS_SA_BUILD_DIR}/static_analysis/${MROBS_SA_MODE}")
  file(MAKE_DIRECTORY "${work}")
  if(NOT explicit)
    set(db "${MROBS_SA_BUILD_DIR}/compile_commands.json")
    if(NOT EXISTS "${db}")
      message(FATAL_ERROR "${tag}: ${db} missing (configure the tree; CMAKE_EXPORT_COMPILE_COMMANDS is ON)")
    endif()
    file(READ "${db}" json)
    string(JSON count LENGTH "${json}")
    set(kept "")
    set(files "")
    if(count GREATER 0)
      math(EXPR last "${count} - 1")
      foreach(i RANGE ${last})
        string(JSON f GET "${json}" ${i} file)
        file(TO_CMAKE_PATH "${f}" f)
        string(FIND "${f}" "${src}/firmware/" at)
        if(at EQUAL 0 AND NOT f MATCHES "/generated/" AND f MATCHES "\\.c$")
          string(JSON entry GET "${json}" ${i})
          list(FIND files "${f}" seen)
          if(seen EQUAL -1)
            list(APPEND files "${f}")
            string(REPLACE ";" "\\;" entry "${entry}")
            list(APPEND kept "${entry}")
          endif()
        endif()
      endforeach()
    endif()
    list(LENGTH files n)
    if(n EQUAL 0)
      message(FATAL_ERROR "${tag}: ${db} has no firmware/ translation units (is firmware/ built in this tree?)")
    endif()
    list(JOIN kept ",\n" body)
    file(WRITE "${work}/compile_commands.json" "[\n${body}\n]\n")
  endif()
  list(LENGTH files n)

  if(MROBS_SA_MODE STREQUAL "cppcheck")
    if(explicit)
      set(input ${files})
    else()
      set(input "--project=${work}/compile_commands.json")
    endif()
    # warning/style/performance/portability; missingIncludeSystem: cppcheck need not parse libc.
    execute_process(COMMAND "${MROBS_SA_TOOL}" ${input} --std=c99 --enable=warning,style,performance,portability
        --inline-suppr --error-exitcode=1 --quiet --suppress=missingIncludeSystem --suppress=*:*/generated/*
        "--cppcheck-build-dir=${work}" -j 2
        "--template={file}:{line}: {severity}: {message} [{id}]"
      RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  elseif(MROBS_SA_MODE STREQUAL "clang-tidy")
    # Checks come from the nearest .clang-tidy (the repo root's); its WarningsAsErrors is '*'.
    # Report findings in the firmware's own headers too: the folders of firmware/**/*.h outside
    # generated/ (LLVM regexes have no look-ahead, so the folders are listed).
    file(GLOB_RECURSE headers LIST_DIRECTORIES false "${src}/firmware/*.h")
    list(FILTER headers EXCLUDE REGEX "/generated/")
    set(dirs "")
    foreach(h IN LISTS headers)
      get_filename_component(d "${h}" DIRECTORY)
      string(REGEX REPLACE "([][+.*()^$?|\\{}])" "\\\\\\1" d "${d}")
      list(APPEND dirs "${d}")
    endforeach()
    list(REMOVE_DUPLICATES dirs)
    list(JOIN dirs "|" alt)
    set(header_filter "--header-filter=^(${alt})/[^/]+$")
    if(explicit)
      execute_process(COMMAND "${MROBS_SA_TOOL}" --quiet ${header_filter} ${files} -- -std=c99
        RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
    else()
      execute_process(COMMAND "${MROBS_SA_TOOL}" --quiet ${header_filter} -p "${work}" ${files}
        RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
    endif()
  else()
    message(FATAL_ERROR "${tag}: unknown mode")
  endif()
  if(NOT out STREQUAL "")
    message(NOTICE "${out}")
  endif()
  # clang-tidy prints "N warnings generated." for suppressed system-header noise: drop it.
  string(REGEX REPLACE "[0-9]+ warnings? (and [0-9]+ errors? )?generated\\.\n?" "" err "${err}")
  string(STRIP "${err}" err)
  if(NOT err STREQUAL "")
    message(NOTICE "${err}")
  endif()
  if(NOT rc EQUAL 0)
    message(NOTICE "${tag}: FAIL: findings (exit ${rc}, ${n} translation units checked); see the lines above")
    message(FATAL_ERROR "${tag} failed")
  endif()
  message(STATUS "${tag}: ok: ${n} translation units, no findings")
  return()
endif()

# --------------------------------------------------------------------------- configure mode
include_guard(GLOBAL)

find_program(MROBS_CLANG_FORMAT NAMES clang-format clang-format-14)
find_program(MROBS_CLANG_TIDY NAMES clang-tidy clang-tidy-14)
find_program(MROBS_CPPCHECK NAMES cppcheck)

set(_mrobs_sa_script "${CMAKE_CURRENT_LIST_FILE}")
get_filename_component(_mrobs_sa_src "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

# mrobs_static_analysis_command(<out-var> <mode> [FILES <f...>]): the runner command line.
function(mrobs_static_analysis_command out_var mode)
  cmake_parse_arguments(S "" "" "FILES" ${ARGN})
  if(mode STREQUAL "cppcheck")
    set(tool "${MROBS_CPPCHECK}")
  elseif(mode STREQUAL "clang-tidy")
    set(tool "${MROBS_CLANG_TIDY}")
  else()
    set(tool "${MROBS_CLANG_FORMAT}")
  endif()
  set(cmd ${CMAKE_COMMAND} -DMROBS_SA_MODE=${mode} -DMROBS_SA_SOURCE_DIR=${_mrobs_sa_src}
          -DMROBS_SA_BUILD_DIR=${CMAKE_BINARY_DIR} -DMROBS_SA_TOOL=${tool})
  if(S_FILES)
    list(JOIN S_FILES "|" joined)
    list(APPEND cmd "-DMROBS_SA_FILES=${joined}")
  endif()
  list(APPEND cmd -P ${_mrobs_sa_script})
  set(${out_var} ${cmd} PARENT_SCOPE)
endfunction()

mrobs_static_analysis_command(_cmd format-check)
add_custom_target(format-check COMMAND ${_cmd} WORKING_DIRECTORY ${_mrobs_sa_src}
  COMMENT "clang-format --dry-run --Werror on firmware/ (except generated/)" VERBATIM)
mrobs_static_analysis_command(_cmd format)
add_custom_target(format COMMAND ${_cmd} WORKING_DIRECTORY ${_mrobs_sa_src}
  COMMENT "clang-format -i on firmware/ (except generated/)" VERBATIM)

if(NOT CMAKE_CROSSCOMPILING)
  mrobs_static_analysis_command(_cmd cppcheck)
  add_custom_target(cppcheck COMMAND ${_cmd} WORKING_DIRECTORY ${_mrobs_sa_src}
    COMMENT "cppcheck on the firmware/ translation units of ${CMAKE_BINARY_DIR}" VERBATIM)
  mrobs_static_analysis_command(_cmd clang-tidy)
  add_custom_target(clang-tidy COMMAND ${_cmd} WORKING_DIRECTORY ${_mrobs_sa_src}
    COMMENT "clang-tidy on the firmware/ translation units of ${CMAKE_BINARY_DIR}" VERBATIM)

  if(MROBS_SYSTEM_TESTS)
    mrobs_static_analysis_command(_cmd format-check)
    mrobs_add_test(NAME static_analysis.format_check COMMAND ${_cmd} LABELS static_analysis TIMEOUT 120
      WORKING_DIRECTORY ${_mrobs_sa_src})
    mrobs_static_analysis_command(_cmd cppcheck)
    mrobs_add_test(NAME static_analysis.cppcheck COMMAND ${_cmd} LABELS static_analysis TIMEOUT 300
      WORKING_DIRECTORY ${_mrobs_sa_src})
    mrobs_static_analysis_command(_cmd clang-tidy)
    mrobs_add_test(NAME static_analysis.clang_tidy COMMAND ${_cmd} LABELS static_analysis TIMEOUT 600
      WORKING_DIRECTORY ${_mrobs_sa_src})
  endif()
endif()

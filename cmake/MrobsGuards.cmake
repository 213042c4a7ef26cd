# Build guards (issue 2, item 9).
#
#   mrobs_add_allocator_guard(<target>)
#       Registers ctest test <prefix>.guard.no_heap.<target> (label guard): it fails if the static
#       (or object) library <target> references or defines any allocator: malloc & co, sbrk,
#       newlib's reentrant _malloc_r family, C++ operator new/delete (all mangled variants),
#       strdup/strndup. The symbol table is read with ${CMAKE_NM} (nm on host trees,
#       arm-none-eabi-nm in the cortex-m4f tree), after the build, so it sees what the compiler
#       really emitted (e.g. a printf that GCC turned into puts, or __builtin calls). Callable from
#       any folder, once per target.
#   mrobs_allocator_guard_command(<out-var> <target>)
#       The guard's command line, for meta-tests that expect it to fail.
#
# This file is also the guard's checker, run as a script:
#   cmake -DMROBS_GUARD_NM=<nm> -DMROBS_GUARD_FILES=<lib|...> -DMROBS_GUARD_NAME=<name> -P MrobsGuards.cmake
# One reason line per offending symbol ("<lib>[<object>]: references malloc"), then exit 1.

# Exact names; C++ operators are matched by prefix below (_Znwm, _Znwj, _ZnwmRKSt9nothrow_t,
# _ZnwmSt11align_val_t, _Znam.., _ZdlPv, _ZdlPvm, _ZdlPvj, _ZdaPv.., all sized/aligned/nothrow forms).
set(MROBS_GUARD_FORBIDDEN
  malloc calloc realloc free aligned_alloc posix_memalign memalign valloc pvalloc reallocarray
  reallocf malloc_usable_size sbrk _sbrk _sbrk_r brk
  _malloc_r _free_r _calloc_r _realloc_r _memalign_r _reallocf_r _valloc_r _pvalloc_r
  _malloc_usable_size_r _mallinfo_r __libc_malloc __libc_calloc __libc_realloc __libc_free
  strdup strndup _strdup_r _strndup_r __strdup __strndup
  __cxa_allocate_exception __cxa_free_exception)
set(MROBS_GUARD_FORBIDDEN_REGEX "^_Z(nw|na|dl|da)")

if(CMAKE_SCRIPT_MODE_FILE AND DEFINED MROBS_GUARD_FILES)
  if(NOT MROBS_GUARD_NM)
    message(FATAL_ERROR "allocator guard: MROBS_GUARD_NM is empty (no nm for this tree)")
  endif()
  set(bad "")
  set(n_undefined 0)
  set(n_lines 0)
  string(REPLACE "|" ";" guard_files "${MROBS_GUARD_FILES}")
  foreach(lib IN LISTS guard_files)
    if(NOT EXISTS "${lib}")
      message(FATAL_ERROR "allocator guard: ${MROBS_GUARD_NAME}: ${lib} does not exist (build first)")
    endif()
    # POSIX format with file names: "<lib>[<member>]: <symbol> <type> [<value> <size>]"
    execute_process(COMMAND ${MROBS_GUARD_NM} -A -P "${lib}"
      RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
    if(NOT rc EQUAL 0)
      string(STRIP "${err}" err)
      message(FATAL_ERROR "allocator guard: ${MROBS_GUARD_NM} failed on ${lib}: ${err}")
    endif()
    string(REPLACE ";" "\\;" out "${out}")
    string(REPLACE "\n" ";" lines "${out}")
    foreach(line IN LISTS lines)
      if(NOT line MATCHES "^(.*): ([^ ]+) ([A-Za-z?-])( |$)")
        continue()
      endif()
      math(EXPR n_lines "${n_lines} + 1")
      set(where "${CMAKE_MATCH_1}")
      set(sym "${CMAKE_MATCH_2}")
      set(type "${CMAKE_MATCH_3}")
      string(REGEX REPLACE "@.*$" "" sym "${sym}")
      if(type STREQUAL "U")
        math(EXPR n_undefined "${n_undefined} + 1")
        set(verb "references")
      else()
        set(verb "defines")
      endif()
      list(FIND MROBS_GUARD_FORBIDDEN "${sym}" idx)
      if(idx GREATER -1 OR sym MATCHES "${MROBS_GUARD_FORBIDDEN_REGEX}")
        get_filename_component(where_name "${where}" NAME)
        message(NOTICE "allocator guard: ${MROBS_GUARD_NAME}: ${where_name}: ${verb} ${sym}")
        list(APPEND bad "${sym}")
      endif()
    endforeach()
  endforeach()
  if(bad)
    list(REMOVE_DUPLICATES bad)
    list(JOIN bad ", " bad_text)
    # NOTICE prints the reason as one unwrapped line; FATAL_ERROR makes the exit code 1.
    message(NOTICE "allocator guard: FAIL: ${MROBS_GUARD_NAME} uses the heap (${bad_text}); firmware must not allocate")
    message(FATAL_ERROR "allocator guard failed")
  endif()
  if(n_lines EQUAL 0)
    message(FATAL_ERROR "allocator guard: FAIL: ${MROBS_GUARD_NAME}: ${MROBS_GUARD_NM} listed no symbols (empty library?)")
  endif()
  message(STATUS "allocator guard: ok: ${MROBS_GUARD_NAME}: ${n_lines} symbols (${n_undefined} undefined), no allocator")
  return()
endif()

function(mrobs_allocator_guard_command out_var target)
  if(NOT TARGET ${target})
    message(FATAL_ERROR "mrobs_allocator_guard: no target '${target}' (call it after add_library)")
  endif()
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "STATIC_LIBRARY")
    set(files "$<TARGET_FILE:${target}>")
  elseif(type STREQUAL "OBJECT_LIBRARY")
    set(files "$<JOIN:$<TARGET_OBJECTS:${target}>,|>")  # split again by the checker
  else()
    message(FATAL_ERROR "mrobs_allocator_guard: '${target}' is a ${type}; give a static or object library")
  endif()
  if(NOT CMAKE_NM)
    message(FATAL_ERROR "mrobs_allocator_guard: CMAKE_NM is not set for this tree")
  endif()
  set(${out_var} ${CMAKE_COMMAND} -DMROBS_GUARD_NM=${CMAKE_NM} "-DMROBS_GUARD_FILES=${files}"
      -DMROBS_GUARD_NAME=${target} -P "${CMAKE_CURRENT_FUNCTION_LIST_FILE}" PARENT_SCOPE)
endfunction()

function(mrobs_add_allocator_guard target)
  mrobs_allocator_guard_command(cmd ${target})
  mrobs_add_test(NAME guard.no_heap.${target} COMMAND ${cmd} LABELS guard TIMEOUT 60)
endfunction()

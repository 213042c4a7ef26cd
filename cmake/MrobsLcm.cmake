# LCM (Lightweight Communications and Marshalling) 1.5.3 from the project venv (PyPI `lcm`, pinned in
# tools/setup/requirements.txt). The wheel ships lcm-gen, liblcm, headers (site-packages/include) and
# a CMake package config (site-packages/lib/lcm/cmake, targets lcm, lcm-static, lcm-coretypes, lcm-gen).
# Host trees only (liblcm is an x86-64 Linux library).
#
# Provides:
#   MROBS_LCM_FOUND          ON when LCM was found (FATAL_ERROR instead when MROBS_SYSTEM_TESTS is ON)
#   mrobs::lcm               liblcm, shared; binaries get a build-tree RPATH to the venv's lib dir
#   MROBS_LCM_GEN            the lcm-gen executable
#   mrobs_lcm_gen(TARGET <lib> LCM_FILES <files...> [PYTHON_OUT <dir>])
#       Runs lcm-gen at build time: C into ${CMAKE_CURRENT_BINARY_DIR}/<lib>_lcm/, compiled into the
#       static library <lib> (headers on its PUBLIC include path, links mrobs::lcm); with PYTHON_OUT
#       also the Python package(s) into <dir> (custom target <lib>_python, built by ALL). The library's
#       property MROBS_LCM_PYTHON_DIR holds <dir> (put it on PYTHONPATH in tests).
#       Generated C is allocation-free to encode: use <type>_encode() into a static buffer and
#       lcm_publish() on real-time paths (<type>_publish() mallocs per call).
include_guard(GLOBAL)

set(MROBS_LCM_FOUND OFF)
if(CMAKE_CROSSCOMPILING)
  return()
endif()

set(_mrobs_lcm_want 1.5.3)
execute_process(
  COMMAND "${MROBS_PYTHON}" -c
          "import sysconfig, importlib.metadata as m; print(sysconfig.get_path('purelib')); print(m.version('lcm'))"
  OUTPUT_VARIABLE _mrobs_lcm_out ERROR_VARIABLE _mrobs_lcm_err RESULT_VARIABLE _mrobs_lcm_rc
  OUTPUT_STRIP_TRAILING_WHITESPACE)
set(_mrobs_lcm_why "")
if(NOT _mrobs_lcm_rc EQUAL 0)
  string(REGEX REPLACE "\n$" "" _mrobs_lcm_err "${_mrobs_lcm_err}")
  string(REGEX REPLACE ".*\n" "" _mrobs_lcm_err "${_mrobs_lcm_err}")
  set(_mrobs_lcm_why "MROBS_PYTHON=${MROBS_PYTHON} cannot report the lcm package (${_mrobs_lcm_err}); run tools/mrobs setup")
else()
  string(REPLACE "\n" ";" _mrobs_lcm_out "${_mrobs_lcm_out}")
  list(GET _mrobs_lcm_out 0 MROBS_LCM_SITE_PACKAGES)
  list(GET _mrobs_lcm_out 1 _mrobs_lcm_version)
  if(NOT _mrobs_lcm_version VERSION_EQUAL _mrobs_lcm_want)
    set(_mrobs_lcm_why "venv has lcm ${_mrobs_lcm_version}, mrobs is pinned to ${_mrobs_lcm_want} (tools/setup/requirements.txt)")
  endif()
endif()

if(NOT _mrobs_lcm_why)
  # lcmTargets.cmake gives lcm-static an INTERFACE_LINK_LIBRARIES of GLib2::glib but never defines
  # that target; define it (the runtime libglib-2.0.so.0, Debian libglib2.0-0: no -dev package
  # needed) so that a target linking lcm-static generates and links.
  if(NOT TARGET GLib2::glib)
    find_library(MROBS_GLIB2_LIBRARY NAMES libglib-2.0.so.0 glib-2.0)
    if(MROBS_GLIB2_LIBRARY)
      add_library(GLib2::glib INTERFACE IMPORTED GLOBAL)
      set_target_properties(GLib2::glib PROPERTIES INTERFACE_LINK_LIBRARIES "${MROBS_GLIB2_LIBRARY}")
    else()
      set(_mrobs_lcm_why "libglib-2.0.so.0 not found (Debian libglib2.0-0; run tools/mrobs setup)")
    endif()
  endif()
endif()

if(NOT _mrobs_lcm_why)
  find_package(lcm ${_mrobs_lcm_want} EXACT CONFIG QUIET
               PATHS "${MROBS_LCM_SITE_PACKAGES}/lib/lcm/cmake" NO_DEFAULT_PATH)
  if(NOT lcm_FOUND)
    set(_mrobs_lcm_why "no lcm ${_mrobs_lcm_want} CMake config under ${MROBS_LCM_SITE_PACKAGES}/lib/lcm/cmake")
  elseif(NOT TARGET lcm OR NOT TARGET lcm-gen)
    set(_mrobs_lcm_why "lcm CMake config defines no 'lcm'/'lcm-gen' targets")
  endif()
endif()

if(_mrobs_lcm_why)
  if(MROBS_SYSTEM_TESTS)
    message(FATAL_ERROR "LCM: ${_mrobs_lcm_why}")
  endif()
  message(STATUS "LCM not available (${_mrobs_lcm_why}); mrobs_lcm_gen() will fail if used")
else()
  set(MROBS_LCM_FOUND ON)
  get_target_property(MROBS_LCM_GEN lcm-gen IMPORTED_LOCATION_RELEASE)
  get_target_property(_mrobs_lcm_so lcm IMPORTED_LOCATION_RELEASE)
  get_filename_component(MROBS_LCM_LIBDIR "${_mrobs_lcm_so}" DIRECTORY)
  if(NOT TARGET mrobs::lcm)
    add_library(mrobs_lcm_shared INTERFACE)
    target_link_libraries(mrobs_lcm_shared INTERFACE lcm)
    # Build-tree binaries find liblcm.so.1 in the venv without LD_LIBRARY_PATH.
    target_link_options(mrobs_lcm_shared INTERFACE "LINKER:-rpath,${MROBS_LCM_LIBDIR}")
    add_library(mrobs::lcm ALIAS mrobs_lcm_shared)
  endif()
  message(STATUS "LCM ${_mrobs_lcm_version}: lcm-gen ${MROBS_LCM_GEN}, liblcm in ${MROBS_LCM_LIBDIR}")
endif()

# mrobs_lcm_gen(TARGET <lib> LCM_FILES <files...> [PYTHON_OUT <dir>])
function(mrobs_lcm_gen)
  cmake_parse_arguments(G "" "TARGET;PYTHON_OUT" "LCM_FILES" ${ARGN})
  if(NOT MROBS_LCM_FOUND)
    message(FATAL_ERROR "mrobs_lcm_gen(${G_TARGET}): LCM is not available in this tree")
  endif()
  if(NOT G_TARGET OR NOT G_LCM_FILES)
    message(FATAL_ERROR "mrobs_lcm_gen: TARGET and LCM_FILES are required")
  endif()
  set(cdir "${CMAKE_CURRENT_BINARY_DIR}/${G_TARGET}_lcm")
  set(c_out "")
  set(py_out "")
  set(abs_files "")
  foreach(f IN LISTS G_LCM_FILES)
    get_filename_component(f "${f}" ABSOLUTE)
    list(APPEND abs_files "${f}")
    # The outputs are named after the package and struct names inside the file: read them here
    # (comments stripped) so that the build knows its outputs before lcm-gen runs.
    file(READ "${f}" txt)
    string(REGEX REPLACE "/\\*([^*]|\\*+[^*/])*\\*+/" "" txt "${txt}")
    string(REGEX REPLACE "//[^\n]*" "" txt "${txt}")
    set(pkg "")
    if(txt MATCHES "package[ \t\r\n]+([A-Za-z_][A-Za-z0-9_.]*)[ \t\r\n]*;")
      set(pkg "${CMAKE_MATCH_1}")
    endif()
    string(REGEX MATCHALL "struct[ \t\r\n]+[A-Za-z_][A-Za-z0-9_]*" structs "${txt}")
    if(NOT structs)
      message(FATAL_ERROR "mrobs_lcm_gen(${G_TARGET}): ${f} declares no struct")
    endif()
    string(REPLACE "." "_" cpkg "${pkg}")
    string(REPLACE "." "/" ppkg "${pkg}")
    foreach(s IN LISTS structs)
      string(REGEX REPLACE "struct[ \t\r\n]+" "" s "${s}")
      set(stem "${s}")
      if(cpkg)
        set(stem "${cpkg}_${s}")
      endif()
      list(APPEND c_out "${cdir}/${stem}.c" "${cdir}/${stem}.h")
      if(G_PYTHON_OUT)
        if(ppkg)
          list(APPEND py_out "${G_PYTHON_OUT}/${ppkg}/${s}.py" "${G_PYTHON_OUT}/${ppkg}/__init__.py")
        else()
          list(APPEND py_out "${G_PYTHON_OUT}/${s}.py")
        endif()
      endif()
    endforeach()
  endforeach()
  list(REMOVE_DUPLICATES py_out)

  add_custom_command(OUTPUT ${c_out}
    COMMAND ${CMAKE_COMMAND} -E make_directory "${cdir}"
    COMMAND "${MROBS_LCM_GEN}" --c --c-cpath "${cdir}" --c-hpath "${cdir}" --use-quotes-for-includes ${abs_files}
    DEPENDS ${abs_files} "${MROBS_LCM_GEN}"
    COMMENT "lcm-gen (C) for ${G_TARGET}"
    VERBATIM)
  set(c_src ${c_out})
  list(FILTER c_src INCLUDE REGEX "\\.c$")
  add_library(${G_TARGET} STATIC ${c_src})
  target_include_directories(${G_TARGET} PUBLIC "${cdir}")
  target_link_libraries(${G_TARGET} PUBLIC mrobs::lcm)
  set_target_properties(${G_TARGET} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                                               POSITION_INDEPENDENT_CODE ON)
  # lcm-gen 1.5.3 output is warning-clean (toolchain note): keep it that way.
  target_compile_options(${G_TARGET} PRIVATE -Wall -Wextra -Wpedantic -Werror)

  if(G_PYTHON_OUT)
    # __init__.py is rewritten, not appended to, on each run: start from a clean package dir.
    set(py_clean "")
    foreach(p IN LISTS py_out)
      list(APPEND py_clean COMMAND ${CMAKE_COMMAND} -E rm -f "${p}")
    endforeach()
    add_custom_command(OUTPUT ${py_out}
      ${py_clean}
      COMMAND ${CMAKE_COMMAND} -E make_directory "${G_PYTHON_OUT}"
      COMMAND "${MROBS_LCM_GEN}" --python --ppath "${G_PYTHON_OUT}" ${abs_files}
      DEPENDS ${abs_files} "${MROBS_LCM_GEN}"
      COMMENT "lcm-gen (Python) for ${G_TARGET} into ${G_PYTHON_OUT}"
      VERBATIM)
    add_custom_target(${G_TARGET}_python ALL DEPENDS ${py_out})
    add_dependencies(${G_TARGET} ${G_TARGET}_python)
    set_target_properties(${G_TARGET} PROPERTIES MROBS_LCM_PYTHON_DIR "${G_PYTHON_OUT}")
  endif()
endfunction()

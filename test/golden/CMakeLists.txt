# Golden traces: the paper's six sine tests through the core, on the host and on the QEMU
# Cortex-M4F image (bit-identical outputs, NRMSE <= 2 %), plus the ARM instruction count per step.
# The traces live in data/golden_inputs.tar.gz and data/golden_expected.tar.gz (regenerated only
# by regenerate.py; layout in golden_trace.h) and are unpacked into <build>/test/golden/traces at
# configure time.
set(_in_archive ${CMAKE_CURRENT_SOURCE_DIR}/data/golden_inputs.tar.gz)
set(_exp_archive ${CMAKE_CURRENT_SOURCE_DIR}/data/golden_expected.tar.gz)
set(_traces_dir ${CMAKE_CURRENT_BINARY_DIR}/traces)
set(_names paper-2hz-low paper-2hz-high paper-3hz-low paper-3hz-high paper-4hz-low paper-4hz-high
  paper-2hz-high-harsh)
set(_trace_args "")
foreach(n IN LISTS _names)
  list(APPEND _trace_args traces/${n})
endforeach()

set(_archive "")
if(EXISTS ${_in_archive} AND EXISTS ${_exp_archive})
  set(_archive ${_exp_archive})
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_in_archive} ${_exp_archive})
  file(REMOVE_RECURSE ${_traces_dir})
  file(ARCHIVE_EXTRACT INPUT ${_in_archive} DESTINATION ${_traces_dir})
  file(ARCHIVE_EXTRACT INPUT ${_exp_archive} DESTINATION ${_traces_dir})
endif()

# Missing traces or default gains must not look green: a failing placeholder test says what to do.
if(NOT _archive OR NOT TARGET mrobs_gains_default)
  set(_why "${CMAKE_CURRENT_BINARY_DIR}/golden_missing.cmake")
  file(WRITE ${_why} "message(FATAL_ERROR \"golden tests not registered: need test/golden/data/"
       "golden_{inputs,expected}.tar.gz (test/golden/regenerate.py) and gains/default (tools/mrobs synth)\")\n")
  mrobs_add_test(NAME golden.missing COMMAND ${CMAKE_COMMAND} -P ${_why} LABELS golden)
endif()

add_library(mrobs_golden_io STATIC golden_trace.c)
target_include_directories(mrobs_golden_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mrobs_golden_io PUBLIC mrobs_core mrobs_test_tables)
target_compile_options(mrobs_golden_io PRIVATE -Wall -Wextra -Werror)

set(_gains "")
if(TARGET mrobs_gains_default)
  set(_gains mrobs_gains_default)
endif()

if(MROBS_HOST)
  add_executable(mrobs_golden_check golden_check.c)
  target_link_libraries(mrobs_golden_check PRIVATE mrobs_golden_io ${_gains} m)
  target_compile_options(mrobs_golden_check PRIVATE ${MROBS_HOST_WARNINGS})
  if(_gains)
    target_compile_definitions(mrobs_golden_check PRIVATE MROBS_HAVE_DEFAULT_GAINS)
  endif()
  if(_archive)
    mrobs_add_test(NAME golden.paper_traces COMMAND mrobs_golden_check ${_trace_args}
      LABELS golden TIMEOUT 60)
    mrobs_add_test(NAME golden.fault_trace COMMAND mrobs_golden_check traces/paper-2hz-high-faults
      LABELS golden TIMEOUT 60)
  endif()
  if(MROBS_SYSTEM_TESTS)
    # the committed archive is what a fresh regeneration gives (plant, gains, core unchanged)
    mrobs_add_test(NAME golden.regeneration_check
      COMMAND ${CMAKE_COMMAND} -E env MROBS_BUILD_DIR=${CMAKE_BINARY_DIR}
              ${MROBS_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/regenerate.py --check
      LABELS golden python TIMEOUT 120)
  endif()
else()
  include(MrobsArm OPTIONAL)
  if(COMMAND mrobs_add_arm_executable)
    mrobs_add_arm_executable(NAME mrobs_golden_check_arm SOURCES golden_check.c
      LIBS mrobs_golden_io ${_gains})
    if(_gains)
      target_compile_definitions(mrobs_golden_check_arm PRIVATE MROBS_HAVE_DEFAULT_GAINS)
    endif()
    target_link_options(mrobs_golden_check_arm PRIVATE -Wl,-u,_printf_float)
    target_link_libraries(mrobs_golden_check_arm PRIVATE m)
    if(_archive AND _gains)
      mrobs_arm_runner_command(_cmd mrobs_golden_check_arm ARGS ${_trace_args} TIMEOUT 120)
      mrobs_add_test(NAME golden.paper_traces COMMAND ${_cmd} LABELS arm golden TIMEOUT 120)
      mrobs_arm_runner_command(_cmd mrobs_golden_check_arm ARGS traces/paper-2hz-high-faults TIMEOUT 60)
      mrobs_add_test(NAME golden.fault_trace COMMAND ${_cmd} LABELS arm golden TIMEOUT 60)
      # instructions per mrobs_observer_step over one golden trace (QEMU TCG plugin counter)
      add_dependencies(mrobs_golden_check_arm mrobs_insn_count_plugin)
      mrobs_add_test(NAME golden.insns_per_step
        COMMAND ${MROBS_ARM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_insns.py
                --count-script ${MROBS_INSN_COUNT_SCRIPT} --plugin ${MROBS_INSN_COUNT_PLUGIN}
                --elf $<TARGET_FILE:mrobs_golden_check_arm> --json ${CMAKE_CURRENT_BINARY_DIR}/insns_per_step.json
                --median-max 1000 --max-max 1500 -- traces/paper-2hz-high
        LABELS arm golden bench TIMEOUT 180)
      # the same budget over the fault-injection trace (rejection, INVALID and re-init paths)
      mrobs_add_test(NAME golden.insns_per_step_faults
        COMMAND ${MROBS_ARM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/check_insns.py
                --count-script ${MROBS_INSN_COUNT_SCRIPT} --plugin ${MROBS_INSN_COUNT_PLUGIN}
                --elf $<TARGET_FILE:mrobs_golden_check_arm> --json ${CMAKE_CURRENT_BINARY_DIR}/insns_per_step_faults.json
                --median-max 1000 --max-max 1500 -- traces/paper-2hz-high-faults
        LABELS arm golden bench TIMEOUT 180)
    endif()
  endif()
endif()

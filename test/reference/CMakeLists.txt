# Independent double-precision reference observer (C++17, Eigen 3.4), host only. It agrees with the
# C core's golden outputs within 1e-4 m/s at every sample of each golden trace.
if(NOT MROBS_HOST)
  return()
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# golden_trace.c only for golden_faults(), the fault pattern of the <base>-faults trace (test
# harness, not the core: the reference still shares no code with firmware/core)
add_executable(mrobs_reference_check reference_observer.cpp reference_check.cpp
               ${CMAKE_SOURCE_DIR}/test/golden/golden_trace.c)
target_include_directories(mrobs_reference_check PRIVATE ${CMAKE_SOURCE_DIR}/firmware/core/include
                           ${CMAKE_SOURCE_DIR}/test/golden)
target_link_libraries(mrobs_reference_check PRIVATE Eigen3::Eigen)
target_compile_features(mrobs_reference_check PRIVATE cxx_std_17)
target_compile_options(mrobs_reference_check PRIVATE ${MROBS_HOST_WARNINGS})
if(TARGET mrobs_gains_default)
  target_link_libraries(mrobs_reference_check PRIVATE mrobs_gains_default)
  target_compile_definitions(mrobs_reference_check PRIVATE MROBS_HAVE_DEFAULT_GAINS)
endif()

mrobs_add_test(NAME reference.selftest COMMAND mrobs_reference_check selftest LABELS reference)
set(_traces ${CMAKE_BINARY_DIR}/test/golden/traces)
if(TARGET mrobs_gains_default AND EXISTS ${CMAKE_SOURCE_DIR}/test/golden/data/golden_expected.tar.gz)
  set(_args "")
  foreach(n paper-2hz-low paper-2hz-high paper-3hz-low paper-3hz-high paper-4hz-low paper-4hz-high paper-2hz-high-harsh
            paper-2hz-high-faults)
    list(APPEND _args ${_traces}/${n})
  endforeach()
  mrobs_add_test(NAME reference.golden_agreement COMMAND mrobs_reference_check ${_args}
    LABELS reference golden TIMEOUT 60)
endif()

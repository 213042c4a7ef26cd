# tools/fit: `tools/mrobs fit`, the damper model fit (C++ / ceres-solver, host only), its Python
# wrapper (plots, report) and its tests.
if(NOT MROBS_HOST)
  return()
endif()

find_package(Ceres REQUIRED)

add_executable(mrobs-fit
  src/main.cpp
  src/fitter.cpp
  src/dataio.cpp)
target_compile_features(mrobs-fit PRIVATE cxx_std_17)
target_compile_options(mrobs-fit PRIVATE -Wall -Wextra -Werror)
target_link_libraries(mrobs-fit PRIVATE Ceres::ceres)

if(MROBS_SYSTEM_TESTS)
  # ASan+UBSan: ceres' Jet code runs several times slower (the tests scale their own timeouts)
  if(MROBS_SANITIZED)
    set(_fit_timeout 1200)
    set(_fit_cost 150)   # seconds in CI: among the longest, started early (MrobsTesting.cmake)
  else()
    set(_fit_timeout 300)
    set(_fit_cost 50)
  endif()
  mrobs_add_pytest(NAME fit.pytest PATH tools/fit/tests LABELS fit TIMEOUT ${_fit_timeout})
  set_tests_properties(${MROBS_TEST_PREFIX}.fit.pytest PROPERTIES COST ${_fit_cost})
endif()

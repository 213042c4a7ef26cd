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
  mrobs_add_pytest(NAME fit.pytest PATH tools/fit/tests LABELS fit TIMEOUT 300)
endif()

# The firmware standard (DEVELOPERS.md): C99, this warning set as errors, no FP contraction
# (host and Cortex-M4F must give bit-identical float results: no fused multiply-add).
# -fno-math-errno: sqrtf compiles to the correctly rounded instruction (VSQRT.F32, sqrtss) with no
# libm fallback call for errno (the core's argument is >= 1; the no-libm guard checks the symbols).
set(MROBS_FIRMWARE_C_FLAGS
  -std=c99 -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wfloat-equal -Wshadow
  -Werror -ffp-contract=off -fno-math-errno)

# mrobs_firmware_target(<target>): apply the firmware standard to a C target under firmware/.
function(mrobs_firmware_target target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:C>:${MROBS_FIRMWARE_C_FLAGS}>)
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
endfunction()

# Host C/C++ code outside firmware/ (host_sim, tools, tests) still builds warning-clean.
set(MROBS_HOST_WARNINGS -Wall -Wextra -Werror)

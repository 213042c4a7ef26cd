"""mrobs synth: T-S quarter-car model, certified LMI gain synthesis, generated gain tables.

Importing the package pins the BLAS before numpy loads (see _pin_blas): the interior-point LMI
solution depends on the OpenBLAS kernel, so without the pin `synth --check` would compare gains
made with AVX-512 kernels (Intel) against AVX2 ones (AMD) and fail on a 0.3 % difference.
"""
import os
import sys


def _pin_blas() -> str:
    """OpenBLAS picks its kernels per CPU at load time (DYNAMIC_ARCH: SkylakeX on AVX-512 Intel,
    Zen/Haswell on AMD): dot-product and factorisation rounding then differ, and so do the solver's
    iterates (measured: committed default gains from a Xeon, regenerated on an EPYC: 0.3 % apart,
    another CRC). Pin the Haswell kernels (AVX2 + FMA, on every x86-64 machine this project runs
    on) and one thread. Returns what was done, for the design record."""
    if "numpy" in sys.modules and "OPENBLAS_CORETYPE" not in os.environ:
        return "not pinned (numpy was imported before synthlib)"
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            flags = next((ln for ln in f if ln.startswith("flags")), "").split()
    except OSError:
        flags = []
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    if "avx2" in flags and "fma" in flags:
        os.environ["OPENBLAS_CORETYPE"] = "Haswell"
        return "OpenBLAS Haswell kernels, 1 thread"
    return "OpenBLAS default kernels (no AVX2/FMA), 1 thread"


BLAS_PIN = _pin_blas()

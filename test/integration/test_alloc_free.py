"""The 1 kHz paths are allocation-free: mrobs-hostsim (plant step, CAN, record, LCM encode +
lcm_publish to a file:// log and a udpm:// URL) and mrobs-ecu make exactly as many heap
allocations in a 3 s lock-step run as in a 1 s run (2000 more samples, not one more malloc).
Counted by an LD_PRELOAD shim (malloc_count.c) around the real allocator, over a real vcan0."""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SOURCE / "build" / "host-release"))
sys.path.insert(0, str(SOURCE / "tools" / "vcan"))


def counts(d: Path) -> dict[str, tuple[int, int, int]]:
    got = {}
    for f in (d / "counts").iterdir():
        comm, m, c, r = f.read_text().split()
        got[comm] = (int(m), int(c), int(r))
    return got


def test_no_allocation_per_sample():
    from mrobs_vcan import run_in_vcan

    out = BUILD / "test" / "integration" / "alloc"
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    shim = BUILD / "test" / "integration" / "libmrobs_malloc_count.so"
    assert shim.exists(), f"{shim} not built"
    res = run_in_vcan(["sh", str(SOURCE / "test" / "integration" / "alloc_session.sh"), str(out), str(shim),
                       str(BUILD / "firmware" / "port" / "linux" / "mrobs-ecu"),
                       str(BUILD / "host_sim" / "can" / "mrobs-hostsim"),
                       str(SOURCE / "gains" / "default" / "design.json")],
                      timeout=240, out_dir=out, cwd=SOURCE)
    sys.stderr.write(res.stderr.decode(errors="replace")[-2000:])
    assert res.returncode == 0, f"session failed (exit {res.returncode})"
    one, three = counts(out / "1"), counts(out / "3")
    print("1 s:", one, " 3 s:", three)
    for comm in ("mrobs-hostsim", "mrobs-ecu"):
        assert comm in one and comm in three, f"no allocation count from {comm}: {sorted(one)}"
        assert one[comm][0] + one[comm][1] > 0, f"{comm}: shim saw no allocation at all (not preloaded?)"
        assert three[comm] == one[comm], (f"{comm}: (malloc, calloc, realloc) {one[comm]} in 1000 samples but "
                                          f"{three[comm]} in 3000: the per-sample path allocates")

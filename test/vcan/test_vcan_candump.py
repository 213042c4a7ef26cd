"""cansend frames on vcan0 are seen by candump, exactly (can-utils on a real SocketCAN stack)."""
from __future__ import annotations

import re

from conftest import SOURCE, harness, run_dir

# (cansend argument, the line candump -L must print for it)
FRAMES = [
    ("123#DEADBEEF", "123#DEADBEEF"),                   # the classic smoke frame
    ("7FF#", "7FF#"),                                   # highest standard id, DLC 0
    ("1ABCDEF0#0011223344556677", "1ABCDEF0#0011223344556677"),  # 29-bit extended id, 8 bytes
    ("456#R", "456#R"),                                 # remote frame
    # CAN FD (vcan0 is up with mtu 72), 16 bytes, BRS flag 1. Kernels >= 6.0 add CANFD_FDF (0x04)
    # to received FD frames' flags, so candump shows flags 5.
    ("321##1.00112233445566778899AABBCCDDEEFF", "321##500112233445566778899AABBCCDDEEFF"),
]


def test_cansend_frames_reach_candump_exactly():
    out = run_dir("candump")
    p = harness("run", "--timeout", "60", "--out", str(out), "--",
                "sh", str(SOURCE / "test/vcan/candump_roundtrip.sh"), *[f for f, _ in FRAMES])
    assert p.returncode == 0, f"harness/candump failed (exit {p.returncode}): {p.stderr[-2000:]}"
    lines = p.stdout.splitlines()
    got = []
    for ln in lines:
        m = re.fullmatch(r"\((\d+\.\d{6})\) (\S+) (\S+)", ln)
        assert m, f"not a candump -L line: {ln!r}"
        assert m.group(2) == "vcan0"
        got.append(m.group(3))
    assert got == [want for _, want in FRAMES]
    stamps = [float(ln[1:ln.index(")")]) for ln in lines]
    assert stamps == sorted(stamps), "candump timestamps must be non-decreasing"

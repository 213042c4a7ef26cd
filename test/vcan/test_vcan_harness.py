"""The harness passes the command's exit code and output back exactly and never swallows a failure.

Each case boots its own guest (or uses the host's vcan0 where there is one), as a user's run would.
"""
from __future__ import annotations

import re
import shutil
import sys

import pytest

from conftest import HARNESS, SOURCE, harness, run_dir


@pytest.mark.parametrize("code", [3])
def test_cli_returns_the_commands_exit_code(code):
    p = harness("run", "--timeout", "60", "--", "sh", "-c", f"echo to-stdout; echo to-stderr >&2; exit {code}")
    assert p.returncode == code
    assert p.stdout == "to-stdout\n"
    assert "to-stderr\n" in p.stderr
    assert re.search(rf"^mrobs-vcan: exit code {code};", p.stderr, re.M)
    assert re.search(r"^mrobs-vcan: transport: (host vcan0|QEMU guest, kernel \S+)", p.stderr, re.M)


def test_timeout_gives_124_and_says_so():
    p = harness("run", "--timeout", "2", "--", "sleep", "60")
    assert p.returncode == 124
    assert "mrobs-vcan: error: command timed out after 2 s: sleep 60" in p.stderr


def test_python_api_runs_in_callers_cwd_with_vcan0_and_returns_failure():
    import mrobs_vcan

    out = run_dir("api")
    res = mrobs_vcan.run_in_vcan(
        ["sh", "-c", "pwd; cat /sys/class/net/vcan0/mtu; cat /sys/class/net/vcan0/operstate; "
                     "echo $MROBS_PROBE; ls \"$MROBS_VCAN_OUT\" >/dev/null && touch \"$MROBS_VCAN_OUT/written\"; exit 1"],
        timeout=60, out_dir=out, cwd=SOURCE / "test", env={"MROBS_PROBE": "passed-through"})
    assert res.returncode == 1
    # mtu 72: CAN FD capable; operstate of a vcan is "unknown" when up (no carrier concept).
    assert res.stdout.decode().splitlines() == [str(SOURCE / "test"), "72", "unknown", "passed-through"]
    assert (out / "written").exists(), "the run directory must be writable from the command"
    assert (out / "vcan-run" / "exit_code").read_text().strip() == "1"


def test_guest_kernel_panic_is_a_harness_failure_not_a_pass():
    out = run_dir("panic")
    p = harness("run", "--transport", "guest", "--timeout", "60", "--out", str(out), "--",
                "sh", "-c", "echo c > /proc/sysrq-trigger")
    assert p.returncode == 125
    assert re.search(r"^mrobs-vcan: error: guest kernel panic: Kernel panic - not syncing: sysrq triggered crash",
                     p.stderr, re.M)
    assert not (out / "vcan-run" / "exit_code").exists()


def test_cached_guest_is_validated(tmp_path):
    """A corrupt or incomplete cached guest is detected (and so rebuilt by ensure_guest)."""
    import mrobs_vcan

    src = mrobs_vcan.cache_root()
    good = [g for g in sorted(src.glob("*-amd64")) if mrobs_vcan.validate_guest(g)[0]]
    assert good, f"no valid cached guest under {src} (the other vcan tests build it)"
    g = tmp_path / good[-1].name
    shutil.copytree(good[-1], g)
    assert mrobs_vcan.validate_guest(g)[1] == ""
    data = bytearray((g / "initrd.gz").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (g / "initrd.gz").write_bytes(bytes(data))
    assert mrobs_vcan.validate_guest(g) == (None, "initrd.gz corrupt (sha256 mismatch)")
    (g / "initrd.gz").unlink()
    assert mrobs_vcan.validate_guest(g) == (None, "initrd.gz missing")


def test_host_transport_in_a_private_namespace():
    """The host path (vcan0 in a network namespace of its own), exercised inside the guest's
    kernel where vcan exists: the harness run by itself with --transport host."""
    inner = [sys.executable, str(HARNESS), "run", "--transport", "host", "--timeout", "30", "--",
             "sh", "-c", "ip -o link show vcan0 | grep -o 'mtu [0-9]*'; ip route show 224.0.0.0/4; exit 7"]
    p = harness("run", "--transport", "guest", "--timeout", "90", "--", *inner)
    assert p.returncode == 7, p.stderr
    assert p.stdout.splitlines() == ["mtu 72", "224.0.0.0/4 dev lo scope link "]
    assert "mrobs-vcan: transport: host vcan0 (private network namespace mrobs-vcan-" in p.stderr

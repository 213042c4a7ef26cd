"""LCM smoke test: a C publisher's messages reach a Python subscriber over udpm://, and the C
side's file:// log reads back with lcm.EventLog.

Multicast never touches the host's interfaces: the run happens in a network namespace this test
creates (only `lo` in it, multicast route on lo, deleted afterwards even on failure), or inside
the vcan0 QEMU guest (no network card at all).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("MROBS_BUILD_DIR", SOURCE / "build" / "host-release"))
HERE = SOURCE / "test" / "lcm"
PYTYPES = BUILD / "test" / "lcm" / "lcmtypes"
sys.path[:0] = [str(PYTYPES), str(HERE)]

import lcm  # noqa: E402

from lcm_smoke_sub import check  # noqa: E402
from mrobs_smoke import sample_t  # noqa: E402

URL = "udpm://239.255.76.67:7667?ttl=0"
COUNT, RATE_HZ = 2000, 1000


def _sh(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(cmd), capture_output=True, text=True)


def _smoke_cmd(out: Path) -> list[str]:
    return ["sh", str(HERE / "lcm_smoke.sh"), str(BUILD / "test" / "lcm" / "lcm_smoke_pub"),
            str(HERE / "lcm_smoke_sub.py"), str(out), URL, str(COUNT), str(RATE_HZ)]


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(PYTYPES), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
                MROBS_PYTHON=sys.executable)


def _run_in_netns(out: Path) -> subprocess.CompletedProcess | None:
    """Run the smoke pair in a fresh namespace; None when namespaces are unavailable here."""
    ns = f"mrobs-lcm-{os.getpid()}"
    if _sh("ip", "netns", "add", ns).returncode != 0:
        return None
    try:
        for c in (["ip", "-n", ns, "link", "set", "lo", "up"],
                  ["ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", "lo"]):
            p = _sh(*c)
            assert p.returncode == 0, f"{' '.join(c)}: {p.stderr.strip()}"
        links = [ln.split(":")[1].strip() for ln in _sh("ip", "-n", ns, "-o", "link").stdout.splitlines()]
        assert links == ["lo"], f"namespace {ns} must hold only lo, has {links}"
        print(f"network namespace {ns}: links {links}, route 224.0.0.0/4 dev lo")
        return subprocess.run(["ip", "netns", "exec", ns, *_smoke_cmd(out)], capture_output=True, text=True,
                              env=_env(), timeout=120)
    finally:
        p = _sh("ip", "netns", "del", ns)
        assert p.returncode == 0, f"could not delete namespace {ns}: {p.stderr.strip()}"


def _run_in_guest(out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SOURCE / "tools" / "vcan" / "mrobs_vcan.py"), "run", "--transport",
                           "guest", "--timeout", "120", "--out", str(out), "--", *_smoke_cmd(out)],
                          capture_output=True, text=True, env=_env(), timeout=300)


@pytest.mark.parametrize("where", ["netns", "guest"])
def test_udpm_c_publisher_to_python_subscriber_and_file_log(where):
    out = BUILD / "test" / "lcm" / "runs" / where
    out.mkdir(parents=True, exist_ok=True)
    p = _run_in_netns(out) if where == "netns" else _run_in_guest(out)
    if p is None:
        print("ip netns unavailable here: running inside the vcan guest instead")
        p = _run_in_guest(out)
    sys.stderr.write(p.stderr)
    res = {json.loads(ln)["tool"]: json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")}
    print("pub:", json.dumps(res.get("lcm_smoke_pub")))
    print("sub:", json.dumps(res.get("lcm_smoke_sub")))
    assert p.returncode == 0, f"smoke pair failed (exit {p.returncode}): {p.stdout}{p.stderr[-2000:]}"
    pub, sub = res["lcm_smoke_pub"], res["lcm_smoke_sub"]
    assert pub["published"] == COUNT
    assert sub["received"] == COUNT and sub["in_order"] == COUNT and sub["distinct"] == COUNT
    assert sub["content_errors"] == 0, sub["first_error"]

    # The C side's file:// log: every message, in order, byte-exact content, non-decreasing times.
    log = lcm.EventLog(str(out / "smoke.lcm"), "r")
    events = list(log)
    log.close()
    assert len(events) == COUNT
    assert all(e.channel == "MROBS_SMOKE" for e in events)
    assert [e.eventnum for e in events] == list(range(COUNT))
    stamps = [e.timestamp for e in events]
    assert stamps == sorted(stamps)
    errors = [e for i, ev in enumerate(events) if (e := check(sample_t.decode(ev.data), i))]
    assert not errors, errors[0]
    print(f"log: {len(events)} events, span {(stamps[-1] - stamps[0]) / 1e6:.3f} s")

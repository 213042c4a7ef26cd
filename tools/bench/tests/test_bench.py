"""tools/mrobs bench: runs end to end on the built trees and its figures hold the issue's budgets.

The figures themselves are measured by the bench (QEMU instruction counter, size, stack painting,
golden and reference checks); this test checks that the report is complete, self-consistent
(the six NRMSE figures equal the ones recorded when the goldens were generated) and within budget.
"""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[3]))
BENCH = ROOT / "tools" / "bench" / "mrobs_bench.py"
ARCHIVE = ROOT / "test" / "golden" / "data" / "golden_expected.tar.gz"


def test_bench_report(tmp_path):
    out = tmp_path / "bench.json"
    res = subprocess.run([sys.executable, str(BENCH), "--core-only", "--json", str(out)], capture_output=True,
                         text=True)
    print(res.stdout)
    assert res.returncode == 0, res.stdout + res.stderr
    combined = json.loads(out.read_text())
    # the issue-6 schema: flash/RAM of the ts core + default gains, host steps/s, ts instruction counts
    assert combined["mcu"]["target"] == "cortex-m4f" and combined["accuracy"] == []
    fig = combined["core"]
    assert combined["mcu"]["flash_bytes"] == fig["flash_bytes"]["total"]
    assert combined["mcu"]["ram_bytes"] == fig["state_bytes"]
    assert combined["host"]["steps_per_s"] == fig["host_steps_per_s"]
    assert combined["mcu"]["estimators"]["ts"]["instructions_per_step"] == {
        "median": fig["insns_per_step"]["median"], "max": fig["insns_per_step"]["max"]}
    assert fig["failed"] == []
    assert len(fig["nrmse_percent"]) == 6 and max(fig["nrmse_percent"].values()) <= 2.0
    assert all(fig["arm_golden_bit_identical"].values()) and len(fig["arm_golden_bit_identical"]) == 6
    assert max(fig["ref_max_dv_mps"].values()) <= 1e-4
    ins = fig["insns_per_step"]
    assert ins["calls"] == 30000 and ins["median"] <= 1000 and ins["max"] <= 1500 and ins["min"] > 100
    assert fig["flash_bytes"]["total"] <= 8192 and fig["flash_bytes"]["default_gains"] >= 264
    assert fig["state_bytes"] <= 1024 and fig["table_bytes"] == 400   # gain_table.h schema 3: 100 32-bit words
    assert 0 < fig["stack_measured_bytes"] <= fig["stack_su_bytes"]["mrobs_observer_step"] + 64
    assert fig["stack_su_bytes"]["qualifier"] == "static"
    assert not [s for s in fig["core_external_symbols"] if s not in ("memcpy", "memset")]
    assert fig["host_steps_per_s"] > 1e6
    with tarfile.open(ARCHIVE, "r:gz") as tar:
        manifest = json.load(io.TextIOWrapper(tar.extractfile("manifest.json")))
    # the six paper traces (the bench's NRMSE figures); paper-2hz-high-harsh and -faults pin other
    # paths of the core and are checked by the golden ctests
    judged = [t for t in manifest["traces"] if "faults" not in t["file"] and "harsh" not in t["file"]]
    assert len(judged) == 6
    for t in judged:
        name = t["file"].removesuffix(".exp")
        assert abs(fig["nrmse_percent"][name] - t["nrmse_percent_at_generation"]) < 1e-3, name

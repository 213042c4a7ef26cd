#!/usr/bin/env python3
"""Worst-case bus load of the mrobs CAN interface, computed from the DBC.

  busload.py [--dbc firmware/can/mrobs.dbc] [--limit 50] [--json FILE]

For every message: payload n, cycle time, worst-case frame time including bit stuffing, and
its share of the bus. Exit 1 (one line naming the DBC) if the total exceeds --limit percent.
Also prints what the same traffic would load on a classic CAN bus at the nominal bit rate, which
is why the DBC uses CAN FD.

Frame models (standard 11-bit identifier, worst case = maximum dynamic stuff bits):
  Classic CAN (ISO 11898-1 CBFF), Davis et al. 2007, Real-Time Systems 35:239-272, eq. (1):
      bits = 8n + 47 + floor((34 + 8n - 1) / 4)
      (34 + 8n stuffed bits: SOF..CRC; 13 unstuffed: CRC delim, ACK, ACK delim, EOF 7, IFS 3)
  CAN FD (ISO 11898-1:2015 FBFF) with bit-rate switch:
      arbitration phase at the nominal rate: SOF, ID 11, RRS, IDE, FDF, res, BRS = 17 bits
          + at most floor((17 - 1) / 4) = 4 dynamic stuff bits
      data phase at the data rate: ESI, DLC 4, data 8n = 5 + 8n bits
          + the remaining dynamic stuff bits floor((22 + 8n - 1) / 4) - 4
          + CRC field with fixed stuff bits: stuff count 4 + CRC 17 (n <= 16) or 21 (n > 16)
            + 6 or 7 fixed stuff bits
      back at the nominal rate: CRC delimiter, ACK, ACK delimiter, EOF 7, IFS 3 = 13 bits
      (charging the CRC delimiter at the nominal rate over-estimates slightly: it is safe).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_DBC = Path(__file__).resolve().parent / "mrobs.dbc"


def classic_bits_worst(n: int) -> int:
    """Worst-case length [bits] of a classic base-format data frame with n data bytes (incl. IFS)."""
    if not 0 <= n <= 8:
        raise ValueError(f"classic CAN payload {n} not in 0..8")
    return 8 * n + 47 + (34 + 8 * n - 1) // 4


def fd_bits_worst(n: int) -> tuple[int, int]:
    """(nominal-rate bits, data-rate bits) of a worst-case CAN FD base frame with BRS, n bytes."""
    if n not in (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64):
        raise ValueError(f"CAN FD payload {n} is not a DLC length")
    stuff_total = (22 + 8 * n - 1) // 4
    stuff_arb = (17 - 1) // 4
    crc_field = (4 + 17 + 6) if n <= 16 else (4 + 21 + 7)
    nominal = 17 + stuff_arb + 13
    data = 5 + 8 * n + (stuff_total - stuff_arb) + crc_field
    return nominal, data


def frame_time_us(n: int, is_fd: bool, nominal_bps: int, data_bps: int, brs: bool = True) -> float:
    if not is_fd:
        return classic_bits_worst(n) * 1e6 / nominal_bps
    nom, dat = fd_bits_worst(n)
    return nom * 1e6 / nominal_bps + dat * 1e6 / (data_bps if brs else nominal_bps)


def load_table(dbc: Path) -> dict:
    import cantools

    db = cantools.database.load_file(str(dbc))
    nominal = int(db.dbc.attributes["Baudrate"].value)
    data = int(db.dbc.attributes["BaudrateCANFD"].value)
    rows = []
    total = 0.0
    classic_total = 0.0
    for m in db.messages:
        if not m.cycle_time:
            raise ValueError(f"{dbc}: message {m.name} has no GenMsgCycleTime")
        brs = True
        if m.dbc is not None and "CANFD_BRS" in m.dbc.attributes:
            brs = int(m.dbc.attributes["CANFD_BRS"].value) == 1
        t_us = frame_time_us(m.length, m.is_fd, nominal, data, brs)
        per_s = 1000.0 / m.cycle_time
        share = t_us * per_s / 1e6 * 100.0
        total += share
        # The same payload on classic CAN: frames above 8 bytes would need ceil(n/8) frames.
        n_cl = m.length
        cl_us = 0.0
        while n_cl > 0 or cl_us == 0.0:
            chunk = min(n_cl, 8)
            cl_us += classic_bits_worst(chunk) * 1e6 / nominal
            n_cl -= chunk
            if n_cl <= 0:
                break
        classic_total += cl_us * per_s / 1e6 * 100.0
        rows.append({"name": m.name, "id": m.frame_id, "bytes": m.length, "fd": m.is_fd,
                     "cycle_ms": m.cycle_time, "frame_us": round(t_us, 3),
                     "load_percent": round(share, 3)})
    return {"dbc": str(dbc), "nominal_bps": nominal, "data_bps": data, "messages": rows,
            "total_percent": round(total, 3), "classic_equivalent_percent": round(classic_total, 3)}


def main() -> int:
    ap = argparse.ArgumentParser(description="worst-case bus load from the DBC")
    ap.add_argument("--dbc", type=Path, default=DEFAULT_DBC)
    ap.add_argument("--limit", type=float, default=50.0, help="maximum total load [%%]")
    ap.add_argument("--json", type=Path, help="also write the table as JSON")
    args = ap.parse_args()
    try:
        t = load_table(args.dbc)
    except (OSError, ValueError, KeyError) as e:
        print(f"busload: error: {args.dbc}: {e}", file=sys.stderr)
        return 1
    print(f"bus: CAN FD, {t['nominal_bps'] // 1000} kbit/s arbitration, "
          f"{t['data_bps'] // 1000} kbit/s data (BRS), worst-case stuffing")
    print(f"{'message':<18} {'id':>5} {'bytes':>5} {'cycle':>7} {'frame':>9} {'load':>7}")
    for r in t["messages"]:
        print(f"{r['name']:<18} 0x{r['id']:03X} {r['bytes']:>5} {r['cycle_ms']:>5} ms "
              f"{r['frame_us']:>6.1f} us {r['load_percent']:>6.2f} %")
    print(f"total worst-case load: {t['total_percent']:.2f} % (limit {args.limit:g} %)")
    print(f"same traffic on classic CAN at {t['nominal_bps'] // 1000} kbit/s: "
          f"{t['classic_equivalent_percent']:.2f} %")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(t, indent=2) + "\n")
    if t["total_percent"] > args.limit:
        print(f"busload: error: {args.dbc}: worst-case load {t['total_percent']:.2f} % exceeds "
              f"{args.limit:g} %", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

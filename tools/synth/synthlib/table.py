"""The gain table of gain_table.h as Python values: field list, float32 rounding, byte packing, CRC."""
from __future__ import annotations

import math
import struct
import zlib

import numpy as np

SCHEMA_VERSION = 3   # 2: acquisition-phase gains (acq_samples, gain_acq); 3: sprung_fill_max_samples
FORM_DMVT_BLENDED = 1
# form 1 with the exact implicit-Euler z step (gain_table.h), see model.phi_implicit
FORM_DMVT_BLENDED_IMPLICIT_Z = 2
N_PREMISES = 3
N_VERTICES = 8
MAX_STATES = 4

# (name, kind, count) in declaration order of mrobs_gain_table_t; kind 'u' = uint32, 'f' = float32
LAYOUT = [
    ("schema_version", "u", 1), ("form", "u", 1), ("n_states", "u", 1), ("n_vertices", "u", 1),
    ("invalid_after_samples", "u", 1), ("acq_samples", "u", 1), ("sprung_fill_max_samples", "u", 1),
    ("Ts_s", "f", 1), ("m_s_kg", "f", 1), ("k_s_N_per_m", "f", 1), ("c0a_Ns_per_m", "f", 1),
    ("c0b_Ns_per_mA", "f", 1), ("k0_N_per_m", "f", 1), ("alpha_a_N_per_m", "f", 1),
    ("alpha_b_N_per_mA", "f", 1), ("A", "f", 1), ("beta_per_m2", "f", 1), ("gamma_per_m2", "f", 1),
    ("current_lag", "f", 1), ("current_max_A", "f", 1), ("accel_limit_mps2", "f", 1),
    ("premise_min", "f", N_PREMISES), ("premise_max", "f", N_PREMISES),
    ("state_min", "f", MAX_STATES), ("state_max", "f", MAX_STATES),
    ("gain", "f", N_VERTICES * MAX_STATES), ("gain_acq", "f", N_VERTICES * MAX_STATES),
]
GAIN_FIELDS = ("gain", "gain_acq")   # [vertex][state] matrices
TABLE_BYTES_BEFORE_CRC = 4 * sum(c for _, _, c in LAYOUT)


def f32(x: float) -> float:
    """Round to the nearest IEEE binary32 (what the C compiler stores for the hex literal)."""
    y = float(np.float32(x))
    if not math.isfinite(y):
        raise ValueError(f"value {x!r} is not representable as a finite float32")
    return y


def round_table(tab: dict) -> dict:
    """Every float field rounded to float32, so Python checks run the numbers the firmware runs."""
    out = dict(tab)
    for name, kind, cnt in LAYOUT:
        if kind != "f":
            out[name] = int(tab[name])
            continue
        if name in GAIN_FIELDS:
            out[name] = [[f32(x) for x in row] for row in tab[name]]
        elif cnt > 1:
            out[name] = [f32(x) for x in tab[name]]
        else:
            out[name] = f32(tab[name])
    return out


def flat_values(tab: dict) -> list[tuple[str, float | int]]:
    vals = []
    for name, kind, cnt in LAYOUT:
        v = tab[name]
        if name in GAIN_FIELDS:
            flat = [x for row in v for x in row]
        elif cnt > 1:
            flat = list(v)
        else:
            flat = [v]
        if len(flat) != cnt:
            raise ValueError(f"table field {name}: {len(flat)} values, layout needs {cnt}")
        vals += [(kind, x) for x in flat]
    return vals


def pack(tab: dict) -> bytes:
    """The struct's bytes before crc32, little-endian, no padding (gain_table.h)."""
    out = bytearray()
    for kind, x in flat_values(tab):
        out += struct.pack("<I", int(x)) if kind == "u" else struct.pack("<f", float(x))
    assert len(out) == TABLE_BYTES_BEFORE_CRC
    return bytes(out)


def crc32(tab: dict) -> int:
    """CRC-32/ISO-HDLC (zlib.crc32) over the bytes that precede the crc32 field."""
    return zlib.crc32(pack(tab)) & 0xFFFFFFFF

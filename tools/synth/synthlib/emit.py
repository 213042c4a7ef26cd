"""Writers of gains/<name>/: the C table (.c/.h) and design.json."""
from __future__ import annotations

import json
import math
from pathlib import Path

from . import table as T


def c_ident(name: str) -> str:
    return "mrobs_gains_" + "".join(ch if ch.isalnum() else "_" for ch in name.lower())


def hexf(x: float) -> str:
    """Exact C99 hex-float literal of a float32 value, with the f suffix."""
    x = T.f32(x)
    if x == 0.0:
        return "-0x0p+0f" if math.copysign(1.0, x) < 0 else "0x0p+0f"
    h = float.hex(x)                       # e.g. '-0x1.99999a0000000p-4'
    sign = "-" if h.startswith("-") else ""
    h = h.lstrip("-")
    mant, exp = h[2:].split("p")
    if "." in mant:
        ip, fp = mant.split(".")
        fp = fp.rstrip("0")
        mant = ip + ("." + fp if fp else "")
    return f"{sign}0x{mant}p{exp}f"


def _fmt_field(name: str, kind: str, cnt: int, v) -> str:
    if kind == "u":
        return f"    .{name} = {int(v)}u,"
    if name in T.GAIN_FIELDS:
        rows = ",\n".join("        { " + ", ".join(hexf(x) for x in row) + " }" for row in v)
        return f"    .{name} = {{\n{rows}\n    }},"
    if cnt > 1:
        return f"    .{name} = {{ " + ", ".join(hexf(x) for x in v) + " },"
    return f"    .{name} = {hexf(v)},"


def write_c(outdir: Path, name: str, tab: dict, crc: int, stamp: str, comments: dict) -> list[Path]:
    ident = c_ident(name)
    guard = ident.upper() + "_H"
    hdr = outdir / f"{ident}.h"
    src = outdir / f"{ident}.c"
    ns = int(tab["n_states"])
    hdr.write_text(
        f"/* {stamp} */\n"
        f"#ifndef {guard}\n#define {guard}\n\n"
        "#include \"mrobs/gain_table.h\"\n\n"
        "#ifdef __cplusplus\nextern \"C\" {\n#endif\n\n"
        f"#define {ident.upper()}_SCHEMA_VERSION {T.SCHEMA_VERSION}u /* == MROBS_GAIN_SCHEMA_VERSION */\n"
        f"#define {ident.upper()}_N_STATES {ns}u\n"
        f"#define {ident.upper()}_N_VERTICES {T.N_VERTICES}u\n"
        f"#define {ident.upper()}_CRC32 0x{crc:08X}u /* CRC-32/ISO-HDLC of the {T.TABLE_BYTES_BEFORE_CRC} bytes before crc32 */\n\n"
        f"/* Certified gain table (design record: design.json next to this file). */\n"
        f"extern const mrobs_gain_table_t {ident};\n\n"
        "#ifdef __cplusplus\n}\n#endif\n\n"
        f"#endif /* {guard} */\n")
    lines = [f"/* {stamp} */", f"#include \"{ident}.h\"", "",
             "/* Layout guard: the table is 32-bit fields only, no padding (gain_table.h). */",
             f"typedef char {ident}_layout_check[(sizeof(mrobs_gain_table_t) == {T.TABLE_BYTES_BEFORE_CRC + 4}u) ? 1 : -1];",
             "", f"const mrobs_gain_table_t {ident} = {{"]
    for fname, kind, cnt in T.LAYOUT:
        if fname in comments:
            lines.append(f"    /* {comments[fname]} */")
        lines.append(_fmt_field(fname, kind, cnt, tab[fname]))
    lines.append(f"    .crc32 = 0x{crc:08X}u,")
    lines.append("};")
    src.write_text("\n".join(lines) + "\n")
    return [hdr, src]


def write_json(path: Path, doc: dict) -> None:
    path.write_text(json.dumps(doc, indent=2, sort_keys=False, allow_nan=False) + "\n")

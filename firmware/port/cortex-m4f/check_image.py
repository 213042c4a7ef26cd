#!/usr/bin/env python3
"""Check the S32K144 image's layout on the ELF file (no hardware needed).

  check_image.py --elf mrobs-ecu-s32k144.elf [--size arm-none-eabi-size] [--readelf ...]

- .isr_vector at 0x0, 139 words (16 core + 123 S32K144 interrupts); word 0 (initial MSP) is the
  top of SRAM_U, word 1 (reset) a Thumb address inside flash, SysTick (word 15) not the default
  handler;
- .flash_config at exactly 0x400, 16 bytes: backdoor key and FPROT all 0xFF, FSEC = 0xFE
  (unsecured: a wrong byte here can lock the part), FOPT 0x7F, FEPROT/FDPROT 0xFF;
- flash use <= 512 KiB, .data + .bss within SRAM_L (32 KiB), the reserved stack (>= 4 KiB) within
  SRAM_U and ending at the initial MSP.
Prints the arm-none-eabi-size line. Exit 1 with a one-line reason naming the ELF otherwise.
"""
from __future__ import annotations

import argparse
import struct
import subprocess
import sys
from pathlib import Path

FLASH_END = 0x80000
SRAM_L = (0x1FFF8000, 0x20000000)
SRAM_U = (0x20000000, 0x20007000)


def sections(data: bytes) -> dict[str, tuple[int, int, int, int]]:
    """name -> (addr, offset, size, type) of an ELF32 little-endian file."""
    if data[:4] != b"\x7fELF" or data[4] != 1 or data[5] != 1:
        raise ValueError("not a 32-bit little-endian ELF")
    e_shoff, = struct.unpack_from("<I", data, 0x20)
    e_shentsize, e_shnum, e_shstrndx = struct.unpack_from("<HHH", data, 0x2E)
    hdrs = [struct.unpack_from("<IIIIIIIIII", data, e_shoff + i * e_shentsize)
            for i in range(e_shnum)]
    strtab_off = hdrs[e_shstrndx][4]
    out = {}
    for h in hdrs:
        name_end = data.index(b"\0", strtab_off + h[0])
        name = data[strtab_off + h[0]:name_end].decode()
        out[name] = (h[3], h[4], h[5], h[1])
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--size", default="arm-none-eabi-size")
    ap.add_argument("--readelf", default="arm-none-eabi-readelf")
    a = ap.parse_args()

    def fail(msg: str) -> int:
        print(f"check_image: error: {a.elf}: {msg}", file=sys.stderr)
        return 1

    try:
        data = a.elf.read_bytes()
        sec = sections(data)
    except (OSError, ValueError) as e:
        return fail(str(e))
    for name in (".isr_vector", ".flash_config", ".text", ".data", ".bss", ".stack"):
        if name not in sec:
            return fail(f"section {name} missing")
    addr, off, size, _ = sec[".isr_vector"]
    if addr != 0 or size != 139 * 4:
        return fail(f".isr_vector at 0x{addr:x}, {size} bytes; want 0x0, {139 * 4}")
    words = struct.unpack_from("<139I", data, off)
    if words[0] != SRAM_U[1]:
        return fail(f"initial MSP 0x{words[0]:08x}, want top of SRAM_U 0x{SRAM_U[1]:08x}")
    if not (words[1] & 1) or not (0x410 <= (words[1] & ~1) < FLASH_END):
        return fail(f"reset vector 0x{words[1]:08x} is not a Thumb address in flash")
    if words[15] == words[2] or not (words[15] & 1):
        return fail("SysTick vector is the default handler")
    if any(w == 0 for i, w in enumerate(words[16:])):
        return fail("an interrupt vector is 0 (an unexpected interrupt would lock up)")
    addr, off, size, _ = sec[".flash_config"]
    fc = data[off:off + size]
    if addr != 0x400 or size != 16:
        return fail(f".flash_config at 0x{addr:x}, {size} bytes; want 0x400, 16")
    if fc[:12] != b"\xff" * 12 or fc[12] != 0xFE or fc[13] != 0x7F or fc[14:] != b"\xff\xff":
        return fail(f"flash configuration field {fc.hex()} (FSEC must be 0xFE, FOPT 0x7F)")
    flash_used = max(s[0] + s[2] for n, s in sec.items()
                     if n in (".text", ".ARM.exidx", ".ARM.extab")) + sec[".data"][2]
    if flash_used > FLASH_END:
        return fail(f"flash use {flash_used} > 512 KiB")
    for n in (".data", ".bss"):
        s_addr, _, s_size, _ = sec[n]
        if s_size and not (SRAM_L[0] <= s_addr and s_addr + s_size <= SRAM_L[1]):
            return fail(f"{n} 0x{s_addr:08x}+{s_size} outside SRAM_L")
    s_addr, _, s_size, _ = sec[".stack"]
    if not (SRAM_U[0] <= s_addr and s_addr + s_size <= SRAM_U[1]):
        return fail(f".stack 0x{s_addr:08x}+{s_size} outside SRAM_U")
    if s_addr + s_size != words[0] or s_size < 4096:
        return fail(f"the reserved stack 0x{s_addr:08x}+{s_size} does not end at the initial MSP "
                    f"0x{words[0]:08x} (or is < 4 KiB)")
    r = subprocess.run([a.size, "--format=berkeley", str(a.elf)], capture_output=True, text=True)
    print(r.stdout.strip())
    ram = sec[".data"][2] + sec[".bss"][2]
    print(f"check_image: {a.elf.name}: flash {flash_used} B of 512 KiB, SRAM_L {ram} B of 32 KiB "
          f"(.data {sec['.data'][2]} + .bss {sec['.bss'][2]}), stack {sec['.stack'][2]} B in "
          f"SRAM_U; vectors and flash configuration field OK")
    return 0


if __name__ == "__main__":
    sys.exit(main())

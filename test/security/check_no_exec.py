#!/usr/bin/env python3
"""The tools never execute or eval anything from an input file (issue 7, "Security").

    check_no_exec.py [--root DIR] [--allowlist FILE] [PATH ...]

Parses every Python file under the given paths (default: tools/ and host_sim/, plus the
extension-less Python scripts there, e.g. tools/mrobs) with `ast` (so comments and strings do not
count) and reports each call that can run code or unpickle objects:
  eval, exec, compile, __import__, importlib.import_module, runpy.*; pickle/cPickle/dill/cloudpickle/
  marshal/shelve load(s)/open/Unpickler; yaml.load/unsafe_load/full_load (anything but safe_load);
  numpy.load(..., allow_pickle=True); torch.load; os.system/popen/exec*/spawn*; subprocess.* and
  asyncio.create_subprocess_shell with shell=True (or a non-literal shell=). In C/C++ sources there:
  system, popen, exec*, posix_spawn, dlopen, wordexp (comments and string literals ignored).
A hit passes only if the allowlist (test/security/exec_allowlist.txt) has a line
`<path> <call> <reason>` for it; an allowlist line that matches nothing fails as stale.
Exit 0 clean, 1 with one line per problem (`path:line: call: ...`), 2 on usage errors.
Standard library only.
"""
from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2]
DEFAULT_PATHS = ("tools", "host_sim")
SKIP_DIRS = {"__pycache__", ".venv", "node_modules", ".git"}

CODE_CALLS = {"eval", "exec", "compile", "__import__", "execfile"}
MODULE_CALLS = {
    ("importlib", "import_module"), ("runpy", "run_path"), ("runpy", "run_module"),
    ("os", "system"), ("os", "popen"), ("os", "execv"), ("os", "execve"), ("os", "execvp"),
    ("os", "execvpe"), ("os", "execl"), ("os", "execle"), ("os", "execlp"), ("os", "execlpe"),
    ("os", "spawnv"), ("os", "spawnve"), ("os", "spawnvp"), ("os", "spawnl"), ("os", "spawnlp"),
    ("os", "posix_spawn"), ("os", "posix_spawnp"), ("torch", "load"), ("shelve", "open"),
    ("asyncio", "create_subprocess_shell"), ("subprocess", "getoutput"),
    ("subprocess", "getstatusoutput"),
}
PICKLERS = {"pickle", "cPickle", "_pickle", "dill", "cloudpickle", "marshal", "joblib"}
PICKLE_FUNCS = {"load", "loads", "Unpickler"}
YAML_UNSAFE = {"load", "load_all", "unsafe_load", "unsafe_load_all", "full_load", "full_load_all"}
SUBPROCESS_FUNCS = {"run", "call", "check_call", "check_output", "Popen"}


def dotted(node: ast.AST) -> str:
    """a.b.c for Name/Attribute chains, '' otherwise."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def kw(call: ast.Call, name: str):
    for k in call.keywords:
        if k.arg == name:
            return k.value
    return None


def aliases(tree: ast.AST) -> dict[str, str]:
    """local name -> module or module.function it was imported as (import x as y, from x import f)."""
    out: dict[str, str] = {}
    for n in ast.walk(tree):
        if isinstance(n, ast.Import):
            for a in n.names:
                out[a.asname or a.name.split(".")[0]] = a.name if a.asname else a.name.split(".")[0]
        elif isinstance(n, ast.ImportFrom) and n.module:
            for a in n.names:
                out[a.asname or a.name] = f"{n.module}.{a.name}"
    return out


def classify(call: ast.Call, names: dict[str, str]) -> str | None:
    d = dotted(call.func)
    if not d:
        return None
    head, _, rest = d.partition(".")
    full = names.get(head, head) + ("." + rest if rest else "")
    mod, _, fn = full.rpartition(".")
    if not mod and fn in CODE_CALLS:
        return fn
    if (mod, fn) in MODULE_CALLS:
        return full
    if mod.split(".")[0] in PICKLERS and fn in PICKLE_FUNCS:
        return full
    if mod == "yaml" and fn in YAML_UNSAFE:
        loader = kw(call, "Loader")
        if fn in ("load", "load_all") and loader is not None and dotted(loader).endswith("SafeLoader"):
            return None
        return full
    if mod in ("numpy", "np") and fn == "load":
        ap = kw(call, "allow_pickle")
        if ap is not None and not (isinstance(ap, ast.Constant) and ap.value is False):
            return full + "(allow_pickle)"
        return None
    if mod == "subprocess" and fn in SUBPROCESS_FUNCS:
        sh = kw(call, "shell")
        if sh is not None and not (isinstance(sh, ast.Constant) and sh.value is False):
            return full + "(shell=True)"
    return None


C_EXTS = {".c", ".h", ".cc", ".cpp", ".hpp"}
C_CALL = re.compile(r"\b(system|popen|execl|execlp|execle|execv|execvp|execvpe|fexecve|posix_spawnp?|dlopen|wordexp)\s*\(")
C_STRIP = re.compile(r'//[^\n]*|/\*.*?\*/|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'', re.S)


def c_hits(text: str) -> list[tuple[int, str]]:
    """(line, function) of process-spawning / code-loading libc calls in C/C++ source, comments and
    string literals blanked first (newlines kept, so line numbers stay right)."""
    blank = C_STRIP.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    out = []
    for m in C_CALL.finditer(blank):
        before = blank[max(0, m.start() - 1):m.start()]
        if before in (".", ">"):  # a member called system/exec...: not libc
            continue
        out.append((blank.count("\n", 0, m.start()) + 1, m.group(1)))
    return out


def c_files(paths: list[Path]) -> list[Path]:
    out = []
    for p in paths:
        cands = [p] if p.is_file() else sorted(p.rglob("*"))
        out += [f for f in cands if f.is_file() and f.suffix in C_EXTS and not SKIP_DIRS.intersection(f.parts)]
    return out


def python_files(paths: list[Path]) -> list[Path]:
    files: list[Path] = []
    for p in paths:
        if p.is_file():
            if p.suffix == ".py" or (p.suffix not in C_EXTS and p.read_bytes()[:200].startswith(b"#!")):
                files.append(p)
            continue
        for f in sorted(p.rglob("*")):
            if not f.is_file() or SKIP_DIRS.intersection(f.parts):
                continue
            if f.suffix == ".py":
                files.append(f)
            elif f.suffix == "" and f.stat().st_size < 2_000_000:
                with open(f, "rb") as fh:
                    first = fh.readline(200)
                if first.startswith(b"#!") and b"python" in first:
                    files.append(f)
    return files


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, default=SRC, help="paths and allowlist entries are relative to it")
    ap.add_argument("--allowlist", type=Path, default=SRC / "test" / "security" / "exec_allowlist.txt")
    ap.add_argument("paths", nargs="*", help=f"files or folders (default: {' '.join(DEFAULT_PATHS)})")
    ns = ap.parse_args(argv)
    root = ns.root.resolve()
    paths = [root / p for p in (ns.paths or DEFAULT_PATHS)]
    for p in paths:
        if not p.exists():
            print(f"check_no_exec: error: {p}: no such file or folder", flush=True)
            return 2

    allow: list[list] = []  # [path, call, lineno, used]
    if ns.allowlist.exists():
        for i, line in enumerate(ns.allowlist.read_text().splitlines(), 1):
            s = line.strip()
            if not s or s.startswith("#"):
                continue
            parts = s.split(None, 2)
            if len(parts) < 3 or len(parts[2]) < 20:
                print(f"check_no_exec: error: {ns.allowlist}:{i}: want '<path> <call> <reason of 20+ characters>'",
                      flush=True)
                return 2
            allow.append([parts[0], parts[1], i, False])

    problems = 0
    files = python_files(paths)
    hits = 0
    for f in files:
        rel = f.resolve().relative_to(root).as_posix() if f.resolve().is_relative_to(root) else str(f)
        try:
            tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        except (SyntaxError, UnicodeDecodeError) as e:
            print(f"{rel}: cannot parse ({e.__class__.__name__}: {e}); the check cannot vouch for it", flush=True)
            problems += 1
            continue
        names = aliases(tree)
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            what = classify(node, names)
            if what is None:
                continue
            hits += 1
            ok = False
            for a in allow:
                if a[0] == rel and a[1] == what:
                    a[3] = True
                    ok = True
            if not ok:
                print(f"{rel}:{node.lineno}: {what}: can execute code or unpickle objects; remove it, or justify it "
                      f"in {ns.allowlist.name}", flush=True)
                problems += 1
    cfiles = c_files(paths)
    for f in cfiles:
        rel = f.resolve().relative_to(root).as_posix() if f.resolve().is_relative_to(root) else str(f)
        for line, fn in c_hits(f.read_text(encoding="utf-8", errors="replace")):
            hits += 1
            what = fn + "()"
            ok = False
            for a in allow:
                if a[0] == rel and a[1] == what:
                    a[3] = True
                    ok = True
            if not ok:
                print(f"{rel}:{line}: {what}: runs a program or loads code; remove it, or justify it in "
                      f"{ns.allowlist.name}", flush=True)
                problems += 1
    for a in allow:
        if not a[3]:
            print(f"{ns.allowlist.name}:{a[2]}: {a[0]} {a[1]} matches no call any more: remove the line", flush=True)
            problems += 1
    if problems:
        print(f"check_no_exec: FAIL: {problems} problems ({len(files)} Python, {len(cfiles)} C/C++ files, "
              f"{hits} calls found)", flush=True)
        return 1
    print(f"check_no_exec: ok: {len(files)} Python, {len(cfiles)} C/C++ files, {hits} calls found, all justified in "
          f"{ns.allowlist.name} ({len(allow)} lines)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

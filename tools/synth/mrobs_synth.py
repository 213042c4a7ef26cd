#!/usr/bin/env python3
"""tools/mrobs synth: build the T-S quarter-car model, synthesise and certify the observer gains
with LMIs, and write gains/<name>/ (C gain table + design.json).

Variants:
  default        the firmware's set, built from gains/default/profile.toml (form 2,
                 MROBS_FORM_DMVT_BLENDED_IMPLICIT_Z of gain_table.h, 4 states with the bias state),
                 certified; writes mrobs_gains_default.c/.h and design.json (without that profile:
                 the form-1 DesignConfig defaults)
  paper-literal  the paper's 6-state multiple observer (29) with decoupling (38)-(40), built and
                 certified or shown uncertifiable; writes design.json only (never a failed table)
  no-bias-state  the 3-state DMVT design (for the benchmark; only when asked by name)

Profiles (--profile NAME or FILE.toml, schema mrobs.synthprofile/1): a named set built from the
same vehicle and fit with the envelope, sensor limits, z step (form), H2 performance objective and
optional [acquisition] phase the profile sets; NAME means gains/NAME/profile.toml and the set is
written to gains/NAME/, e.g.
  robust         model-error channels in the objective (z random walk like the EKF's, force-balance
                 error), v envelope 2.5 m/s, accel limit 327 m/s^2 (gains/robust/profile.toml)

--check regenerates every committed gains/<name>/ from the inputs its design.json records (their
sha256 must match too) into a temporary folder and fails on any difference.
Exit status: 0 ok, 1 check found differences, 2 bad input / infeasible / certificate failed
(one-line reason on stderr).
"""
from __future__ import annotations

import argparse
import filecmp
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", HERE.parent.parent)).resolve()
DEFAULT_VEHICLE = ROOT / "gains" / "vehicles" / "default.toml"
DEFAULT_FIT = ROOT / "gains" / "fit" / "damper_fit.json"
FIXTURE_FIT = HERE / "tests" / "fixtures" / "damper_fit_reference.json"


def fail(msg: str, code: int = 2) -> int:
    print(f"mrobs synth: error: {msg}", file=sys.stderr, flush=True)
    return code


DEFAULT_PROFILE = ROOT / "gains" / "default" / "profile.toml"


def default_fit() -> Path:
    return DEFAULT_FIT if DEFAULT_FIT.exists() else FIXTURE_FIT


def resolve_profile(arg: str) -> Path:
    p = Path(arg)
    if p.suffix == ".toml" or p.exists():
        return p
    return ROOT / "gains" / arg / "profile.toml"


def generate(veh_path: Path, fit_path: Path, names: list[str], gains_root: Path, log, sim: bool,
             profile_path: Path | None = None) -> None:
    from synthlib import pipeline
    from synthlib.inputs import load_fit, load_vehicle

    veh = load_vehicle(veh_path)
    fit = load_fit(fit_path)
    if profile_path is not None:
        from synthlib.profile import load_profile
        prof = load_profile(profile_path)
        pipeline.build_dmvt(prof.vehicle(veh), fit, prof.cfg, ROOT, veh_path, fit_path, gains_root / prof.name,
                            log=log, sim=sim, profile=prof)
        return
    for name in names:
        if name == "default" and DEFAULT_PROFILE.exists():
            # the default set is described by its profile (envelope, sensors, H2 weights, acquisition)
            from synthlib.profile import load_profile
            prof = load_profile(DEFAULT_PROFILE)
            pipeline.build_dmvt(prof.vehicle(veh), fit, prof.cfg, ROOT, veh_path, fit_path, gains_root / prof.name,
                                log=log, sim=sim, profile=prof)
        elif name == "paper-literal":
            pipeline.build_paper(veh, fit, ROOT, veh_path, fit_path, gains_root / name, log=log)
        else:
            pipeline.build_dmvt(veh, fit, pipeline.VARIANTS[name], ROOT, veh_path, fit_path,
                                gains_root / name, log=log, sim=sim)


def check(args, out: Path, log) -> int:
    """Regenerate every committed set from the inputs its design.json records; any difference fails."""
    import json
    import hashlib
    from synthlib.inputs import InputError

    t0 = time.monotonic()
    sets = []
    for dj in sorted(out.glob("*/design.json")):
        rec = json.loads(dj.read_text())
        if rec.get("generated_by") != "tools/mrobs synth":
            continue
        if args.variant and rec["name"] not in args.variant:
            continue
        sets.append((dj.parent, rec))
    if not sets:
        raise InputError(f"{out}: no design.json written by tools/mrobs synth to check")
    diffs = []
    with tempfile.TemporaryDirectory(prefix="mrobs-synth-check-") as tmp:
        for folder, rec in sets:
            inp = rec["inputs"]
            paths = {k: (ROOT / inp[k]) for k in ("vehicle", "fit", "profile") if k in inp}
            for k, pth in paths.items():
                if not pth.exists():
                    raise InputError(f"{folder / 'design.json'}: field 'inputs.{k}' names {inp[k]}, which does not exist")
                if hashlib.sha256(pth.read_bytes()).hexdigest() != inp[k + "_sha256"]:
                    diffs.append(f"{inp[k]} changed since {folder.name}/ was generated")
            generate(paths["vehicle"], paths["fit"], [rec["name"]], Path(tmp), log,
                     sim=bool(rec.get("accuracy_check", {}).get("results")) or rec["name"] == "paper-literal",
                     profile_path=paths.get("profile"))
            new = Path(tmp) / rec["name"]
            for f in sorted(new.iterdir()):
                if not (folder / f.name).exists():
                    diffs.append(f"{folder / f.name} missing")
                elif not filecmp.cmp(f, folder / f.name, shallow=False):
                    diffs.append(f"{folder / f.name} differs")
            for f in sorted(folder.iterdir()):
                generated = f.name == "design.json" or (f.name.startswith("mrobs_gains_") and f.suffix in (".c", ".h"))
                if generated and not (new / f.name).exists():
                    diffs.append(f"{f} is not generated any more")
    if diffs:
        print(f"mrobs synth --check: FAILED: {'; '.join(diffs)} (run tools/mrobs synth to regenerate)",
              file=sys.stderr)
        return 1
    print(f"mrobs synth --check: OK, {', '.join(r['name'] for _, r in sets)} identical to what is "
          f"committed ({time.monotonic() - t0:.1f} s)")
    return 0


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs synth", description=__doc__.split("\n\n")[0],
                                 epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicle", default=str(DEFAULT_VEHICLE), help="vehicle TOML (default: %(default)s)")
    ap.add_argument("--fit", default=None,
                    help=f"damper fit JSON, schema mrobs.damperfit/1 (default: {DEFAULT_FIT}; the test "
                         "fixture while that file does not exist)")
    ap.add_argument("--variant", action="append", choices=["default", "paper-literal", "no-bias-state", "implicit-z"],
                    help="variant(s) to build (repeatable; default: default and paper-literal)")
    ap.add_argument("--profile", default=None,
                    help="design profile: NAME (gains/NAME/profile.toml) or FILE.toml; builds that one set")
    ap.add_argument("--out", default=str(ROOT / "gains"), help="gains root folder (default: %(default)s)")
    ap.add_argument("--check", action="store_true",
                    help="regenerate into a temporary folder and fail on any difference from --out")
    ap.add_argument("--no-accuracy-check", action="store_true",
                    help="skip the simulated accuracy check (the design record then has no accuracy figures)")
    ap.add_argument("-q", "--quiet", action="store_true", help="print only errors and the summary")
    args = ap.parse_args(argv)
    # --check covers every committed set unless sets are named (--variant, or --profile)
    check_only = list(args.variant or [])
    if not args.variant:
        args.variant = ["default", "paper-literal"]
    log = (lambda m: None) if args.quiet else (lambda m: print(m, flush=True))
    # the solver's own "may be inaccurate" warnings: the status is reported, and every accepted
    # solution must pass the independent numpy certificate anyway
    warnings.filterwarnings("ignore", module="cvxpy")
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")

    from synthlib.design import DesignError
    from synthlib.inputs import InputError

    t0 = time.monotonic()
    out = Path(args.out)
    try:
        if args.check:
            if args.profile:
                from synthlib.profile import load_profile
                check_only.append(load_profile(resolve_profile(args.profile)).name)
            args.variant = check_only
            return check(args, out, log)
        fit_path = Path(args.fit) if args.fit else default_fit()
        if not args.fit and fit_path == FIXTURE_FIT:
            log(f"synth: NOTE {DEFAULT_FIT.relative_to(ROOT)} does not exist yet: using the reference-damper "
                f"fixture {fit_path.relative_to(ROOT)} (provisional gains)")
        prof = resolve_profile(args.profile) if args.profile else None
        generate(Path(args.vehicle), fit_path, args.variant, out, log, sim=not args.no_accuracy_check,
                 profile_path=prof)
    except (InputError, DesignError) as exc:
        return fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    print(f"mrobs synth: done in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""tools/mrobs synth-study: why the certified observer gains are slow (synthlib/study.py).

Compares the committed certified gains of a profile with gains that are optimal at each frozen
vertex (steady-state Kalman gains of the vertex linearisations, the firmware's blend), on the
synthesis' accuracy check, and asks which quadratic certificate could cover them. Writes no gain
table. Prints a table and writes --json (default out/synth/certificate_study.json).

Exit status: 0 ok (whatever the findings), 2 bad input (one line naming the file or field).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
ROOT = Path(os.environ.get("MROBS_SOURCE_DIR", HERE.parent.parent)).resolve()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mrobs synth-study", description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="default", help="gain set NAME (gains/NAME/, its profile.toml and design.json)")
    ap.add_argument("--q-b", default="profile,0.003,0.02",
                    help="bias-walk intensities [m/s^2/sqrt(s)] of the frozen-optimal sets; 'profile' = the profile's own (default %(default)s)")
    ap.add_argument("--quick", action="store_true", help="only the 2 Hz accuracy scenarios")
    ap.add_argument("--binding", action="store_true",
                    help="also find which premise dimension limits a fast certificate (synthesis LMIs on "
                         "restricted regions; adds ~4 min)")
    ap.add_argument("--json", default=str(ROOT / "out" / "synth" / "certificate_study.json"))
    args = ap.parse_args(argv)

    import synthlib  # noqa: F401  (pins the BLAS before numpy loads)
    from synthlib import study
    from synthlib.inputs import InputError, load_fit, load_vehicle
    from synthlib.profile import load_profile

    gdir = ROOT / "gains" / args.profile
    try:
        rec = json.loads((gdir / "design.json").read_text())
        inp = rec["inputs"]
        prof = load_profile(ROOT / inp["profile"])
        veh = prof.vehicle(load_vehicle(ROOT / inp["vehicle"]))
        fit = load_fit(ROOT / inp["fit"])
    except (OSError, KeyError, ValueError, InputError) as exc:
        print(f"mrobs synth-study: error: {gdir}/design.json: {exc}", file=sys.stderr)
        return 2
    try:
        qbs = [prof.cfg.q_b_mps2_per_sqrt_s if q.strip() == "profile" else float(q) for q in args.q_b.split(",")]
    except ValueError:
        print(f"mrobs synth-study: error: --q-b: not a list of numbers or 'profile' ({args.q_b})", file=sys.stderr)
        return 2
    if any(not (0.0 < q < float("inf")) for q in qbs):
        print(f"mrobs synth-study: error: --q-b: every value must be finite and > 0 ({args.q_b})", file=sys.stderr)
        return 2
    warnings.filterwarnings("ignore", module="cvxpy")
    res = study.run(veh, fit, prof.cfg, rec["gains"], qbs, args.quick, binding=args.binding)

    scen = [a["scenario"] for a in res["sets"][0]["accuracy"]]
    print(f"\ncertificate study, gains/{args.profile} (profile {prof.path.relative_to(ROOT)}), Ts {res['Ts_s']:g} s")
    print("LMI feasibility at decay 0 (one quadratic V for the gains as given):")
    hdr = f"  {'set':<34s} {'own decay 1/s':>14s} {'worst pair':>11s} {'switching lb':>13s} {'matched sw.':>12s} {'all pairs':>10s} {'matched':>10s}  matched pairs 0-1 0-2 0-3 1-2 1-3 2-3"
    print(hdr)
    yes = lambda s: "yes" if s.startswith("optimal") else ("NO" if s.startswith("infeasible") else "?")
    for s in res["sets"]:
        own = s["own_vertex_decay_per_s"]
        print(f"  {s['name']:<34s} {min(own):6.2f}-{max(own):<6.2f} {s['worst_strict_pair_decay_per_s']:8.2f}/s "
              f"{s['switching_lower_bound']['decay_per_s']:10.2f}/s {s['switching_lower_bound_matched']['decay_per_s']:9.2f}/s {yes(s['lmi_decay_0']['all_strict_pairs_common_P']):>10s} "
              f"{yes(s['lmi_decay_0']['matched_premises_common_P']):>10s}  "
              + " ".join(f"{yes(v):>3s}" for v in s["matched_pair_common_P"].values()))
    for s in res["sets"]:
        if "lmi_at_certified_decay" in s:
            print(f"  analysis check: {s['name']} at its certified decay {prof.cfg.decay_rate_per_s:g}/s: "
                  f"{yes(s['lmi_at_certified_decay'])} (must be yes)")
    print("accuracy (synth accuracy check: gain_table.h step in float64, Bouc-Wen plant, NRMSE):")
    print(f"  {'scenario':<44s} " + " ".join(f"{s['name'][:22]:>22s}" for s in res["sets"]))
    for k, sc in enumerate(scen):
        print(f"  {sc:<44s} " + " ".join(f"{100 * s['accuracy'][k]['nrmse']:21.2f}%" for s in res["sets"]))
    bd = res.get("binding_dimension")
    if bd:
        print(f"which premise limits a fast certificate (synthesis, gains free, one P; J2 <= {bd['j2_cap_per_s']:g}/s, "
              f"premises matched per segment; rates tried {bd['rates_tried_per_s']} /s):")
        for c in bd["cases"]:
            ff = c["first_failed"]
            print(f"  {c['restriction']:<36s} certifiable up to {c['max_feasible_rate_per_s']} /s"
                  + (f" ({ff['status']} at {ff['rate_per_s']:g} /s)" if ff else ""))
        e = bd["frozen_optimal_decay_at_strict_edge_per_s"]
        print(f"  frozen-optimal gains' own decay at the strict edge J2 = J2_strict: {e['min']:.2f}-{e['max']:.2f} /s "
              "(the static force-balance direction turns unobservable there, whatever the gain)")
    out = Path(args.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {out} ({res['seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

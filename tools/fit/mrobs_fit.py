#!/usr/bin/env python3
"""tools/mrobs fit: fit the MR damper models to the dyno data and report.

Runs the C++ fitter (build/host-release/tools/fit/mrobs-fit, built by the front door; the build
directory can be overridden with MROBS_BUILD_DIR), which writes gains/fit/damper_fit.json and
the simulated traces under out/fit/traces/, then draws the force-velocity and
force-displacement loops per current (like the paper's Fig. 2) and writes a human-readable
report, all under out/fit/.

Options not listed here (--train, --heldout, --nees, --models, --starts, --sp-starts,
--threads, --train-cycles, --spx-law) are passed to the fitter unchanged.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def die(msg: str, code: int = 2) -> None:
    print(f"mrobs fit: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def fitter_binary() -> Path:
    build = Path(os.environ.get("MROBS_BUILD_DIR", ROOT / "build" / "host-release"))
    exe = build / "tools" / "fit" / "mrobs-fit"
    if not exe.is_file():
        die(f"{exe}: fitter not built (run tools/mrobs build, or set MROBS_BUILD_DIR)")
    return exe


def read_traces(path: Path):
    """CSV written by the fitter: '# role ...' comment, header, numeric rows."""
    import numpy as np

    with path.open() as f:
        meta = f.readline().lstrip("#").split()
        cols = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=2, ndmin=2)
    info = dict(zip(meta[0::2], meta[1::2]))
    return info, {c: data[:, k] for k, c in enumerate(cols)}


def mid_cycle(t, freq_hz: float):
    """Index mask of one full period in the middle of a sine test (records may ramp at the ends)."""
    t0 = 0.5 * (t[0] + t[-1]) - 0.5 / freq_hz
    return (t >= t0) & (t <= t0 + 1.0 / freq_hz)


MODELS = [("F_bouc_wen_N", "Bouc-Wen (linear law, n=2)", "tab:blue"),
          ("F_bouc_wen_observer_N", "Bouc-Wen observer model (z_max >= 0.5 mm, beta >= 0)", "tab:orange"),
          ("F_bouc_wen_extended_N", "Bouc-Wen extended (cubic i, |v|^m)", "tab:green"),
          ("F_bouc_wen_tanh_viscous_N", "Bouc-Wen + cs(i) tanh(v/v_s), cubic alpha(i)", "tab:purple"),
          ("F_spencer_N", "Spencer (1997)", "tab:red"),
          ("F_spencer_extended_N", "Spencer extended", "tab:brown")]


def plot_loops(out: Path, fit: dict) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    traces = sorted((out / "traces").glob("*mm*Hz*A.csv"))
    by_current: dict[float, list] = {}
    for p in traces:
        info, d = read_traces(p)
        by_current.setdefault(float(info["current_A"]), []).append((p.stem, info, d))
    written = []
    for cur, items in sorted(by_current.items()):
        present = [m for m in MODELS if m[0] in items[0][2]]
        fig, axes = plt.subplots(2, len(present), figsize=(5.2 * len(present), 8.5), squeeze=False)
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(items)))
        for j, (col, title, _) in enumerate(present):
            key = {"F_bouc_wen_N": "bouc_wen", "F_bouc_wen_observer_N": "bouc_wen_observer",
                   "F_bouc_wen_extended_N": "bouc_wen_extended",
                   "F_bouc_wen_tanh_viscous_N": "bouc_wen_tanh_viscous", "F_spencer_N": "spencer",
                   "F_spencer_extended_N": "spencer_extended"}[col]
            scores = {f["file"].split("/")[-1]: f for f in fit.get(key, {}).get("per_file", [])}
            for (stem, info, d), c in zip(items, colours):
                m = mid_cycle(d["t_s"], float(info["freq_Hz"]))
                s = scores.get(stem + ".txt", {})
                lab = f"{stem} ({info['role']}, {100 * s.get('force_nrmse', math.nan):.1f}%)"
                for row, xk, sc in ((0, "v_mps", 1e3), (1, "x_m", 1e3)):
                    ax = axes[row][j]
                    ax.plot(d[xk][m] * sc, d["F_meas_N"][m], color="0.55", lw=2.2, alpha=0.7)
                    ax.plot(d[xk][m] * sc, d[col][m], color=c, lw=1.1, label=lab if row == 0 else None)
            # the extended block's law is chosen by --spx-law: say which, wrapped to the panel
            law = fit.get(key, {}).get("law", "") if key == "spencer_extended" else ""
            law = "\n".join(textwrap.wrap(law, 48))
            axes[0][j].set_title(f"{title}{chr(10) + law if law else ''}\nmeasured (grey) vs model, {cur:g} A",
                                 fontsize=8 if law else None)
            axes[0][j].set_xlabel("velocity [mm/s]")
            axes[1][j].set_xlabel("displacement [mm]")
            for row in (0, 1):
                axes[row][j].set_ylabel("force [N]")
                axes[row][j].grid(True, alpha=0.3)
            axes[0][j].legend(fontsize=6.5, loc="upper left")
        fig.suptitle(f"MR damper dyno tests at {cur:g} A: force-velocity and force-displacement loops "
                     "(one period from the middle of each test)")
        fig.tight_layout()
        name = out / f"loops_{str(cur).replace('.', 'p')}A.png"
        fig.savefig(name, dpi=90)
        plt.close(fig)
        written.append(name)
    prof = fit.get("bouc_wen", {}).get("variable_projection_profile")
    if prof:
        # cost landscape of the linear-law n = 2 Bouc-Wen over the loop scale z_max: shows
        # where the optimum is and how much worse the mm-scale basin is
        fig, ax = plt.subplots(figsize=(7.5, 4.8))
        zm = np.array(prof["zmax_m"]) * 1e3
        ax.semilogx(zm, 100 * np.array(prof["rms_file_nrmse"]), "o-", color="tab:blue",
                    label="grid optimum per z_max (best beta/gamma, linear part exact, no robust loss)")
        ntrain = max(1, len(fit["data"]["train"]))
        for st in fit["bouc_wen"].get("starts", []):
            ax.annotate("", xy=(st["final_zmax_m"] * 1e3, 100 * math.sqrt(2 * st["cost"] / ntrain)),
                        xytext=(st["zmax_m"] * 1e3, 100 * math.sqrt(2 * st["grid_cost"] / ntrain)),
                        arrowprops=dict(arrowstyle="->", color="tab:red", lw=1))
            ax.plot(st["final_zmax_m"] * 1e3, 100 * math.sqrt(2 * st["cost"] / ntrain), "x", color="tab:red")
        ax.plot([], [], color="tab:red", label="ceres multi-start: grid start -> optimum (Huber loss)")
        obs = fit.get("bouc_wen_observer")
        if obs:
            zj = obs["z_jacobian"]
            ax.axvspan(zm[0], 1e3 * obs["constraints"]["z_max_min_m"], color="0.85", alpha=0.6,
                       label="not certifiable by the observer synthesis (z_max < z_max_min)")
            ax.plot(1e3 * zj["z_max_m"], 100 * math.sqrt(2 * obs["fit"]["cost"] / ntrain), "s", color="tab:orange",
                    label=f"bouc_wen_observer optimum (beta/gamma = {zj['beta_over_gamma']:.2f})")
        ax.set_xlabel("z_max = sqrt(A/(gamma+beta)) [mm]")
        ax.set_ylabel("RMS over training files of force NRMSE [%]")
        ax.set_title("Bouc-Wen (linear laws, n = 2): cost profile over the loop scale")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7.5)
        fig.tight_layout()
        name = out / "bw_profile.png"
        fig.savefig(name, dpi=90)
        plt.close(fig)
        written.append(name)
    nees = out / "traces" / "nees.csv"
    if nees.is_file():
        d = np.genfromtxt(nees, delimiter=",", names=True)
        fig, ax = plt.subplots(2, 1, figsize=(12, 7))
        t0 = d["t_s"][0] + 12.0
        m = (d["t_s"] >= t0) & (d["t_s"] < t0 + 1.5)
        n = fit.get("nees", {})
        ax[0].plot(d["t_s"][m], d["F_meas_N"][m], "k", lw=1.4, label="measured")
        ax[0].plot(d["t_s"][m], d["F_spencer_published_N"][m], "tab:orange", lw=1,
                   label=f"Spencer 1997 published ({100 * n.get('spencer_published_force_nrmse', math.nan):.1f}%)")
        ax[0].plot(d["t_s"][m], d["F_spencer_fit_N"][m], "tab:red", lw=1,
                   label=f"Spencer, project fit ({100 * n.get('spencer_fit_force_nrmse', math.nan):.1f}%)")
        ax[0].set_ylabel("force [N]")
        ax[0].legend(fontsize=8)
        ax[0].grid(True, alpha=0.3)
        ax[1].plot(d["t_s"][m], d["u_V"][m], "k", lw=1)
        ax[1].set_ylabel("command voltage [V]")
        ax[1].set_xlabel("t [s]")
        ax[1].grid(True, alpha=0.3)
        fig.suptitle("NEES white-noise test (Dyke, prototype damper of Spencer et al. 1997)")
        fig.tight_layout()
        name = out / "nees.png"
        fig.savefig(name, dpi=90)
        plt.close(fig)
        written.append(name)
    return written


BLOCKS = ("bouc_wen", "bouc_wen_observer", "bouc_wen_cubic_law", "bouc_wen_extended", "bouc_wen_tanh_viscous",
          "spencer", "spencer_extended")


def fmt_pct(v) -> str:
    return "n/a" if v is None else f"{100 * v:.2f} %"


def write_report(out: Path, fit: dict, json_path: Path, cmd: list[str], plots: list[Path]) -> Path:
    lines = ["# Damper model fit report", "",
             f"Generated by `tools/mrobs fit` ({' '.join(cmd[1:])}); machine-readable result: "
             f"`{json_path}`. Runtime {fit.get('runtime_s', 0):.1f} s.", ""]
    observer = fit.get("observer_model")
    # one summary row per block (the numbers the bars are judged on), then a section per block
    lines += ["| block | law | held-out NRMSE mean / pooled / worst | train | bar |", "|---|---|---|---:|---|"]
    for key in BLOCKS:
        m = fit.get(key)
        if m:
            lines.append(f"| `{key}`{' (observer model)' if key == observer else ''} | {m['law']} | "
                         f"{fmt_pct(m['heldout_force_nrmse'])} / {fmt_pct(m['heldout_force_nrmse_pooled'])} / "
                         f"{fmt_pct(m['heldout_force_nrmse_max'])} | {fmt_pct(m['train_force_nrmse'])} | "
                         f"{fmt_pct(m['heldout_bar'])}: {'met' if m['meets_bar'] else 'NOT met'} |")
    lines.append("")
    for key, title in (("bouc_wen", "Bouc-Wen, paper eqs. (1)-(5), linear laws, n = 2 (unconstrained optimum)"),
                       ("bouc_wen_observer", "Bouc-Wen, paper eqs. (1)-(5), linear laws, n = 2, certifiability "
                                             "constraints"),
                       ("bouc_wen_extended", "Bouc-Wen, extended: cubic current laws + power-law viscous term"),
                       ("bouc_wen_tanh_viscous", "Bouc-Wen + saturating viscous term cs(i) tanh(v/v_s), cubic alpha(i)"),
                       ("bouc_wen_cubic_law", "Bouc-Wen, cubic current laws (diagnostic)"),
                       ("spencer", "Spencer, Dyke, Sain & Carlson (1997)"),
                       ("spencer_extended", "Spencer, extended current laws / viscous element")):
        m = fit.get(key)
        if not m:
            continue
        lines += [f"## {title}{' (observer model)' if key == observer else ''}", "",
                  f"law `{m['law']}`; held-out force NRMSE {fmt_pct(m['heldout_force_nrmse'])} "
                  f"(pooled {fmt_pct(m['heldout_force_nrmse_pooled'])}, worst {fmt_pct(m['heldout_force_nrmse_max'])}), "
                  f"train {fmt_pct(m['train_force_nrmse'])}; bar {fmt_pct(m['heldout_bar'])}: "
                  f"{'met' if m['meets_bar'] else 'NOT met'}.", "",
                  "| parameter | value | std. error |", "|---|---:|---:|"]
        for k, v in m["params"].items():
            e = m["stderr"].get(k)
            fixed = k in m.get("fixed", [])
            lines.append(f"| {k} | {v:.6g} | {'fixed' if fixed else ('n/a' if e is None else f'{e:.3g}')} |")
        f = m.get("fit", {})
        lines += ["", f"Fit: cost {f.get('cost')}, {f.get('iterations')} iterations, {f.get('residuals')} residuals, "
                  f"multi-start costs {f.get('start_costs')}; std. errors from the ceres covariance scaled by the "
                  f"residual variance and inflated by the residual autocorrelation factor "
                  f"{f.get('residual_autocorrelation_inflation', 0):.1f}; integrator check max |dNRMSE| "
                  f"{f.get('integrator_check_max_abs_dnrmse')}.", ""]
        if m.get("variable_projection_profile"):
            pr = m["variable_projection_profile"]
            lines += ["Start grid (variable projection: for each z_max the best beta/gamma and the exact "
                      "least-squares linear parameters; the cost landscape of the whole model over the loop scale):", "",
                      "| z_max [mm] | best beta/gamma | RMS file NRMSE (no robust loss) |", "|---:|---:|---:|"]
            for z, b, e in zip(pr["zmax_m"], pr["best_beta_over_gamma"], pr["rms_file_nrmse"]):
                lines.append(f"| {1e3 * z:.3f} | {b:.3f} | {100 * e:.2f} % |")
            p1 = m.get("variable_projection_profile_n1")
            if p1:
                k1 = min(range(len(p1["cost"])), key=lambda j: p1["cost"][j])
                k2 = min(range(len(pr["cost"])), key=lambda j: pr["cost"][j])
                lines += ["", f"Exponent: the same profile with n = 1 has its best RMS file NRMSE "
                          f"{100 * p1['rms_file_nrmse'][k1]:.2f} % at z_max {1e3 * p1['zmax_m'][k1]:.3f} mm "
                          f"(n = 2: {100 * pr['rms_file_nrmse'][k2]:.2f} % at {1e3 * pr['zmax_m'][k2]:.3f} mm)"
                          + (": the exponent is not what limits the fit." if p1["cost"][k1] > 0.9 * pr["cost"][k2]
                             else ": n = 1 fits clearly better.")]
            lines += ["", "| start z_max [mm] | start beta/gamma | final z_max [mm] | final beta/gamma | final cost |",
                      "|---:|---:|---:|---:|---:|"]
            for st in m.get("starts", []):
                lines.append(f"| {1e3 * st['zmax_m']:.3f} | {st['beta_over_gamma']:.3f} | {1e3 * st['final_zmax_m']:.3f} | "
                             f"{st['final_beta_over_gamma']:.3f} | {st['cost']:.5f} |")
            lines.append("")
        if m.get("constraints"):
            c, zj, zu = m["constraints"], m["z_jacobian"], m["z_jacobian_unconstrained"]
            lines += [f"Constraints: z_max >= {1e3 * c['z_max_min_m']:.2f} mm, {c['beta_over_gamma_min']:g} <= beta/gamma <= "
                      f"{c['beta_over_gamma_max']:g} (active at the optimum: {', '.join(c['active_at_optimum']) or 'none'}). "
                      f"Reason: {c['reason']}.", "",
                      "| | z_max [mm] | beta/gamma | max J1 = dg/dv | min J2 = dg/dz [1/s] |", "|---|---:|---:|---:|---:|",
                      f"| this block | {1e3 * zj['z_max_m']:.3f} | {zj['beta_over_gamma']:.3f} | {zj['J1_max']:.2f} | "
                      f"{zj['J2_min_per_s']:.3g} |",
                      f"| `bouc_wen` (unconstrained) | {1e3 * zu['z_max_m']:.3f} | {zu['beta_over_gamma']:.3f} | "
                      f"{zu['J1_max']:.1f} | {zu['J2_min_per_s']:.3g} |", "",
                      f"Held-out mean NRMSE cost of the constraints: "
                      f"+{100 * m['cost_vs_bouc_wen']['heldout_force_nrmse_increase']:.2f} points vs `bouc_wen`. "
                      f"Standard errors: {c['stderr_note']}.", "",
                      "| start z_max [mm] | start beta/gamma | final z_max [mm] | final beta/gamma | final cost |",
                      "|---:|---:|---:|---:|---:|"]
            for st in m.get("starts", []):
                lines.append(f"| {1e3 * st['zmax_m']:.3f} | {st['beta_over_gamma']:.3f} | {1e3 * st['final_zmax_m']:.3f} | "
                             f"{st['final_beta_over_gamma']:.3f} | {st['cost']:.5f} |")
            lines.append("")
        if m.get("eta_source"):
            lines += [f"eta: {m['eta_source']}.", ""]
        lines += ["| file | role | current [A] | force NRMSE | RMS error [N] |", "|---|---|---:|---:|---:|"]
        for p in m["per_file"]:
            lines.append(f"| {p['file']} | {p['role']} | {p['current_A']:g} | {fmt_pct(p['force_nrmse'])} | "
                         f"{p['rms_error_N']:.1f} |")
        lines.append("")
    n = fit.get("nees")
    if n:
        lines += ["## NEES white-noise test (1997 prototype damper, per volt)", "",
                  f"Scored from {n['score_from_s']} s; fit on [{n['score_from_s']}, {n['train_until_s']:.2f}) s, "
                  "test on the rest.", "",
                  "| | all | train part | test part |", "|---|---:|---:|---:|",
                  f"| Spencer 1997 published | {fmt_pct(n['spencer_published_force_nrmse'])} | "
                  f"{fmt_pct(n['spencer_published_force_nrmse_train'])} | {fmt_pct(n['spencer_published_force_nrmse_test'])} |",
                  f"| Spencer, project fit | {fmt_pct(n['spencer_fit_force_nrmse'])} | "
                  f"{fmt_pct(n['spencer_fit_force_nrmse_train'])} | {fmt_pct(n['spencer_fit_force_nrmse_test'])} |", "",
                  "| parameter | fit | std. error | published |", "|---|---:|---:|---:|"]
        for k, v in n["params"].items():
            lines.append(f"| {k} | {v:.6g} | {n['stderr'].get(k) or 0:.3g} | {n['published_params'].get(k, math.nan):.6g} |")
        lines.append("")
    if plots:
        lines += ["## Plots", ""] + [f"- `{p.name}`" for p in plots] + [""]
    lines += [f"Observer model: `{fit.get('observer_model')}` — {fit.get('observer_model_note', '')}.", ""]
    rep = out / "report.md"
    rep.write_text("\n".join(lines))
    return rep


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="tools/mrobs fit", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=str(ROOT / ".." / "shared" / "data"),
                    help="data folder with mr-dyno-sine/ and mr-dyno-whitenoise/ (default ../shared/data)")
    ap.add_argument("--json", default=str(ROOT / "gains" / "fit" / "damper_fit.json"),
                    help="result file (default gains/fit/damper_fit.json)")
    ap.add_argument("--out", default=str(ROOT / "out" / "fit"), help="plots, traces, report (default out/fit)")
    ap.add_argument("--no-plots", action="store_true", help="skip the matplotlib plots")
    args, passthrough = ap.parse_known_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    cmd = [str(fitter_binary()), "--data", args.data, "--json", args.json, "--out", str(out), *passthrough]
    print("+ " + " ".join(cmd), flush=True)
    log = (out / "fit.log").open("w")
    # stderr passes through: a bad-input error stays one line on stderr
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=None, text=True, cwd=ROOT)
    assert proc.stdout is not None
    for line in proc.stdout:
        sys.stdout.write(line)
        sys.stdout.flush()
        log.write(line)
    rc = proc.wait()
    log.close()
    if rc != 0:
        return rc
    fit = json.loads(Path(args.json).read_text())
    plots = [] if args.no_plots else plot_loops(out, fit)
    rep = write_report(out, fit, Path(args.json), cmd, plots)
    for p in plots:
        print(f"mrobs fit: plot {p}")
    print(f"mrobs fit: report {rep}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

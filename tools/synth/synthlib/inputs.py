"""Input files of `tools/mrobs synth`: the vehicle TOML and the damper fit JSON.

Every reader validates what it returns. A problem raises InputError whose message is ONE line
naming the file and the field (the front door prints it and exits non-zero).
"""
from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, asdict
from pathlib import Path

VEHICLE_SCHEMA = "mrobs.vehicle/1"
FIT_SCHEMA = "mrobs.damperfit/1"

# Bouc-Wen parameter names exactly as gains/fit/damper_fit.json and design.json spell them
# (SI, z in metres; eqs. 1-5 of the paper).
BW_KEYS = ("c0a_Ns_per_m", "c0b_Ns_per_mA", "k0_N_per_m", "alpha_a_N_per_m", "alpha_b_N_per_mA",
           "A", "beta_per_m_n", "gamma_per_m_n", "n", "eta_per_s")


class InputError(Exception):
    """Bad input: the message is one line naming the file and field."""


@dataclass(frozen=True)
class Vehicle:
    name: str
    provenance: str
    m_s_kg: float
    m_u_kg: float
    k_s_N_per_m: float
    k_t_N_per_m: float
    v_max_mps: float
    x1_max_m: float
    sample_rate_Hz: float
    noise_rms_mps2: float
    bias_max_mps2: float
    accel_limit_mps2: float
    invalid_after_samples: int
    sprung_fill_max_samples: int

    @property
    def Ts_s(self) -> float:
        return 1.0 / self.sample_rate_Hz


@dataclass(frozen=True)
class Damper:
    """Bouc-Wen damper, eqs. (1)-(5): F = c0(i) v + k0 x1 + alpha(i) z,
    z' = -gamma |v| z |z|^(n-1) - beta v |z|^n + A v, c0 = c0a + c0b i, alpha = alpha_a + alpha_b i,
    i' = -eta (i - u)."""
    c0a_Ns_per_m: float
    c0b_Ns_per_mA: float
    k0_N_per_m: float
    alpha_a_N_per_m: float
    alpha_b_N_per_mA: float
    A: float
    beta_per_m_n: float
    gamma_per_m_n: float
    n: float
    eta_per_s: float

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FitInput:
    path: str
    damper: Damper
    current_max_A: float
    fit_record: dict  # what design.json's "fit" key records (data files, held-out NRMSE, ...)


def _num(where: str, table: dict, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
    if key not in table:
        raise InputError(f"{where}: missing field '{key}'")
    val = table[key]
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise InputError(f"{where}: field '{key}' must be a number, got {val!r}")
    val = float(val)
    if not math.isfinite(val):
        raise InputError(f"{where}: field '{key}' is not finite ({val})")
    if positive and not val > 0.0:
        raise InputError(f"{where}: field '{key}' must be > 0, got {val:g}")
    if nonneg and val < 0.0:
        raise InputError(f"{where}: field '{key}' must be >= 0, got {val:g}")
    return val


def _table(where: str, doc: dict, key: str) -> dict:
    t = doc.get(key)
    if not isinstance(t, dict):
        raise InputError(f"{where}: missing table '[{key}]'")
    return t


def load_vehicle(path: Path) -> Vehicle:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: vehicle file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    if doc.get("schema") != VEHICLE_SCHEMA:
        raise InputError(f"{path}: field 'schema' must be '{VEHICLE_SCHEMA}', got {doc.get('schema')!r}")
    qc = _table(str(path), doc, "quarter_car")
    env = _table(str(path), doc, "envelope")
    sen = _table(str(path), doc, "sensors")
    w = f"{path} [quarter_car]"
    masses = {k: _num(w, qc, k, positive=True) for k in ("m_s_kg", "m_u_kg", "k_s_N_per_m", "k_t_N_per_m")}
    w = f"{path} [envelope]"
    v_max = _num(w, env, "v_max_mps", positive=True)
    x1_max = _num(w, env, "x1_max_m", positive=True)
    w = f"{path} [sensors]"
    fs = _num(w, sen, "sample_rate_Hz", positive=True)
    noise = _num(w, sen, "noise_rms_mps2", positive=True)
    bias = _num(w, sen, "bias_max_mps2", nonneg=True)
    alim = _num(w, sen, "accel_limit_mps2", positive=True)
    inv = _num(w, sen, "invalid_after_samples", positive=True)
    if inv != int(inv) or inv > 1e6:
        raise InputError(f"{w}: field 'invalid_after_samples' must be an integer 1..1000000, got {inv:g}")
    # optional (gain_table.h, outage limits): without it a sprung-only gap has the same limit
    sfill = _num(w, sen, "sprung_fill_max_samples", positive=True) if "sprung_fill_max_samples" in sen else inv
    if sfill != int(sfill) or sfill > 1e6 or sfill < inv:
        raise InputError(f"{w}: field 'sprung_fill_max_samples' must be an integer "
                         f"invalid_after_samples ({int(inv)})..1000000, got {sfill:g}")
    return Vehicle(name=str(doc.get("name", path.stem)), provenance=str(doc.get("provenance", "")),
                   v_max_mps=v_max, x1_max_m=x1_max, sample_rate_Hz=fs, noise_rms_mps2=noise,
                   bias_max_mps2=bias, accel_limit_mps2=alim, invalid_after_samples=int(inv),
                   sprung_fill_max_samples=int(sfill), **masses)


def load_fit(path: Path) -> FitInput:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: damper fit file not found") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON: line {exc.lineno}: {exc.msg}") from None
    if not isinstance(doc, dict) or doc.get("schema") != FIT_SCHEMA:
        got = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise InputError(f"{path}: field 'schema' must be '{FIT_SCHEMA}', got {got!r}")
    # the block the observer uses: 'observer_model' names it (tools/mrobs fit writes it, e.g. the
    # certifiability-constrained 'bouc_wen_observer'); 'bouc_wen' when the file does not say
    block = doc.get("observer_model", "bouc_wen")
    if not isinstance(block, str) or not block.startswith("bouc_wen"):
        raise InputError(f"{path}: field 'observer_model' must name a Bouc-Wen block, got {block!r}")
    bw = doc.get(block)
    if not isinstance(bw, dict):
        raise InputError(f"{path}: missing object '{block}' (named by 'observer_model')")
    par = bw.get("params")
    if not isinstance(par, dict):
        raise InputError(f"{path}: missing object '{block}.params'")
    w = f"{path} {block}.params"
    vals = {}
    for k in BW_KEYS:
        vals[k] = _num(w, par, k, positive=k in ("c0a_Ns_per_m", "A", "n", "eta_per_s"),
                       nonneg=k in ("c0b_Ns_per_mA", "alpha_a_N_per_m", "alpha_b_N_per_mA"))
    if vals["n"] != 2.0:
        # The firmware form (gain_table.h) implements eq. (2) with n = 2 only.
        raise InputError(f"{w}: field 'n' must be 2 for MROBS_FORM_DMVT_BLENDED, got {vals['n']:g}")
    if vals["gamma_per_m_n"] <= 0.0 or abs(vals["beta_per_m_n"]) > vals["gamma_per_m_n"]:
        # gamma >= |beta| keeps z bounded by (A/(gamma+beta))^(1/n) and J2 = dg/dz <= 0 (the
        # sector construction and the linearly implicit z step rely on both).
        raise InputError(f"{w}: fields 'gamma_per_m_n'/'beta_per_m_n' need gamma > 0 and |beta| <= gamma "
                         f"(got gamma {vals['gamma_per_m_n']:g}, beta {vals['beta_per_m_n']:g})")
    imax = doc.get("current_max_A", 1.0)
    imax = _num(str(path), {"current_max_A": imax}, "current_max_A", positive=True)
    rec = {"file": str(path), "schema": doc.get("schema"), "block": block,
           "current_law": bw.get("current_law", bw.get("law", doc.get("current_law", "linear")))}
    if "note" in doc:
        rec["note"] = doc["note"]
    for k in ("generated_by", "data", "train", "heldout", "train_files", "heldout_files"):
        if k in doc:
            rec[k] = doc[k]
        if k in bw:
            rec[k] = bw[k]
    for k, v in bw.items():
        if k != "params" and ("nrmse" in k.lower() or k in ("law", "stderr", "fixed", "eta_source",
                                                              "meets_bar", "heldout_bar", "constraints")):
            rec[k] = v
    if block != "bouc_wen" and isinstance(doc.get("bouc_wen"), dict):
        # what the unconstrained best fit of the same model reaches, next to the observer's block
        ub = doc["bouc_wen"]
        rec["unconstrained_bouc_wen"] = {k: ub.get(k) for k in ("heldout_force_nrmse", "train_force_nrmse",
                                                                 "heldout_force_nrmse_max", "meets_bar")}
    if "observer_model_note" in doc:
        rec["observer_model_note"] = doc["observer_model_note"]
    others = {}
    for k, v in doc.items():
        if isinstance(v, dict) and "heldout_force_nrmse" in v and k != block:
            others[k] = {"law": v.get("law"), "heldout_force_nrmse": v.get("heldout_force_nrmse"),
                         "meets_bar": v.get("meets_bar"), "heldout_bar": v.get("heldout_bar")}
    if others:
        rec["other_blocks"] = others
    if isinstance(doc.get("nees"), dict):
        rec["nees"] = {k: doc["nees"].get(k) for k in ("file", "spencer_published_force_nrmse",
                                                        "spencer_fit_force_nrmse", "fit_beats_published")}
    if "heldout_force_nrmse" not in rec:
        rec["heldout_force_nrmse"] = doc.get("heldout_force_nrmse")
    if "data" not in rec:
        rec["data"] = []
    extra = sorted(set(par) - set(BW_KEYS))
    if extra:
        # e.g. a force offset f0_N or x0_m: not part of eqs. (1)-(5) as the firmware runs them
        rec["params_not_modelled_by_the_observer"] = {k: par[k] for k in extra}
    return FitInput(path=str(path), damper=Damper(**vals), current_max_A=imax, fit_record=rec)

"""Design profiles (schema mrobs.synthprofile/1): a named gain set built from the vehicle and fit
files with a different envelope and performance objective, e.g. gains/robust/profile.toml.

A profile may override the vehicle's [envelope] and [sensors] limits the sectors and the table are
built on, and sets DesignConfig fields (design.py, z_step included) in [design]. [acquisition]
(`seconds` plus DesignConfig overrides) adds a separately certified acquisition-phase set
(gain_table.h step 4); with `freeze_bias = true` (and no overrides) that set is the steady gains
with the bias-state gain 0, certified on the (x1, v, z) error block. [accuracy] may exempt the sensor-
bias scenarios from the 2 % gate, with a reason that is recorded in design.json (never silently).
Every key is validated: an unknown or ill-typed one is an InputError naming the file and key.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .design import DesignConfig
from .model import Z_STEPS
from .inputs import InputError, Vehicle

PROFILE_SCHEMA = "mrobs.synthprofile/1"
ENVELOPE_KEYS = {"v_max_mps", "x1_max_m"}
SENSOR_KEYS = {"accel_limit_mps2", "noise_rms_mps2", "bias_max_mps2"}
# DesignConfig fields a profile may set (name comes from the profile's top-level name); z_step selects
# the firmware form: "linearly-implicit" (form 1) or "implicit" (form 2, gain_table.h)
DESIGN_KEYS = {f.name for f in dataclasses.fields(DesignConfig)} - {"name"}


@dataclass(frozen=True)
class Profile:
    path: Path
    name: str
    description: str
    envelope: dict
    sensors: dict
    cfg: DesignConfig
    ungate_bias_scenarios: bool
    ungate_reason: str
    # acquisition phase (gain_table.h step 4): gain_acq for acq_seconds after (re)initialisation,
    # synthesised with acq_cfg (the steady cfg with the [acquisition] overrides); None = no phase
    acq_seconds: float | None = None
    acq_cfg: DesignConfig | None = None
    # freeze_bias: the acquisition set is the steady gains with the bias-state gain 0 (b is not
    # learned while the other errors are large), certified on the (x1, v, z) block by analysis
    acq_freeze_bias: bool = False

    def vehicle(self, veh: Vehicle) -> Vehicle:
        return dataclasses.replace(veh, **self.envelope, **self.sensors)

    def record(self) -> dict:
        return {"name": self.name, "description": self.description, "envelope_overrides": self.envelope,
                "sensor_overrides": self.sensors, "acquisition_seconds": self.acq_seconds,
                **({"acquisition_freeze_bias": True} if self.acq_freeze_bias else {}),
                "accuracy_gate": {"bias_scenarios_gated": not self.ungate_bias_scenarios,
                                  "reason": self.ungate_reason or None}}


def _section(path: Path, doc: dict, key: str, allowed: set) -> dict:
    sec = doc.get(key, {})
    if not isinstance(sec, dict):
        raise InputError(f"{path}: [{key}] must be a table")
    for k in sec:
        if k not in allowed:
            raise InputError(f"{path} [{key}]: unknown field '{k}' (allowed: {', '.join(sorted(allowed))})")
    return sec


def _positive(path: Path, sec: str, key: str, val) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0:
        raise InputError(f"{path} [{sec}]: field '{key}' must be a finite number > 0, got {val!r}")
    return float(val)


def _design_fields(path: Path, sec: str, des: dict) -> dict:
    """Validated DesignConfig keyword arguments of a [design]-like section."""
    types = {f.name: f.type for f in dataclasses.fields(DesignConfig)}
    kw = {}
    for k, v in des.items():
        t = types[k]
        if t in (bool, "bool"):
            if not isinstance(v, bool):
                raise InputError(f"{path} [{sec}]: field '{k}' must be true or false, got {v!r}")
        elif t in (int, "int"):
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{path} [{sec}]: field '{k}' must be an integer >= 1, got {v!r}")
        elif t in (float, "float"):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InputError(f"{path} [{sec}]: field '{k}' must be a finite number >= 0, got {v!r}")
            v = float(v)
        elif not isinstance(v, str):
            raise InputError(f"{path} [{sec}]: field '{k}' must be a string, got {v!r}")
        if k == "z_step" and v not in Z_STEPS:
            raise InputError(f"{path} [{sec}]: field 'z_step' must be one of {', '.join(Z_STEPS)}, got {v!r}")
        kw[k] = v
    if kw.get("decay_rate_per_s", 1.0) <= 0:
        raise InputError(f"{path} [{sec}]: field 'decay_rate_per_s' must be > 0")
    return kw


def load_profile(path: Path) -> Profile:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: profile file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    if doc.get("schema") != PROFILE_SCHEMA:
        raise InputError(f"{path}: field 'schema' must be '{PROFILE_SCHEMA}', got {doc.get('schema')!r}")
    for k in doc:
        if k not in {"schema", "name", "description", "envelope", "sensors", "design", "acquisition", "accuracy"}:
            raise InputError(f"{path}: unknown field '{k}'")
    name = doc.get("name")
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name) \
            or name in ("paper-literal", "no-bias-state", "implicit-z"):
        raise InputError(f"{path}: field 'name' must be a new gain-set name of [A-Za-z0-9_-], got {name!r}")
    env = {k: _positive(path, "envelope", k, v) for k, v in _section(path, doc, "envelope", ENVELOPE_KEYS).items()}
    sen = {k: _positive(path, "sensors", k, v) for k, v in _section(path, doc, "sensors", SENSOR_KEYS).items()}
    kw = _design_fields(path, "design", _section(path, doc, "design", DESIGN_KEYS))
    if kw.get("decay_rate_per_s", 1.0) <= 0:
        raise InputError(f"{path} [design]: field 'decay_rate_per_s' must be > 0")
    acc = _section(path, doc, "accuracy", {"gate_bias_scenarios", "reason"})
    gate = acc.get("gate_bias_scenarios", True)
    if not isinstance(gate, bool):
        raise InputError(f"{path} [accuracy]: field 'gate_bias_scenarios' must be true or false, got {gate!r}")
    reason = acc.get("reason", "")
    if not gate and (not isinstance(reason, str) or len(reason.strip()) < 20):
        raise InputError(f"{path} [accuracy]: 'gate_bias_scenarios = false' needs a 'reason' (a sentence)")
    cfg = DesignConfig(name=name, **kw)
    acq_seconds, acq_cfg = None, None
    freeze_bias = False
    acq = _section(path, doc, "acquisition", (DESIGN_KEYS | {"seconds", "freeze_bias"}) - {"z_step", "bias_state"})
    if acq:
        if "seconds" not in acq:
            raise InputError(f"{path} [acquisition]: field 'seconds' missing (length of the phase)")
        acq_seconds = _positive(path, "acquisition", "seconds", acq["seconds"])
        if acq_seconds > 60.0:
            raise InputError(f"{path} [acquisition]: field 'seconds' must be <= 60, got {acq_seconds!r}")
        freeze_bias = acq.get("freeze_bias", False)
        if not isinstance(freeze_bias, bool):
            raise InputError(f"{path} [acquisition]: field 'freeze_bias' must be true or false, got {freeze_bias!r}")
        akw = _design_fields(path, "acquisition", {k: v for k, v in acq.items() if k not in ("seconds", "freeze_bias")})
        if freeze_bias and akw:
            raise InputError(f"{path} [acquisition]: 'freeze_bias = true' runs the steady gains with the bias "
                             f"gain 0, so design field '{sorted(akw)[0]}' has no meaning there")
        if freeze_bias and not cfg.bias_state:
            raise InputError(f"{path} [acquisition]: 'freeze_bias = true' needs the bias state (bias_state = true)")
        acq_cfg = dataclasses.replace(cfg, name=name + "/acquisition", **akw)
    return Profile(path=path, name=name, description=str(doc.get("description", "")), envelope=env,
                   sensors=sen, cfg=cfg, ungate_bias_scenarios=not gate,
                   ungate_reason=str(reason).strip(), acq_seconds=acq_seconds, acq_cfg=acq_cfg,
                   acq_freeze_bias=freeze_bias)

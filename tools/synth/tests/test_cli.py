"""The front end: --check fails on a modified set (that it passes on the committed sets is the
ctest synth.check, tools/synth/CMakeLists.txt, the same command); bad input ends with exit 2 and one line
naming the field (or the vertex for an infeasible LMI), and writes no table."""
import json
import os
import subprocess
import sys

import pytest

from conftest import DEFAULT_VEHICLE, FIXTURE_FIT, ROOT, SYNTH

SCRIPT = SYNTH / "mrobs_synth.py"


class Result:
    def __init__(self, rc, out, err):
        self.returncode, self.stdout, self.stderr = rc, out, err


@pytest.fixture
def run(capsys):
    """mrobs_synth.main in-process (the solver stack is imported once for all tests)."""
    sys.path.insert(0, str(SYNTH))
    import mrobs_synth

    def _run(*args):
        capsys.readouterr()
        rc = mrobs_synth.main([str(a) for a in args])
        cap = capsys.readouterr()
        return Result(rc, cap.out, cap.err)
    return _run


def test_script_runs_standalone():
    """The entry point as the front door runs it: a separate interpreter, --help."""
    env = dict(os.environ, MROBS_SOURCE_DIR=str(ROOT))
    r = subprocess.run([sys.executable, str(SCRIPT), "--help"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0 and "--check" in r.stdout


def test_check_fails_on_a_modified_file(tmp_path, run):
    import shutil
    for name in ("default",):
        shutil.copytree(ROOT / "gains" / name, tmp_path / name)
    c = tmp_path / "default" / "mrobs_gains_default.c"
    c.write_text(c.read_text().replace(".invalid_after_samples = 50u", ".invalid_after_samples = 51u"))
    r = run("--check", "-q", "--variant", "default", "--out", tmp_path)
    assert r.returncode == 1
    assert "mrobs_gains_default.c differs" in r.stderr


def _vehicle(tmp_path, old, new):
    text = DEFAULT_VEHICLE.read_text()
    assert old in text
    p = tmp_path / "vehicle.toml"
    p.write_text(text.replace(old, new))
    return p


def _fit(tmp_path, mutate):
    doc = json.loads(FIXTURE_FIT.read_text())
    mutate(doc["bouc_wen"]["params"])
    p = tmp_path / "fit.json"
    p.write_text(json.dumps(doc))
    return p


def _bad(run, tmp_path, vehicle=DEFAULT_VEHICLE, fit=FIXTURE_FIT):
    out = tmp_path / "out"
    r = run("--vehicle", vehicle, "--fit", fit, "--variant", "default", "--no-accuracy-check", "--out", out)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert not list(out.glob("*/*.c")), "a table was written despite the error"
    return lines[0]


def test_observer_model_must_name_a_bouc_wen_block(tmp_path, run):
    doc = json.loads(FIXTURE_FIT.read_text())
    for bad, needle in (("spencer", "field 'observer_model' must name a Bouc-Wen block"),
                        ("bouc_wen_nonexistent", "missing object 'bouc_wen_nonexistent'")):
        doc["observer_model"] = bad
        p = tmp_path / f"fit_{bad}.json"
        p.write_text(json.dumps(doc))
        msg = _bad(run, tmp_path, fit=p)
        assert needle in msg and str(p) in msg, msg


def test_missing_vehicle_field(tmp_path, run):
    msg = _bad(run, tmp_path, vehicle=_vehicle(tmp_path, "m_u_kg = 45.0", "# m_u_kg removed"))
    assert "missing field 'm_u_kg'" in msg and "vehicle.toml" in msg


def test_non_positive_mass(tmp_path, run):
    msg = _bad(run, tmp_path, vehicle=_vehicle(tmp_path, "m_s_kg = 400.0", "m_s_kg = 0.0"))
    assert "'m_s_kg' must be > 0" in msg


def test_nan_in_vehicle(tmp_path, run):
    msg = _bad(run, tmp_path, vehicle=_vehicle(tmp_path, "k_t_N_per_m = 250000.0", "k_t_N_per_m = nan"))
    assert "'k_t_N_per_m' is not finite" in msg


def test_sprung_fill_shorter_than_invalid_after(tmp_path, run):
    # gain_table.h outage limits: the sprung-only limit may not be below the hard one (the core
    # would refuse the table; synth must say which field first)
    msg = _bad(run, tmp_path, vehicle=_vehicle(tmp_path, "sprung_fill_max_samples = 175",
                                               "sprung_fill_max_samples = 49"))
    assert "'sprung_fill_max_samples' must be an integer invalid_after_samples (50)" in msg and "vehicle.toml" in msg


def test_missing_fit_field(tmp_path, run):
    msg = _bad(run, tmp_path, fit=_fit(tmp_path, lambda p: p.pop("alpha_b_N_per_mA")))
    assert "missing field 'alpha_b_N_per_mA'" in msg and "bouc_wen.params" in msg


def test_nan_in_fit(tmp_path, run):
    msg = _bad(run, tmp_path, fit=_fit(tmp_path, lambda p: p.update(c0a_Ns_per_m=float("nan"))))
    assert "'c0a_Ns_per_m' is not finite" in msg


def test_unbounded_bouc_wen_in_fit(tmp_path, run):
    msg = _bad(run, tmp_path, fit=_fit(tmp_path, lambda p: p.update(beta_per_m_n=2.0 * p["gamma_per_m_n"])))
    assert "gamma_per_m_n" in msg and "beta_per_m_n" in msg


def test_infeasible_lmi_names_the_vertex(tmp_path, run):
    # the first stiff fit of shared/data (z_max 0.2 mm, beta/gamma -0.996): even the exact implicit
    # z step of the default profile leaves a Jacobian polytope no single gain can certify
    def stiff(p):
        p.update(alpha_a_N_per_m=572257.7, alpha_b_N_per_mA=4373881.5, beta_per_m_n=-9612832574.0,
                 gamma_per_m_n=9648059545.0, c0a_Ns_per_m=1452.85, c0b_Ns_per_mA=8405.54)
    msg = _bad(run, tmp_path, fit=_fit(tmp_path, stiff))
    assert "LMI infeasible" in msg and ("Jacobian vert" in msg or "Jacobian polytope" in msg), msg
    assert "variant 'default'" in msg and "rho" in msg

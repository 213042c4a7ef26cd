"""mrobs-sim command line: output format, scenarios, schedules, bad input, speed."""
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import reference_model as rm

HEADER = ("t_s,accel_sprung_mps2,accel_unsprung_mps2,current_cmd_A,v_rel_true_mps,x_rel_true_m,z_bw_true,"
          "current_true_A,road_m,accel_sprung_true_mps2,accel_unsprung_true_mps2")
FIXTURES = rm.ROOT / "host_sim" / "fixtures"


@pytest.mark.parametrize("name", ["paper-2hz-low", "paper-2hz-high", "paper-3hz-low", "paper-3hz-high",
                                  "paper-4hz-low", "paper-4hz-high"])
def test_paper_scenarios(tmp_path, name):
    out = tmp_path / "o.csv"
    rm.run_sim(name, "--out", str(out), "--quiet")
    lines = out.read_text().splitlines()
    assert lines[0] == HEADER
    assert len(lines) == 1 + 30000
    d = rm.read_csv(out)
    np.testing.assert_allclose(d["t_s"], np.arange(30000) * 1e-3, atol=1e-9)
    f, amp = {"2hz": (2, 14.8e-3), "3hz": (3, 10e-3), "4hz": (4, 8.2e-3)}[name.split("-")[1]]
    np.testing.assert_allclose(d["road_m"], amp * np.sin(2 * np.pi * f * d["t_s"]), atol=1e-11)
    i_hi = 0.5 if name.endswith("low") else 1.0
    cmd = d["current_cmd_A"]
    assert np.all(cmd[:15000] == 0.0) and np.all(cmd[15000:] == i_hi)
    # driver (5): first-order lag with eta = 100 /s after the step
    t = d["t_s"][15000:] - 15.0
    np.testing.assert_allclose(d["current_true_A"][15000:], i_hi * (1 - np.exp(-100.0 * t)), atol=1e-7)
    # paper, before the step: relative velocity "around 0.3 m/s" (2 Hz), "around 0.2 m/s" (3 Hz)
    assert 0.15 < np.abs(d["v_rel_true_mps"][5000:15000]).max() < 0.45


def test_fixtures_equal_builtin_defaults():
    base = rm.dump_params()
    fx = rm.dump_params("--design", str(FIXTURES / "reference_design.json"),
                        "--spencer-fit", str(FIXTURES / "reference_damper_fit.json"))
    assert base == fx


def test_spencer_fit_in_volts_is_read_per_ampere(tmp_path):
    """tools/fit names the NEES prototype's current terms per volt (_mV); they are read as per A."""
    d = json.loads((FIXTURES / "reference_damper_fit.json").read_text())
    sp = d["spencer"]["params"]
    for k in ("c0b_Ns_per_mA", "c1b_Ns_per_mA", "alpha_b_N_per_mA"):
        sp[k[:-1] + "V"] = sp.pop(k) * 1.01
    sp["f0_N"] = 2.0  # extra keys of the fit report are ignored
    f = tmp_path / "fit.json"
    f.write_text(json.dumps(d))
    p = rm.dump_params("--spencer-fit", str(f))
    assert p["spencer.c0b_Ns_per_mA"] == 350 * 1.01 and p["spencer.alpha_b_N_per_mA"] == 69500 * 1.01


def test_params_roundtrip(tmp_path):
    kv = tmp_path / "all.params"
    kv.write_text(rm.run_sim("--dump-params", "--plant", "spencer", "--mass-scale", "1.3").stdout)
    again = rm.run_sim("--dump-params", "--params", str(kv)).stdout
    assert again == kv.read_text()


def test_schedules(tmp_path):
    d, _ = rm.sim_csv(tmp_path, "paper-2hz-low", "--current", "pwm:0.1:0.3:0.2:1.2", "--duration", "2")
    k = np.arange(d["t_s"].size)
    want = np.where((k % 100) < 30, 1.2, 0.2)
    np.testing.assert_array_equal(d["current_cmd_A"], want)
    d, _ = rm.sim_csv(tmp_path, "paper-2hz-low", "--current", "step:0.5:0.1:0.7", "--duration", "1")
    assert np.all(d["current_cmd_A"][:500] == 0.1) and np.all(d["current_cmd_A"][500:] == 0.7)
    d, _ = rm.sim_csv(tmp_path, "paper-2hz-low", "--current", "skyhook:3000:1.5", "--duration", "10")
    c = d["current_cmd_A"]
    assert c.min() == 0.0 and c.max() <= 1.5 and 0.05 < np.mean(c > 0) < 0.95  # it switches


def test_skyhook_in_the_loop_isolates_the_body(tmp_path):
    """Skyhook (true velocities) must lower the body acceleration around the body resonance
    (0.5-2.5 Hz) below both passive extremes on the same broadband road (iso-C-20, seed 1)."""
    from scipy.signal import welch

    def band_rms(current):
        d, _ = rm.sim_csv(tmp_path, "iso-C-20", "--duration", "60", "--noise-mps2", "0", "--current", current)
        f, P = welch(d["accel_sprung_true_mps2"][5000:], fs=1000.0, nperseg=8192)
        sel = (f > 0.5) & (f < 2.5)
        return float(np.sqrt(np.sum(P[sel]) * (f[1] - f[0])))

    soft, hard, sky = band_rms("const:0"), band_rms("const:1.5"), band_rms("skyhook:6000:1.5")
    print(f"body accel 0.5-2.5 Hz RMS: soft {soft:.3f}, hard {hard:.3f}, skyhook {sky:.3f} m/s^2")
    assert sky < 0.85 * soft and sky < 0.7 * hard


def test_event_roads(tmp_path):
    for name, lo, hi in [("bump", 0.0, 0.05), ("pothole", -0.05, 0.0), ("step", 0.0, 0.03)]:
        d, err = rm.sim_csv(tmp_path, name)
        assert d["road_m"].min() == pytest.approx(lo, abs=1e-9) and d["road_m"].max() == pytest.approx(hi, abs=1e-9)
        assert np.all(d["road_m"][:1000] == 0.0)  # reached at t = 1 s
        assert np.all(np.isfinite(d["accel_unsprung_true_mps2"]))
    d, _ = rm.sim_csv(tmp_path, "pothole", "--speed-mps", "20", "--plant", "spencer")
    assert np.abs(d["accel_unsprung_true_mps2"]).max() > 10 * 9.81  # a hard hit


def test_tyre_lift_off(tmp_path):
    """The tyre pushes, never pulls: the dynamic tyre force, recovered from the two true
    accelerations as Ft = -(m_s a_s + m_u a_u), stays <= the static load (m_s + m_u) g with
    lift-off on, and reaches it in the pothole (wheel airborne); with lift-off off it does not."""
    load = (400 + 45) * 9.80665
    d, _ = rm.sim_csv(tmp_path, "pothole", "--noise-mps2", "0", "--summary-json", str(tmp_path / "s.json"))
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["status"] == "ok" and summary["samples"] == 4000 and summary["wheel_airborne_samples"] > 8
    ft = -(400 * d["accel_sprung_true_mps2"] + 45 * d["accel_unsprung_true_mps2"])
    assert ft.max() <= load * (1 + 1e-7) and np.mean(ft > load * (1 - 1e-6)) > 0.002
    kv = tmp_path / "nl.params"
    kv.write_text("vehicle.tyre_lift_off = 0\n")
    d2, _ = rm.sim_csv(tmp_path, "pothole", "--noise-mps2", "0", "--params", str(kv))
    ft2 = -(400 * d2["accel_sprung_true_mps2"] + 45 * d2["accel_unsprung_true_mps2"])
    assert ft2.max() > 1.5 * load
    # paper sine tests never lift the wheel: both models give identical traces there
    a, _ = rm.sim_csv(tmp_path, "paper-2hz-high", "--duration", "3")
    b, _ = rm.sim_csv(tmp_path, "paper-2hz-high", "--duration", "3", "--params", str(kv))
    assert np.array_equal(a["v_rel_true_mps"], b["v_rel_true_mps"])


@pytest.mark.parametrize("plant", ["bouc-wen", "spencer"])
def test_sampling_floor_is_the_trapezoid_of_the_true_accelerations(tmp_path, plant):
    """The summary's sampling floor, recomputed independently from the CSV's true columns: the
    trapezoid of accel_sprung_true - accel_unsprung_true at the 1 kHz samples, started at the true
    v, against v_rel_true (9 significant digits in the CSV: the sums agree to ~1e-9 m/s). A pothole
    (edges of 10 mm at 15 m/s: 0.7 ms, shorter than the sample period) leaves an offset that the
    samples cannot see (measured -36.5 / -36.7 mm/s); the paper sine roads stay well below the
    error of any estimator (0.15-0.23 mm/s at most, from the start-up transient). The largest
    change within 0.1 s is recomputed the same way."""
    for scenario, lo, hi in (("pothole", 20e-3, 1.0), ("paper-4hz-high", 0.0, 0.5e-3)):
        js = tmp_path / f"{scenario}.json"
        d, err = rm.sim_csv(tmp_path, scenario, "--plant", plant, "--summary-json", str(js))  # noisy sensors:
        # the floor is of the true accelerations, so the measured columns must not enter it
        s = json.loads(js.read_text())
        arel = d["accel_sprung_true_mps2"] - d["accel_unsprung_true_mps2"]
        v = d["v_rel_true_mps"]
        vt = v[0] + np.concatenate(([0.0], np.cumsum(0.5e-3 * (arel[1:] + arel[:-1]))))
        drift = vt - v
        k = int(np.argmax(np.abs(drift)))
        assert s["sampling_drift_max_mps"] == pytest.approx(abs(drift[k]), rel=1e-6, abs=1e-8), scenario
        assert s["sampling_drift_max_t_s"] == pytest.approx(d["t_s"][k], abs=1e-9), scenario
        assert s["sampling_drift_end_mps"] == pytest.approx(drift[-1], rel=1e-6, abs=1e-8), scenario
        jump = np.abs(drift[100:] - drift[:-100])   # 0.1 s windows
        assert s["sampling_drift_jump_100ms_mps"] == pytest.approx(jump.max(), rel=1e-6, abs=1e-8), scenario
        assert s["sampling_drift_jump_100ms_t_s"] == pytest.approx(d["t_s"][100 + int(np.argmax(jump))], abs=1e-9)
        assert lo <= abs(s["sampling_drift_end_mps"]) <= s["sampling_drift_max_mps"] <= max(hi, lo), (scenario, s)
        assert "sampling floor: trapezoid of the true accelerations off by" in err


def test_average_over_sample_is_the_interval_mean(tmp_path):
    """sensor.*.average_over_sample = 1: sample k is the acceleration's mean over [t_{k-1}, t_k].
    The difference of the two channels is then exactly (v_k - v_{k-1})/Ts of the true relative
    velocity (the CSV's 10 digits: ~1e-5 m/s^2 on 265 m/s^2 peaks), which point samples of the
    pothole miss by tens of m/s^2; sample 0 is the value at t_0; same noise stream, so with noise
    the difference to the noise-free run is the noise of the default run. A filter and the mean
    together, or a value other than 0/1, is refused with the key named."""
    kv = tmp_path / "avg.params"
    kv.write_text("sensor.sprung.average_over_sample = 1\nsensor.unsprung.average_over_sample = 1\n")
    d, _ = rm.sim_csv(tmp_path, "pothole", "--noise-mps2", "0", "--params", str(kv))
    arel = d["accel_sprung_mps2"] - d["accel_unsprung_mps2"]
    v = d["v_rel_true_mps"]
    np.testing.assert_allclose(arel[1:], np.diff(v) / 1e-3, rtol=0, atol=1e-4)
    assert arel[0] == pytest.approx(d["accel_sprung_true_mps2"][0] - d["accel_unsprung_true_mps2"][0], abs=1e-9)
    p, _ = rm.sim_csv(tmp_path, "pothole", "--noise-mps2", "0")
    parel = p["accel_sprung_mps2"] - p["accel_unsprung_mps2"]
    assert np.max(np.abs(parel[1:] - np.diff(v) / 1e-3)) > 10.0     # point samples: the impact missed
    n1, _ = rm.sim_csv(tmp_path, "pothole", "--params", str(kv))
    n0, _ = rm.sim_csv(tmp_path, "pothole")
    np.testing.assert_allclose(n1["accel_sprung_mps2"] - d["accel_sprung_mps2"],
                               n0["accel_sprung_mps2"] - p["accel_sprung_mps2"], atol=1e-6)
    for text, key in (("sensor.unsprung.average_over_sample = 1\nsensor.unsprung.bandwidth_Hz = 300\n",
                       "sensor.unsprung.average_over_sample"),
                      ("sensor.sprung.average_over_sample = 0.5\n", "sensor.sprung.average_over_sample")):
        bad = tmp_path / "bad.params"
        bad.write_text(text)
        r = rm.run_sim("pothole", "--params", str(bad), "--out", str(tmp_path / "x.csv"), check=False)
        assert r.returncode == 2 and key in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_generic_sine(tmp_path):
    d, _ = rm.sim_csv(tmp_path, "sine-1.2hz-20mm")
    assert d["t_s"].size == 10000 and np.all(d["current_cmd_A"] == 0.5)
    np.testing.assert_allclose(d["road_m"], 0.02 * np.sin(2 * np.pi * 1.2 * d["t_s"]), atol=1e-11)


def test_csv_road(tmp_path):
    prof = tmp_path / "prof.csv"
    x = np.linspace(0, 40, 401)
    z = 0.01 * np.sin(2 * np.pi * x / 5.0)
    prof.write_text("x_m,road_m\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(x, z)))
    d, _ = rm.sim_csv(tmp_path, "csv", "--road-csv", str(prof), "--speed-mps", "10")
    assert d["t_s"].size == 4000  # whole profile: 40 m at 10 m/s
    np.testing.assert_allclose(d["road_m"], np.interp(d["t_s"] * 10, x, z), atol=1e-11)


BAD = [
    (["nope"], "unknown scenario 'nope'"),
    (["paper-2hz-low", "--duration", "abc"], "--duration: 'abc'"),
    (["paper-2hz-low", "--duration", "-1"], "--duration"),
    (["paper-2hz-low", "--duration", "nan"], "--duration"),
    (["paper-2hz-low", "--plant", "foo"], "--plant: 'foo'"),
    (["paper-2hz-low", "--seed", "-3"], "--seed"),
    (["paper-2hz-low", "--mass-scale", "0"], "--mass-scale"),
    (["paper-2hz-low", "--noise-mps2", "nan"], "--noise-mps2"),
    (["paper-2hz-low", "--current", "step:1:0"], "--current 'step:1:0'"),
    (["paper-2hz-low", "--current", "step:a:0:1"], "field 2 'a'"),
    (["paper-2hz-low", "--current", "const:9"], "driver.i_max_A"),
    (["paper-2hz-low", "--speed-mps", "10"], "has no vehicle speed"),
    (["iso-Q-15"], "iso-<class A..H>"),
    (["iso-B-0"], "iso-<class A..H>"),
    (["sine-0hz-5mm"], "want sine-<f Hz"),
    (["sine-2hz-5"], "want sine-<f Hz"),
    (["csv"], "--road-csv"),
    (["paper-2hz-low", "extra"], "unexpected argument 'extra'"),
    (["paper-2hz-low", "--frobnicate"], "--frobnicate"),
    (["paper-2hz-low", "--design", "/nonexistent/design.json"], "cannot open"),
]


@pytest.mark.parametrize("args,want", BAD)
def test_bad_arguments(args, want):
    r = rm.run_sim(*args, check=False)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and want in lines[0], r.stderr


BAD_FILES = [
    ("params", "vehicle.m_s_kg = nan\n", "bad.params:1: vehicle.m_s_kg: 'nan'"),
    ("params", "# ok\nvehicle.m_sx_kg = 1\n", "bad.params:2: unknown key 'vehicle.m_sx_kg'"),
    ("params", "damper.A = 1\ndamper.A = 2\n", "bad.params:2: key 'damper.A' repeated"),
    ("params", "damper.A 150\n", "bad.params:1: want 'key = value'"),
    ("params", "damper.n = 0.5\n", "damper.n"),
    ("params", "damper.model = magic\n", "bad.params:1: damper.model"),
    ("params", "vehicle.m_u_kg = -45\n", "vehicle.m_u_kg"),
    ("params", "vehicle.tyre_lift_off = 2\n", "bad.params:1: vehicle.tyre_lift_off: want 0 or 1"),
    ("params", "integrator.max_substeps = 2.5\n", "bad.params:1: integrator.max_substeps"),
    ("design", '{"damper": {"A": NaN}, "vehicle": {}}', "bad.design:1: invalid JSON"),
    ("design", '{"damper": {}}', "missing"),
    ("design", "[1, 2]", "not a JSON object"),
    ("spencer-fit", '{"spencer": {"params": {"c0a_Ns_per_m": 1}}}', "missing key spencer.params.c0b_Ns_per_mA"),
    ("spencer-fit", '{"spencer": {}}', "spencer.params: missing"),
]


@pytest.mark.parametrize("kind,text,want", BAD_FILES)
def test_bad_files(tmp_path, kind, text, want):
    ext = {"params": "params", "design": "design", "spencer-fit": "design"}[kind]
    f = tmp_path / f"bad.{ext}"
    f.write_text(text)
    r = rm.run_sim("paper-2hz-low", f"--{kind}", str(f), check=False)
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and want in lines[0], r.stderr


def test_design_missing_key_named(tmp_path):
    d = json.loads((FIXTURES / "reference_design.json").read_text())
    del d["vehicle"]["k_t_N_per_m"]
    f = tmp_path / "design.json"
    f.write_text(json.dumps(d))
    r = rm.run_sim("paper-2hz-low", "--design", str(f), check=False)
    assert r.returncode != 0 and "missing key vehicle.k_t_N_per_m" in r.stderr


def test_bad_road_csv(tmp_path):
    f = tmp_path / "r.csv"
    f.write_text("t_s,road_m\n0,0\n1,0.01\n0.5,0\n")
    r = rm.run_sim("csv", "--road-csv", str(f), check=False)
    assert r.returncode != 0 and "r.csv:4: abscissa 0.5 not increasing" in r.stderr
    f.write_text("time,z\n0,0\n")
    r = rm.run_sim("csv", "--road-csv", str(f), check=False)
    assert r.returncode != 0 and "r.csv:1: header" in r.stderr
    f.write_text("t_s,road_m\n0,0\n1,0.01\n")
    r = rm.run_sim("csv", "--road-csv", str(f), "--duration", "5", check=False)
    assert r.returncode != 0 and "profile ends at t = 1.000 s" in r.stderr


def test_integrator_failure_is_reported(tmp_path):
    kv = tmp_path / "f.params"
    kv.write_text("integrator.max_substeps = 1\n")
    r = rm.run_sim("paper-2hz-low", "--plant", "spencer", "--params", str(kv), "--out", str(tmp_path / "o.csv"),
                   "--quiet", check=False)
    assert r.returncode == 1 and "integrator failed at t =" in r.stderr


@pytest.mark.parametrize("plant,need", [("bouc-wen", 100.0), ("spencer", 50.0)])
def test_batch_speed(tmp_path, plant, need):
    """Issue 5: batch >= 100x real time for the Bouc-Wen plant, CSV writing included. Measured as
    the child's CPU time (user + sys) so that a loaded CI machine does not decide the result;
    wall time is printed too. Spencer (stiff) is reported with a lower floor."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    r = rm.run_sim("paper-2hz-low", "--plant", plant, "--out", str(tmp_path / "o.csv"))
    wall = time.monotonic() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    print(f"{plant}: 30 s simulated in {cpu:.3f} s CPU ({30 / cpu:.0f}x), {wall:.3f} s wall ({30 / wall:.0f}x); "
          f"{r.stderr.strip()}")
    assert 30.0 / cpu >= need


def test_wrapper(tmp_path):
    py = sys.executable
    script = rm.ROOT / "tools" / "sim" / "mrobs_sim.py"
    env = dict(os.environ, MROBS_BUILD_DIR=str(rm.BUILD), MROBS_SOURCE_DIR=str(rm.ROOT))
    out = tmp_path / "w.csv"
    r = subprocess.run([py, str(script), "paper-4hz-low", "--duration", "1", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert out.read_text().splitlines()[0] == HEADER
    r = subprocess.run([py, str(script), "paper-4hz-low", "--gains", "no-such-gains"], capture_output=True, text=True,
                       env=env)
    assert r.returncode != 0 and "gains/no-such-gains/design.json" in r.stderr

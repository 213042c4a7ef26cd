"""Accelerometer model: meas = q(sat((1 + scale_error) a + bias + noise)), per channel.
Statistical bounds are 5 standard deviations of the estimator (N samples of white noise)."""
import numpy as np

import reference_model as rm

G = 9.80665


def test_noise_bias_statistics(tmp_path):
    kv = tmp_path / "s.params"
    kv.write_text("sensor.sprung.noise_rms_mps2 = 0.05\nsensor.sprung.bias_mps2 = 0.2\n"
                  "sensor.unsprung.noise_rms_mps2 = 0.3\nsensor.unsprung.bias_mps2 = -1.5\n")
    d, _ = rm.sim_csv(tmp_path, "flat", "--params", str(kv), "--duration", "200", "--seed", "11")
    assert np.all(d["accel_sprung_true_mps2"] == 0.0)  # flat road: the sensors see pure noise + bias
    N = d["t_s"].size
    xs = d["accel_sprung_mps2"]
    xu = d["accel_unsprung_mps2"]
    for x, sd, b in [(xs, 0.05, 0.2), (xu, 0.3, -1.5)]:
        m, s = x.mean(), x.std()
        assert abs(m - b) < 5 * sd / np.sqrt(N), (m, b)
        assert abs(s / sd - 1) < 5 * np.sqrt(1 / (2 * N)), (s, sd)
        e = (x - m) / s
        r1 = np.mean(e[1:] * e[:-1])           # white: lag-1 autocorrelation ~ N(0, 1/N)
        assert abs(r1) < 5 / np.sqrt(N), r1
        k = np.mean(e ** 4)                    # Gaussian: kurtosis 3 +- sqrt(24/N)
        assert abs(k - 3) < 5 * np.sqrt(24 / N), k
    es, eu = (xs - xs.mean()) / xs.std(), (xu - xu.mean()) / xu.std()
    assert abs(np.mean(es * eu)) < 5 / np.sqrt(N)  # independent channels


def test_noise_density_converts_to_rms(tmp_path):
    # 400 ug/sqrt(Hz), flat to Nyquist at 1 kHz: rms = density * sqrt(500 Hz)
    dens = 400e-6 * G
    kv = tmp_path / "d.params"
    kv.write_text(f"sensor.sprung.noise_density_mps2_per_rtHz = {dens!r}\n")
    p = rm.dump_params("--params", str(kv))
    assert abs(p["sensor.sprung.noise_rms_mps2"] - dens * np.sqrt(500.0)) < 1e-12


def test_scale_error_exact(tmp_path):
    kv = tmp_path / "k.params"
    kv.write_text("sensor.sprung.scale_error = 0.02\nsensor.unsprung.scale_error = -0.01\n")
    d, _ = rm.sim_csv(tmp_path, "paper-2hz-low", "--params", str(kv), "--noise-mps2", "0", "--duration", "3")
    # CSV carries 9 significant digits
    np.testing.assert_allclose(d["accel_sprung_mps2"], 1.02 * d["accel_sprung_true_mps2"], rtol=2e-8, atol=1e-12)
    np.testing.assert_allclose(d["accel_unsprung_mps2"], 0.99 * d["accel_unsprung_true_mps2"], rtol=2e-8,
                               atol=1e-12)


def test_saturation_and_quantisation(tmp_path):
    kv = tmp_path / "q.params"
    kv.write_text("sensor.sprung.range_mps2 = 2.0\nsensor.sprung.lsb_mps2 = 0.0\n"
                  "sensor.unsprung.range_mps2 = 300\nsensor.unsprung.lsb_mps2 = 0.0478\n")
    d, _ = rm.sim_csv(tmp_path, "paper-2hz-high", "--params", str(kv), "--noise-mps2", "0", "--duration", "20")
    a, m = d["accel_sprung_true_mps2"], d["accel_sprung_mps2"]
    assert np.abs(a).max() > 3.0  # the run does exceed the range
    clip = np.abs(a) >= 2.0
    assert np.all(np.abs(m[clip]) == 2.0) and np.all(np.sign(m[clip]) == np.sign(a[clip]))
    np.testing.assert_allclose(m[~clip], a[~clip], rtol=2e-8, atol=1e-12)
    lsb = 0.0478
    au, mu = d["accel_unsprung_true_mps2"], d["accel_unsprung_mps2"]
    codes = mu / lsb
    assert np.max(np.abs(codes - np.round(codes))) < 1e-6          # every output is a code
    assert np.max(np.abs(mu - au)) <= lsb / 2 * (1 + 1e-6)          # round to nearest
    assert np.unique(np.round(codes)).size > 100                    # and not stuck


def test_seed_determinism(tmp_path):
    a = tmp_path / "a"
    b = tmp_path / "b"
    a.mkdir(), b.mkdir()
    d1, _ = rm.sim_csv(a, "paper-3hz-low", "--duration", "2", "--seed", "5")
    d2, _ = rm.sim_csv(b, "paper-3hz-low", "--duration", "2", "--seed", "5")
    assert (a / "paper-3hz-low.csv").read_bytes() == (b / "paper-3hz-low.csv").read_bytes()
    d3, _ = rm.sim_csv(b, "paper-3hz-low", "--duration", "2", "--seed", "6")
    assert not np.array_equal(d1["accel_sprung_mps2"], d3["accel_sprung_mps2"])
    assert np.array_equal(d1["v_rel_true_mps"], d3["v_rel_true_mps"])  # the sine road has no noise


def test_sensor_bandwidth_is_first_order_lowpass(tmp_path):
    """bandwidth_Hz = f_c: the sensor sees a through 1 / (1 + j w / w_c). With the hysteresis off
    (alpha = 0) the plant is linear and a 4 Hz road gives pure sines, so the measured/true
    complex amplitude ratio must equal that transfer function (after both transients decay)."""
    kv = tmp_path / "bw.params"
    kv.write_text("damper.alpha_a_N_per_m = 0\ndamper.alpha_b_N_per_mA = 0\n"
                  "sensor.sprung.bandwidth_Hz = 10\nsensor.unsprung.bandwidth_Hz = 150\n")
    d, _ = rm.sim_csv(tmp_path, "paper-4hz-low", "--params", str(kv), "--noise-mps2", "0", "--duration", "22",
                      "--current", "const:0.5")
    t = d["t_s"]
    sel = t >= 20.0 - 1e-9
    w = 2 * np.pi * 4.0
    B = np.column_stack([np.cos(w * t[sel]), np.sin(w * t[sel])])

    def phasor(x):
        (a, b), *_ = np.linalg.lstsq(B, x[sel], rcond=None)
        return a - 1j * b

    for ch, fc in [("sprung", 10.0), ("unsprung", 150.0)]:
        ratio = phasor(d[f"accel_{ch}_mps2"]) / phasor(d[f"accel_{ch}_true_mps2"])
        want = 1.0 / (1.0 + 1j * 4.0 / fc)
        assert abs(ratio - want) < 1e-6, (ch, ratio, want)

"""The campaign's measurements (tools/faults/mrobs_faults.py), on synthetic records whose answers
are known independently: numpy's moving RMS, a brute-force recovery search, hand-built frames.
No CAN, no guest: runs in a second."""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

SOURCE = Path(os.environ.get("MROBS_SOURCE_DIR", Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(SOURCE / "tools" / "faults"))
import mrobs_faults as mf  # noqa: E402


def record(n: int, v_true, v_est, status=None, flags=None, rx=None, tick=None, rx_ts=None) -> dict:
    z = [0] * n
    return {"k": list(range(n)), "t_s": [k / 1000 for k in range(n)], "rx": rx or [1] * n,
            "status": status or [1] * n, "input_flags": flags or z, "sample_counter": z,
            "v_rel_true_mps": list(v_true), "v_rel_est_mps": list(v_est), "x_rel_est_m": [0.0] * n,
            "fault_flags": z, "rx_ts_ns": rx_ts or z, "tick_ns": tick or z,
            "accel_sprung_mps2": [0.0] * n, "accel_unsprung_mps2": [0.0] * n}


def test_moving_rms_matches_numpy():
    rng = np.random.default_rng(3)
    e = rng.normal(size=500)
    got = mf.moving_rms(list(e), 20)
    ref = np.sqrt(np.convolve(e * e, np.ones(20), "valid") / 20)
    assert all(math.isinf(x) for x in got[:19])
    np.testing.assert_allclose(got[19:], ref, rtol=1e-9, atol=1e-12)
    e2 = list(e)
    e2[100] = math.inf
    got2 = mf.moving_rms(e2, 20)
    assert all(math.isinf(got2[k]) for k in range(100, 120)) and not math.isinf(got2[120])


def test_recovery_against_brute_force():
    """Nominal error: a 2 Hz pattern; faulty: the same plus an exponential transient after the
    clear. Reference: the last sample whose 20 ms RMS exceeds 2 x max(RMS, 20 ms RMS nominal),
    searched with numpy."""
    n, kc = 6000, 3000
    t = np.arange(n) / 1000
    v = 0.3 * np.sin(2 * np.pi * 2 * t)
    e_nom = 3e-4 * np.sin(2 * np.pi * 4 * t + 0.3) + 1e-4
    nom = mf.Nominal(record(n, v, v + e_nom), False, 2.5)
    for tau in (0.01, 0.05, 0.2):
        bump = np.where(t >= kc / 1000, 3e-3 * np.exp(-(t - kc / 1000) / tau), 0.0)
        e = e_nom + bump
        got = mf.recovered_after(list(e), nom, kc, n)
        mr = np.full(n, np.inf)
        mr[19:] = np.sqrt(np.convolve(e * e, np.ones(20), "valid") / 20)
        mrn = np.full(n, np.inf)
        mrn[19:] = np.sqrt(np.convolve(e_nom * e_nom, np.ones(20), "valid") / 20)
        rms = np.sqrt(np.mean(e_nom[2500:] ** 2))
        band = 2 * np.maximum(rms, np.where(np.isinf(mrn), 0, mrn))
        bad = np.nonzero(mr[kc:] > band[kc:])[0]
        want = kc if len(bad) == 0 else kc + bad[-1] + 1
        assert got == want, (tau, got, want)
        assert want > kc            # the transient is large enough to count
    # an identical run recovers at once; a permanent offset never does
    assert mf.recovered_after(list(e_nom), nom, kc, n) == kc
    assert mf.recovered_after(list(e_nom + 2e-3), nom, kc, n) is None


def test_nan_outputs_counts_clipped_in_range_only():
    n = 10
    flags = [0] * n
    est = [0.1] * n
    flags[2] = mf.F_CLIPPED          # NaN mapped to 0 by the app: clipped, value in range
    est[2] = 0.0
    flags[5] = mf.F_CLIPPED          # a real overrange: clipped at the range end
    est[5] = 3.2767
    rec = record(n, [0.0] * n, est, flags=flags)
    assert mf.nan_outputs(rec) == 1


def test_realtime_error_uses_arrival_time():
    """An output that arrives 3 samples late is charged against the truth of its arrival sample."""
    n = 50
    tick = [1_000_000 * k for k in range(n)]
    v = [0.01 * k for k in range(n)]
    est = list(v)                          # the ECU estimates sample k exactly ...
    rx_ts = [tick[k] + 3 * 1_000_000 + 500_000 for k in range(n)]   # ... but it arrives 3.5 ms later
    err, e = mf.now_error(record(n, v, est, tick=tick, rx_ts=rx_ts), True)
    for j in range(3, n - 1):
        assert e[j] is not None and abs(err[j] - (v[j - 3] - v[j])) < 1e-12
    assert all(e[j] is None for j in range(3))
    herr = mf.held_error(record(n, v, est, tick=tick, rx_ts=rx_ts), e)
    assert all(math.isinf(x) for x in herr[:3]) and abs(herr[10] + 0.03) < 1e-12


def test_clusters():
    assert mf.clusters([0, 2, 2, 0, 0, 4, 0, 2], 2 | 4) == [(1, 3), (5, 6), (7, 8)]


def test_hold_bound_takes_the_ecus_own_gap_when_longer():
    """loss_burst_5ms_sprung on a synthetic run: host_sim marks 5 samples, the ECU reports 6 steps
    without the sample (the counter-jump rejection after the burst). The bound is the hold formula
    1.5 (e_max + j_max T^2 / 2 + 4 sigma T) evaluated here by hand with T = 6 ms; with no ECU figure
    (or a shorter one) T is the marked 5 ms."""
    case = next(c for c in mf.cases(2.0) if c["name"] == "loss_burst_5ms_sprung")
    n, k0 = 4000, int(round(case["t0"] * 1000))
    t = np.arange(n) / 1000
    v = 0.2 * np.sin(2 * np.pi * 2 * t)
    est = v + 2e-4 * np.sin(2 * np.pi * 4 * t)
    nom = mf.Nominal(record(n, v, est), False, 1.0)
    rec = record(n, v, est)
    rec["fault_flags"] = [2 if k0 <= k < k0 + 5 else 0 for k in range(n)]

    def by_hand(T_ms):
        T = T_ms / 1000
        return 1.5 * (nom.e_max + 0.5 * nom.j_max * T * T + 4 * nom.noise_sigma * T)

    for extra, T_ms in (({"ecu_gap_ms": 6.0}, 6), ({"ecu_gap_ms": 3.0}, 5), ({"ecu_gap_ms": None}, 5), (None, 5)):
        r = mf.evaluate(case, rec, nom, {}, extra)
        assert math.isclose(r["err_bound_mps"], by_hand(T_ms), rel_tol=1e-12), (extra, r["err_bound_mps"])
    assert by_hand(6) > by_hand(5)


def test_spread_over_boots():
    """--boots: a case passes only when it passed in every boot; the per-boot figures are kept in
    boot order and the distinct failure reasons listed once."""
    def boot(rec_a, pass_a, reason_a=""):
        return {"cases": [{"name": "a", "pass": pass_a, "reason": reason_a, "recovered_ms": rec_a,
                           "max_err_degraded_mps": 1e-3, "err_bound_mps": 4e-3},
                          {"name": "b", "pass": True, "reason": "", "recovered_ms": 0.0,
                           "max_err_degraded_mps": 2e-3, "err_bound_mps": 4e-3}]}
    sp = mf.spread([boot(17.0, True), boot(704.0, False, "recovered after 704 ms > 200 ms"),
                    boot(None, False, "not recovered by the end of the run"), boot(20.0, True)])
    a, b = sp
    assert (a["name"], a["boots"], a["passed"], a["pass"]) == ("a", 4, 2, False)
    assert a["recovered_ms"] == [17.0, 704.0, None, 20.0]
    assert a["reasons"] == ["not recovered by the end of the run", "recovered after 704 ms > 200 ms"]
    assert (b["passed"], b["pass"], b["reasons"]) == (4, True, [])


def test_outage_study_settle_time_against_brute_force():
    """tools/faults/outage_study.py settle_ms (--after-reinit): an error decaying as 10 mm/s e^(-t/50 ms)
    against a 1 mm/s band is back inside it where the trailing 20 ms RMS first stays below 1 mm/s,
    found here by brute force over the same samples; never inside -> inf."""
    import outage_study as os_  # tools/faults is on sys.path (above)
    ts, kc = 1e-3, 500
    t = np.arange(3000) * ts
    e = np.where(t >= kc * ts, 0.010 * np.exp(-(t - kc * ts) / 0.05), 0.0)
    band = np.full(len(e), 1e-3)
    got = os_.settle_ms(e, band, kc, ts)
    k1 = kc + 1000
    bad = [j for j in range(kc, k1) if math.sqrt(float(np.mean(e[j - 19:j + 1] ** 2))) > 1e-3]
    assert got == (bad[-1] + 1 - kc) * ts * 1e3 and 100.0 < got < 200.0
    assert math.isinf(os_.settle_ms(np.full(len(e), 0.01), band, kc, ts))
    assert os_.settle_ms(np.zeros(len(e)), band, kc, ts) == 0.0

"""ISO 8608 road profiles: the generated displacement PSD against the class line
Gd(n) = Gd(n0) (n / n0)^-2, n0 = 0.1 cycles/m, Gd(n0) = 16e-6 * 4^k m^3 (A = 0 ... H = 7).

Method (host_sim/src/road.c): Ornstein-Uhlenbeck filtered white noise in distance with a
high-pass corner n_c = 0.01 cycles/m, sampled exactly at V dt. Its PSD is the class line times
n^2 / (n^2 + n_c^2), i.e. within 1 % of it for n >= 0.1 cycles/m: the checked band is
0.1 - 2.83 cycles/m (ISO 8608's upper limit).

Estimate: Welch, Hann window, 8192-sample (8.192 s) segments, 50 % overlap, temporal PSD
converted with G(n) = V G(f), n = f / V. Averaged over octave bands. Tolerance per band:
3.5 standard deviations of the band mean: relative std of one Welch bin 1 / sqrt(K / 1.06) for K
50 %-overlapped Hann segments, and M bins of a band counting as M / 3 independent ones (the
window's leakage on this steep spectrum correlates neighbours; calibrated on seeds 1-8: observed
band std 0.055 / 0.031 / 0.025 for the three lowest octaves at 15 m/s, model 0.052 / 0.036 /
0.026), i.e. tol = 3.5 / sqrt((K / 1.06) (M / 3)).
"""
import numpy as np
import pytest
from scipy.signal import welch

import reference_model as rm

N0 = 0.1
NPERSEG = 8192


def psd(tmp_path, scenario, speed, duration, seed="1"):
    d, _ = rm.sim_csv(tmp_path, scenario, "--duration", str(duration), "--noise-mps2", "0", "--seed", seed)
    f, P = welch(d["road_m"], fs=1000.0, window="hann", nperseg=NPERSEG, noverlap=NPERSEG // 2,
                 detrend="constant")
    K = (d["road_m"].size - NPERSEG // 2) // (NPERSEG // 2)
    return f / speed, P * speed, K


@pytest.mark.parametrize("scenario,cls,speed,seed", [("iso-B-15", 1, 15.0, "1"), ("iso-E-25", 4, 25.0, "2")])
def test_psd_matches_class(tmp_path, scenario, cls, speed, seed):
    n, G, K = psd(tmp_path, scenario, speed, 400.0, seed)
    gd0 = 16e-6 * 4.0 ** cls
    n, G = n[1:], G[1:]  # drop the DC bin
    line = gd0 * (n / N0) ** -2
    edges = [0.1 * 2 ** k for k in range(5)] + [2.83]
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (n >= a) & (n < b)
        M = int(sel.sum())
        ratio = float(np.mean(G[sel]) / np.mean(line[sel]))
        tol = 3.5 / np.sqrt((K / 1.06) * (M / 3.0))
        print(f"{scenario}: {a:.2f}-{b:.2f} c/m, {M} bins: G/Gline = {ratio:.3f} (tol +-{tol:.3f})")
        assert abs(ratio - 1.0) < tol
    # log-log fit over the band: waviness 2 and the class's geometric-mean Gd(n0)
    sel = (n >= 0.1) & (n <= 2.83)
    slope, icpt = np.polyfit(np.log10(n[sel] / N0), np.log10(G[sel]), 1)
    # the mean of log10 of a chi-square(2K') estimate is biased low by ~0.2171 / K' decades: negligible
    print(f"{scenario}: fitted waviness {-slope:.3f}, Gd(n0) = {10 ** icpt / 1e-6:.1f}e-6 m^3 "
          f"(class {'ABCDEFGH'[cls]}: {gd0 / 1e-6:.0f}e-6, bounds {gd0 / 2e-6:.0f}-{gd0 * 2 / 1e-6:.0f}e-6)")
    assert abs(-slope - 2.0) < 0.1
    assert abs(10 ** icpt / gd0 - 1.0) < 0.1


def test_seed_changes_profile_not_statistics(tmp_path):
    d1, _ = rm.sim_csv(tmp_path, "iso-C-20", "--duration", "5", "--seed", "1")
    d2, _ = rm.sim_csv(tmp_path, "iso-C-20", "--duration", "5", "--seed", "2")
    d3, _ = rm.sim_csv(tmp_path, "iso-C-20", "--duration", "5", "--seed", "1")
    assert not np.allclose(d1["road_m"], d2["road_m"])
    assert np.array_equal(d1["road_m"], d3["road_m"])
    assert d1["road_m"][0] == 0.0  # car starts level on the road

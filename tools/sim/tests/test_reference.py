"""host_sim integrator vs scipy solve_ivp (Radau, rtol 1e-10), an independent Python
implementation of the same equations (reference_model.py). Bar (issue 5): RMS error of the
relative velocity <= 1e-4 of its RMS.

Cases: the paper's 2 Hz / 14.8 mm sine road with the current stepped 0 -> 1.0 A, for both damper
models (8 s with the step at 5 s instead of 30 s with the step at 15 s, to bound the Python
reference's run time: Radau at rtol 1e-10 costs ~1 s CPU per simulated second); a stiff
fitted-style Bouc-Wen set; a pothole with tyre lift-off."""
import numpy as np
import pytest

import reference_model as rm

pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # scipy num_jac

# Like the quick fit of shared/notes/damper-fit.md (gamma ~1.3e7 m^-2, beta ~0: z saturates
# almost at once): |d zdot / dz| up to ~3e4 /s.
STIFF_BW = ("damper.gamma_per_m_n = 1.3e7\ndamper.beta_per_m_n = 0\ndamper.A = 150\n"
            "damper.alpha_a_N_per_m = 60000\ndamper.alpha_b_N_per_mA = 200000\n")
CASES = {  # name: plant, params text, scenario, duration s, current step time s
    "bouc-wen": ("bouc-wen", None, "paper-2hz-high", 8.0, 5.0),
    "spencer": ("spencer", None, "paper-2hz-high", 8.0, 5.0),
    "bouc-wen-stiff-fit": ("bouc-wen", STIFF_BW, "paper-2hz-high", 4.0, 2.0),
    # 50 mm pothole at 15 m/s: sharp road ramps, the wheel leaves the road (lift-off kink)
    "bouc-wen-pothole": ("bouc-wen", None, "pothole", 2.5, 0.5),
}
ROADS = {"paper-2hz-high": rm.sine_road(2.0, 14.8e-3), "pothole": rm.pothole_road(0.05, 0.5, 0.01, 15.0, 1.0)}


class Run:
    def __init__(self, name, tmp):
        self.name = name
        self.plant, kv, self.scenario, self.duration, self.t_step = CASES[name]
        self.tmp = tmp
        self.opts = ["--plant", self.plant]
        if kv:
            (tmp / "p.params").write_text(kv)
            self.opts += ["--params", str(tmp / "p.params")]
        self.d, self.err = self.sim()
        p = rm.dump_params(*self.opts)
        self.X = rm.reference_step_run(p, ROADS[self.scenario], self.d["t_s"], self.t_step, 0.0, 1.0,
                                       rtol=1e-10, method="Radau")

    def sim(self, *more):
        return rm.sim_csv(self.tmp, self.scenario, *self.opts, "--noise-mps2", "0", "--duration",
                          str(self.duration), "--current", f"step:{self.t_step}:0:1.0", *more)


@pytest.fixture(scope="module", params=list(CASES))
def run(request, tmp_path_factory):
    return Run(request.param, tmp_path_factory.mktemp(request.param))


def rel_rms(e, ref):
    return float(np.sqrt(np.mean(e ** 2)) / np.sqrt(np.mean(ref ** 2)))


def test_relative_velocity_matches_radau(run):
    d, X = run.d, run.X
    v_ref = X[1] - X[3]
    r = rel_rms(d["v_rel_true_mps"] - v_ref, v_ref)
    print(f"{run.name}: RMS(v - v_radau)/RMS(v) = {r:.3g}, max |error| {np.abs(d['v_rel_true_mps'] - v_ref).max():.2g}"
          f" m/s; {run.err.strip()}")
    assert r <= 1e-4
    # the current step must really be in the run, or the check would miss the i-dependent terms
    i = d["current_true_A"]
    assert i[int(np.searchsorted(d["t_s"], run.t_step - 0.1))] < 1e-9 and abs(i[-1] - 1.0) < 1e-4


def test_other_states_match_radau(run):
    d, X = run.d, run.X
    x_ref = X[0] - X[2]
    assert rel_rms(d["x_rel_true_m"] - x_ref, x_ref) <= 1e-4
    assert rel_rms(d["z_bw_true"] - X[4], X[4]) <= 1e-4
    assert rel_rms(d["current_true_A"] - X[6], X[6]) <= 1e-6


def test_check_is_sensitive(run):
    """A 1 % sprung-mass error must fail the same bar by far: the metric tells models apart."""
    d2, _ = run.sim("--mass-scale", "1.01")
    v_ref = run.X[1] - run.X[3]
    assert rel_rms(d2["v_rel_true_mps"] - v_ref, v_ref) > 1e-3

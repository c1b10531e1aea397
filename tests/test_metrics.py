"""Metrics: σ_e and σ_c of Eq. 15 on analytic cases, settling times, estimate errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from heli3dof.analysis.events import settling_time
from heli3dof.analysis.run_metrics import metrics_dict
from heli3dof.controllers import AdaptiveController
from heli3dof.model.params import REGRESSOR_NAMES, HeliParams
from heli3dof.sim.metric_kernels import METRIC_NAMES, N_METRICS, tracking_metrics
from heli3dof.sim.result import RunInfo, SimResult

DT = 0.01


def make_result(e_eps, e_psi, e_theta, v1, v2, u2, saturated, plant=HeliParams(), extra=None):
    """A SimResult whose tracking errors and controller signals are the given arrays."""
    n = len(e_eps)
    t = np.arange(n) * DT
    ref = np.zeros((n, 6))
    ref[:, 0], ref[:, 1] = 0.3, -0.2  # references are subtracted, whatever they are
    theta_star = 0.1 + 0.05 * np.sin(t)
    x = np.zeros((n, 6))
    x[:, 0] = ref[:, 0] + e_eps
    x[:, 1] = ref[:, 1] + e_psi
    x[:, 2] = theta_star + e_theta
    u = np.column_stack([np.full(n, 5.0), u2])
    signals = {"v1": np.asarray(v1, float), "v2": np.asarray(v2, float)}
    signals |= {"theta_star": theta_star, "saturated": np.asarray(saturated, float)}
    signals |= extra or {}
    info = RunInfo(controller=AdaptiveController(), duration=t[-1], plant=plant)
    return SimResult(t, x, ref, u, signals, True, "completed", None, DT, info)


def constant_case(n=501):
    ones = np.ones(n)
    sat = np.zeros(n)
    sat[:100] = 1.0
    sat[-1] = 1.0  # the last sample is not held over an interval: it must not count
    return make_result(0.02 * ones, -0.03 * ones, 0.05 * ones, 4.0 * ones, -2.0 * ones,
                       3.0 * ones, sat)  # fmt: skip


def test_constant_errors_and_inputs_give_closed_form_sigmas():
    r = constant_case()
    m = r.metrics()
    span = 500 * DT  # (n − 1) dt
    assert m["sigma_e_eps"] == pytest.approx(0.02**2 * span, rel=1e-12)
    assert m["sigma_e_psi"] == pytest.approx(0.03**2 * span, rel=1e-12)
    assert m["sigma_e_theta"] == pytest.approx(0.05**2 * span, rel=1e-12)
    assert m["sigma_e"] == pytest.approx((0.02**2 + 0.03**2 + 0.05**2) * span, rel=1e-12)
    assert m["sigma_c_v1"] == pytest.approx(16.0 * span, rel=1e-12)
    assert m["sigma_c_v2"] == pytest.approx(4.0 * span, rel=1e-12)
    assert m["sigma_c_u2"] == pytest.approx(9.0 * span, rel=1e-12)  # from the applied u2
    assert m["sigma_c"] == pytest.approx(29.0 * span, rel=1e-12)
    for axis, c in (("eps", 0.02), ("psi", 0.03), ("theta", 0.05)):
        assert m[f"max_abs_e_{axis}"] == pytest.approx(c, rel=1e-12)
        assert m[f"rms_e_{axis}"] == pytest.approx(c, rel=1e-12)
    assert m["saturation_fraction"] == pytest.approx(100 / 500, rel=1e-15)


def test_sigma_e_is_the_trapezoid_integral_and_sigma_c_the_held_input_integral():
    n = 301
    t = np.arange(n) * DT
    span = t[-1]
    # e² = t is linear, so the trapezoid rule is exact: ∫ t dt = T²/2.
    e = np.sqrt(t)
    # v1_k = k held over [t_k, t_k+1): ∫ v1² dt = dt Σ_{k<n−1} k²; the last value is never held.
    v1 = np.arange(n, dtype=float)
    v1[-1] = 1e6
    r = make_result(e, -e, 2 * e, v1, np.zeros(n), np.zeros(n), np.zeros(n))
    m = r.metrics()
    assert m["sigma_e_eps"] == pytest.approx(span**2 / 2, rel=1e-12)
    assert m["sigma_e_psi"] == pytest.approx(span**2 / 2, rel=1e-12)
    assert m["sigma_e_theta"] == pytest.approx(4 * span**2 / 2, rel=1e-12)
    assert m["sigma_c_v1"] == pytest.approx(DT * np.sum(np.arange(n - 1.0) ** 2), rel=1e-12)
    assert m["rms_e_eps"] == pytest.approx(math.sqrt(span / 2), rel=1e-12)
    assert m["max_abs_e_theta"] == pytest.approx(2 * math.sqrt(span), rel=1e-12)


def test_e_theta_is_measured_against_theta_star():
    r = constant_case()
    np.testing.assert_allclose(r.errors[:, 2], 0.05, rtol=1e-12)
    np.testing.assert_allclose(r.errors[:, 0], 0.02, rtol=1e-12)


def test_fewer_than_two_samples_give_nan():
    out = np.zeros(N_METRICS)
    for n in (0, 1):
        tracking_metrics(DT, np.zeros((1, 6)), np.zeros((1, 2)), np.zeros((1, 4)), np.zeros(1),
                         np.zeros((1, 6)), n, out)  # fmt: skip
        assert np.all(np.isnan(out))


def test_metrics_dict_adds_the_totals():
    values = np.arange(N_METRICS, dtype=float)
    d = metrics_dict(values)
    assert list(d)[:N_METRICS] == list(METRIC_NAMES)
    assert d["sigma_e"] == 0 + 1 + 2 and d["sigma_c"] == 3 + 4 + 5


def test_relative_estimate_errors_use_the_last_estimate():
    n = 11
    # J_ε/L_a = 1.5, G/L_a = -4.4 (M_w L_w = M_h L_a + 4.4/9.81), J_ψ/L_a = 1.5, J_θ/L_h = 0.25
    plant = HeliParams(M_h=1.0, M_w=1.0 + 4.4 / 9.81, L_a=1.0, L_w=1.0, L_h=0.2, g=9.81,
                       J_eps=1.5, J_psi=1.5, J_theta=0.05)  # fmt: skip
    np.testing.assert_allclose(plant.regressor_params(), [1.5, -4.4, 1.5, 0.25], rtol=1e-14)
    finals = [1.2, -4.4, 3.0, 0.0]
    extra = {name: np.linspace(0.0, f, n) for name, f in zip(REGRESSOR_NAMES, finals, strict=True)}
    ones = np.ones(n)
    r = make_result(ones, ones, ones, ones, ones, ones, 0 * ones, plant=plant, extra=extra)
    m = r.metrics()
    assert m["P_eps_J_rel_error"] == pytest.approx(0.3 / 1.5, rel=1e-12)
    assert m["P_eps_G_rel_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["P_psi_rel_error"] == pytest.approx(1.0, rel=1e-12)
    assert m["P_theta_rel_error"] == pytest.approx(1.0, rel=1e-12)
    # A controller that records no estimates has no estimate errors.
    plain = make_result(ones, ones, ones, ones, ones, ones, 0 * ones)
    assert not any(k.endswith("_rel_error") for k in plain.metrics())


# ---------------------------------------------------------------- settling time

T = np.arange(1001) * DT  # 0 .. 10 s


def test_settling_time_of_an_exponential():
    # |e| = e^{−t} < 0.02 from t = ln 50 = 3.912 s: the first sample after that is 3.92 s.
    assert settling_time(T, np.exp(-T), events=()) == pytest.approx(3.92, abs=1e-9)
    assert settling_time(T, np.exp(-T), events=(), tol=0.1) == pytest.approx(2.31, abs=1e-9)


def test_settling_time_is_the_worst_over_the_event_intervals():
    # A second excitation of 0.5 at 5 s settles after ln 25 = 3.22 s; before it, 3.92 s wins.
    e = np.where(T < 5.0, np.exp(-T), 0.5 * np.exp(-(T - 5.0)))
    assert settling_time(T, e, events=(5.0,)) == pytest.approx(3.92, abs=1e-9)
    e = np.where(T < 5.0, 0.1 * np.exp(-T), 2.0 * np.exp(-(T - 5.0)))
    # after 5 s: 2 e^{−τ} < 0.02 from τ = ln 100 = 4.605 → first sample 4.61 s
    assert settling_time(T, e, events=(5.0, 20.0)) == pytest.approx(4.61, abs=1e-9)


def test_settling_time_edge_cases():
    assert settling_time(T, np.zeros_like(T), events=(2.0,)) == 0.0
    assert math.isinf(settling_time(T, np.ones_like(T), events=()))
    # Not settled before the next event counts as never settling in that interval.
    e = np.where(T < 5.0, 1.0, 0.0)
    assert math.isinf(settling_time(T, e, events=(5.0,)))
    assert settling_time(T, e, events=()) == pytest.approx(5.0, abs=1e-9)


def test_metrics_report_settling_times_after_events():
    n = 1001
    e = np.exp(-T)
    ones = np.ones(n)
    r = make_result(e, 0 * e, 0 * e, ones, ones, ones, 0 * ones)
    m = r.metrics(events=(5.0,))
    assert m["settling_eps"] == pytest.approx(3.92, abs=1e-9)
    assert m["settling_psi"] == 0.0 and m["settling_theta"] == 0.0

"""Adaptive controller (Eqs. 7–12), autopilot (Eqs. 5–6) and Theorem 1's Lyapunov function."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.signal
from cases import random_cases

from heli3dof import scenario as scenarios
from heli3dof.controllers import CONTROLLERS, AdaptiveController, make_controller
from heli3dof.controllers.autopilot import (
    AUTOPILOT,
    MEMORY,
    SATURATIONS,
    THETA_DERIVATIVES,
    clip,
    command_filter_matrices,
    pitch_command,
    thrust_and_pitch,
)
from heli3dof.errors import ConfigError
from heli3dof.model.params import HeliParams
from heli3dof.model.references import Reference
from heli3dof.sim import engine

P = HeliParams()
TRUE = tuple(P.regressor_params())
# Table 1 has J_ε = J_ψ and L_a = L_w, so P_ε,J = P_ψ: checks that must tell those apart use
# a plant with every parameter different.
ASYM = HeliParams(
    M_h=1.3, M_w=1.9, L_a=0.7, L_w=0.5, L_h=0.2, g=9.8, J_eps=1.1, J_psi=1.25, J_theta=0.05
)
DT = 0.01


def idx(name):
    return AdaptiveController.signal_names.index(name)


def by_hand(y, r, c: AdaptiveController, p: HeliParams):
    """Eqs. 7, 9, 10, 11 with the true parameters written out, θ* derivatives taken as zero."""
    eps, psi, theta, d_eps, d_psi, d_theta = y
    (eta_e, eta_p, eta_t), (k_e, k_p, k_t) = c.eta, c.K
    s_e = (d_eps - r[2]) + eta_e * (eps - r[0])
    s_p = (d_psi - r[3]) + eta_p * (psi - r[1])
    dd_eps_r = r[4] - eta_e * (d_eps - r[2])
    dd_psi_r = r[5] - eta_p * (d_psi - r[3])
    v1 = (p.J_eps * dd_eps_r - p.G * math.cos(eps)) / p.L_a - k_e * s_e  # (9a), (11a)
    v2 = p.J_psi * dd_psi_r / p.L_a - k_p * s_p  # (9b), (11b)
    theta_star = math.atan(v2 / (math.cos(eps) * v1))  # (6)
    u1 = math.copysign(math.sqrt(v1**2 + v2**2 / math.cos(eps) ** 2), v1)  # (5)
    s_t = d_theta + eta_t * (theta - theta_star)
    dd_theta_r = -eta_t * d_theta
    u2 = p.J_theta * dd_theta_r / p.L_h - k_t * s_t  # (9c), (11c)
    return dict(
        v1=v1, v2=v2, u1=u1, u2=u2, theta_star=theta_star, s_eps=s_e, s_psi=s_p, s_theta=s_t,
        regressor=np.array([dd_eps_r, -math.cos(eps), dd_psi_r, dd_theta_r]),
    )  # fmt: skip


# ---------------------------------------------------------------- autopilot (Eqs. 5–6)


def test_thrust_and_pitch_realise_the_virtual_inputs():
    rng = np.random.default_rng(3)
    for _ in range(500):
        v1 = rng.uniform(0.05, 30) * rng.choice([-1, 1])
        v2 = rng.uniform(-30, 30)
        eps = rng.uniform(-1.4, 1.4)
        u1, theta = thrust_and_pitch(v1, v2, eps)
        assert math.cos(theta) * u1 == pytest.approx(v1, rel=1e-12)  # (2a)
        assert math.cos(eps) * math.sin(theta) * u1 == pytest.approx(v2, rel=1e-12, abs=1e-12)
        assert u1**2 == pytest.approx(v1**2 + v2**2 / math.cos(eps) ** 2, rel=1e-12)  # (4)
        assert math.copysign(1, u1) == math.copysign(1, v1)  # S = sgn v1
        assert abs(theta) < 0.5 * math.pi


@pytest.mark.parametrize("v2, theta", [(3.0, 0.5 * math.pi), (-0.1, -0.5 * math.pi), (0.0, 0.0)])
def test_thrust_and_pitch_at_v1_zero(v2, theta):
    assert thrust_and_pitch(0.0, v2, 0.3) == (0.0, theta)


def test_clip():
    assert clip(25.0, 20.0) == (20.0, 1.0)
    assert clip(-25.0, 20.0) == (-20.0, 1.0)
    assert clip(20.0, 20.0) == (20.0, 0.0)
    assert clip(-3.5, 20.0) == (-3.5, 0.0)


def autopilot(method, w=50.0):
    """An AUTOPILOT block with θ* derivative ``method`` and filter bandwidth ``w``, limits off."""
    return AUTOPILOT.pack(
        limit=20.0, saturation=0, theta_derivative=method, dt=DT,
        filter=command_filter_matrices(w, DT), filter_bandwidth=w, pitch_limit=np.inf,
        pitch_rate_limit=np.inf,
    )  # fmt: skip


def test_pitch_command_difference_is_backward_differences():
    rng = np.random.default_rng(5)
    theta_star = rng.normal(size=12)
    mem = np.zeros(MEMORY.size)
    out = np.array([pitch_command(autopilot(0), th, mem) for th in theta_star])
    rate = np.concatenate([[0.0], np.diff(theta_star) / DT])
    accel = np.concatenate([[0.0], np.diff(rate) / DT])
    np.testing.assert_array_equal(out[:, 0], theta_star)
    np.testing.assert_allclose(out[:, 1], rate, rtol=1e-12)
    np.testing.assert_allclose(out[:, 2], accel, rtol=1e-12)
    assert out[0, 1] == 0.0 and out[0, 2] == 0.0


def test_pitch_command_zero_passes_theta_star_with_zero_derivatives():
    mem = np.zeros(MEMORY.size)
    for th in (0.3, -0.2, 1.0):
        assert pitch_command(autopilot(2), th, mem) == (th, 0.0, 0.0)


def test_command_filter_samples_the_continuous_step_response():
    # θ* = 0 at the first sample (the filter starts at rest there), then 1: the ZOH-exact
    # discretisation must reproduce the step response of ω²/(s+ω)² at the sample times.
    w, n = 20.0, 60
    cp, mem = autopilot(1, w), np.zeros(MEMORY.size)
    out = np.array([pitch_command(cp, 0.0 if k == 0 else 1.0, mem) for k in range(n)])
    t = np.arange(n - 1) * DT
    _, y = scipy.signal.step(([w * w], [1.0, 2 * w, w * w]), T=t)
    np.testing.assert_allclose(out[1:, 0], y, atol=1e-12)
    np.testing.assert_allclose(out[1:, 1], w * w * t * np.exp(-w * t), atol=1e-10)
    # θ̈_c is the filter's own ODE at the sample, the exact second derivative.
    np.testing.assert_allclose(out[1:, 2], w * w * (1 - w * t) * np.exp(-w * t), atol=1e-8)


def test_command_filter_settles_on_a_constant_with_zero_rate():
    cp, mem = autopilot(1), np.zeros(MEMORY.size)
    first = pitch_command(cp, 0.4, mem)
    assert first == (0.4, 0.0, 0.0)  # initialised at θ*: no start-up transient
    for _ in range(5):
        pos, vel, acc = pitch_command(cp, 0.4, mem)
        assert pos == pytest.approx(0.4, abs=1e-15) and abs(vel) < 1e-13 and abs(acc) < 1e-11
    for _ in range(200):  # a new constant: the filter converges to it, rate and accel to 0
        pos, vel, acc = pitch_command(cp, -0.1, mem)
    assert pos == pytest.approx(-0.1, abs=1e-12) and abs(vel) < 1e-9 and abs(acc) < 1e-7


# ---------------------------------------------------------------- control law (Eqs. 7–11)


def test_control_law_with_true_parameters_is_the_inverse_model_of_eq9():
    # With P̂ = P of Eq. 10, Υᵀ P̂ is the inverse dynamics of Eq. 9: v1 = (J_ε ε̈_r − G cos ε)/L_a
    # − K s_ε, v2 = J_ψ ψ̈_r / L_a − K s_ψ, u2 = J_θ θ̈_r / L_h − K s_θ.
    c = AdaptiveController(
        p_hat0=tuple(ASYM.regressor_params()), saturation="none", theta_derivative="zero",
        eta=(30.0, 10.0, 20.0), K=(20.0, 2.0, 4.0),
    )  # fmt: skip
    y, r = random_cases(200)
    for yi, ri in zip(y, r, strict=True):
        u, _, sig = c.step(0.0, yi, ri, c.init(DT))
        ref = by_hand(yi, ri, c, ASYM)
        for name in ("v1", "v2", "theta_star", "s_eps", "s_psi", "s_theta"):
            assert sig[idx(name)] == pytest.approx(ref[name], rel=1e-10, abs=1e-10), name
        assert u[0] == pytest.approx(ref["u1"], rel=1e-10)
        assert u[1] == pytest.approx(ref["u2"], rel=1e-10, abs=1e-10)
        assert sig[idx("saturated")] == 0.0
        names = ("P_eps_J", "P_eps_G", "P_psi", "P_theta")
        np.testing.assert_array_equal(sig[[idx(n) for n in names]], c.p_hat0)


def test_adaptation_law_one_forward_euler_step():
    # Eq. 12 by forward Euler: P̂_{k+1} = P̂_k − dt Γ Υ s; the signals carry P̂_k, the estimate
    # that produced this sample's control.
    rng = np.random.default_rng(11)
    c = AdaptiveController(
        p_hat0=tuple(rng.normal(size=4)), saturation="none", theta_derivative="zero",
        gamma=(0.5, 0.2, 0.3, 0.4),
    )  # fmt: skip
    y, r = random_cases(50, seed=12)
    s_index = [idx("s_eps"), idx("s_eps"), idx("s_psi"), idx("s_theta")]
    for yi, ri in zip(y, r, strict=True):
        state = c.init(DT)
        p0 = c.estimates(state).copy()
        _, new, sig = c.step(0.0, yi, ri, state)
        ref = by_hand(yi, ri, c, P)
        expected = p0 - DT * np.array(c.gamma) * ref["regressor"] * sig[s_index]
        np.testing.assert_allclose(c.estimates(new), expected, rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(sig[idx("P_eps_J") : idx("P_theta") + 1], p0)
        np.testing.assert_array_equal(c.estimates(state), p0)  # the input state is not mutated
        _, _, sig2 = c.step(DT, yi, ri, new)
        np.testing.assert_array_equal(sig2[idx("P_eps_J") : idx("P_theta") + 1], c.estimates(new))


def test_step_is_a_pure_function_of_its_state():
    c = AdaptiveController()
    y, r = random_cases(3, seed=2)
    state = c.init(DT)
    first = c.step(0.0, y[0], r[0], state)
    again = c.step(0.0, y[0], r[0], state)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[2], again[2])
    np.testing.assert_array_equal(first[1].memory, again[1].memory)


def test_difference_method_feeds_theta_star_derivatives_into_the_pitch_loop():
    c = AdaptiveController(saturation="none", theta_derivative="difference", p_hat0=TRUE)
    y, r = random_cases(3, seed=4)
    state = c.init(DT)
    stars = []
    for yi, ri in zip(y, r, strict=True):
        _, state, sig = c.step(0.0, yi, ri, state)
        stars.append(sig[idx("theta_star")])
        assert sig[idx("theta_cmd")] == sig[idx("theta_star")]
    rate1 = (stars[1] - stars[0]) / DT
    rate2 = (stars[2] - stars[1]) / DT
    assert sig[idx("dtheta_cmd")] == pytest.approx(rate2, rel=1e-12)
    assert sig[idx("ddtheta_cmd")] == pytest.approx((rate2 - rate1) / DT, rel=1e-12)
    eta_t = c.eta[2]
    s_t = (y[2, 5] - rate2) + eta_t * (y[2, 2] - stars[2])
    assert sig[idx("s_theta")] == pytest.approx(s_t, rel=1e-12)


def saturating_case():
    y = np.array([-0.5, 0.5, 0.0, 0.0, 0.0, 0.0])
    return y, np.zeros(6)


def test_saturation_virtual_clips_v1_v2_u2_and_flags_it():
    c = AdaptiveController()  # paper preset: clip v1, v2 and u2 at ±20
    y, r = saturating_case()
    u, _, sig = c.step(0.0, y, r, c.init(DT))
    # Unclipped: s_ε = 40 · (−0.5) = −20, v1 = −25 s_ε = 500; s_ψ = 12 · 0.5 = 6, v2 = −15.
    assert sig[idx("v1")] == 20.0 and sig[idx("v2")] == -15.0
    assert sig[idx("saturated")] == 1.0
    u1, theta_star = thrust_and_pitch(20.0, -15.0, -0.5)
    assert u[0] == u1 and sig[idx("theta_star")] == theta_star
    # u2 = −K_θ η_θ (θ − θ*) = 48 θ* ≈ −33.9 before clipping.
    assert 48.0 * theta_star < -20.0 and u[1] == -20.0


def test_saturation_inputs_clips_u1_and_u2_not_the_virtual_inputs():
    c = AdaptiveController(saturation="inputs")
    y, r = saturating_case()
    u, _, sig = c.step(0.0, y, r, c.init(DT))
    assert sig[idx("v1")] == pytest.approx(500.0) and sig[idx("v2")] == pytest.approx(-15.0)
    assert u[0] == 20.0 and sig[idx("saturated")] == 1.0
    assert abs(u[1]) <= 20.0


def test_saturation_none_never_clips():
    c = AdaptiveController(saturation="none")
    y, r = saturating_case()
    u, _, sig = c.step(0.0, y, r, c.init(DT))
    u1, theta_star = thrust_and_pitch(500.0, -15.0, -0.5)
    assert sig[idx("v1")] == pytest.approx(500.0) and u[0] == pytest.approx(u1, rel=1e-14)
    assert u[1] == pytest.approx(48.0 * theta_star, rel=1e-12)
    assert sig[idx("saturated")] == 0.0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(eta=(1.0, 2.0)), "eta needs 3"),
        (dict(K=(1.0, 0.0, 1.0)), r"K\[1\] must be > 0"),
        (dict(gamma=(1.0, 1.0, -1.0, 1.0)), r"gamma\[2\] must be > 0"),
        (dict(limit=0.0), "limit"),
        (dict(filter_bandwidth=math.nan), "filter_bandwidth"),
        (dict(p_hat0=(0.0, math.inf, 0.0, 0.0)), "p_hat0"),
        (dict(saturation="hard"), r"'hard'.*virtual"),
        (dict(theta_derivative="spline"), r"'spline'.*difference"),
    ],
)
def test_invalid_controller_configuration_is_config_error(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        AdaptiveController(**kwargs)


@pytest.mark.parametrize("bad", [5.0, "abc", "123"])
def test_gain_that_is_not_a_sequence_of_numbers_is_config_error(bad):
    with pytest.raises(ConfigError, match="K"):
        AdaptiveController(K=bad)


def test_registry():
    assert make_controller("adaptive", K=(1.0, 2.0, 3.0)) == AdaptiveController(K=(1, 2, 3))
    with pytest.raises(ConfigError, match=r"'no-such'.*adaptive"):
        make_controller("no-such")
    assert set(CONTROLLERS) == {
        "adaptive", "adaptive-robust", "pid", "smc", "smc-boundary", "lqr", "lqr-kalman",
        "adaptive-lab", "adaptive-lab-quanser", "backstepping", "nmpc", "rbf-adaptive",
    }  # fmt: skip
    assert make_controller("smc-boundary").switching == "boundary"
    assert SATURATIONS == ("virtual", "inputs", "none")
    assert THETA_DERIVATIVES == ("difference", "filter", "zero")


# ---------------------------------------------------------------- Theorem 1


def test_lyapunov_functions_follow_their_definitions():
    rng = np.random.default_rng(9)
    n = 7
    names = ("s_eps", "s_psi", "s_theta", "P_eps_J", "P_eps_G", "P_psi", "P_theta")
    signals = {k: rng.normal(size=n) for k in names}
    c = AdaptiveController(gamma=(0.1, 0.2, 0.3, 0.4))
    true = ASYM.regressor_params()
    out = c.lyapunov(signals, true)
    s = np.column_stack([signals[k] for k in names[:3]])
    p_tilde = np.column_stack([signals[k] for k in names[3:]]) - true
    estimate = 0.5 * (p_tilde**2 / np.array(c.gamma)).sum(1)
    np.testing.assert_allclose(out["V"], 0.5 * (s**2).sum(1) + estimate, rtol=1e-14)
    weights = np.array([1.1 / 0.7, 1.25 / 0.7, 0.05 / 0.2])  # J_ε/L_a, J_ψ/L_a, J_θ/L_h
    np.testing.assert_allclose(out["V_weighted"], 0.5 * (weights * s**2).sum(1) + estimate)


def roll_only_run(fs):
    """Theorem 1's assumptions held exactly but for sampling: ψ* = ψ = 0 and θ = 0 give v2 = 0,
    so θ* = θ = 0 for all time (exact decoupling, Eq. 3a is the plant); saturation is off."""
    c = AdaptiveController(saturation="none")  # P̂(0) = 0 as in the paper
    r = engine.simulate(P, c, Reference(), duration=2.0, fs=fs, x0=(-0.02, 0, 0, 0, 0, 0))
    assert r.success
    np.testing.assert_array_equal(r.x[:, [1, 2, 4, 5]], 0.0)
    np.testing.assert_array_equal(np.abs(r.signals["theta_star"]), 0.0)
    assert r.signals["saturated"].max() == 0.0
    s = r.signals["s_eps"]
    # ∫ V̇ dt over one sample with V̇ = −K s² (trapezoid on the recorded s).
    predicted = -r.dt * c.K[0] * 0.5 * (s[:-1] ** 2 + s[1:] ** 2)
    return r, predicted


def test_weighted_lyapunov_function_decreases_at_minus_k_s_squared():
    r, predicted = roll_only_run(1000.0)
    scale = np.abs(predicted).max()
    d_weighted = np.diff(r.lyapunov()["V_weighted"])
    # Measured: max ΔV_w = +0.22 % of the largest per-sample decrease (the forward-Euler
    # adaptation and the held v1 are O(dt) away from the theorem), and ΔV_w matches −K s² dt
    # within 2.3 % of that scale.
    assert d_weighted.max() <= 0.01 * scale
    assert np.abs(d_weighted - predicted).max() <= 0.05 * scale
    assert r.lyapunov()["V_weighted"][-1] < r.lyapunov()["V_weighted"][0]
    # The V printed in the paper (unweighted s²) does not satisfy V̇ = −Σ K s² for this plant:
    # with J_ε/L_a = 1.57 its rate is off by 28 % of the scale (measured).
    d_printed = np.diff(r.lyapunov()["V"])
    assert np.abs(d_printed - predicted).max() >= 0.15 * scale


def test_weighted_lyapunov_identity_converges_with_the_sample_rate():
    mismatch = {}
    for fs in (100.0, 1000.0):
        r, predicted = roll_only_run(fs)
        d_weighted = np.diff(r.lyapunov()["V_weighted"])
        mismatch[fs] = np.abs(d_weighted - predicted).max() / np.abs(predicted).max()
    # Measured 26 % at 100 Hz and 2.3 % at 1 kHz: the sampled loop tends to Theorem 1's.
    assert mismatch[1000.0] < mismatch[100.0] / 5


def test_weighted_lyapunov_function_is_monotone_in_a_coupled_run_at_high_rate():
    # Roll and yaw errors together, so θ must follow a moving θ*; at 1 kHz with the command
    # filter (exact θ̇_c, θ̈_c) V_w decreased at every sample (measured max ΔV_w = −2.9e-7).
    # Not asserted, measured: the same case at the paper's 100 Hz loses control within 0.2 s
    # (filter), 0.07 s (difference) and 0.84 s (zero) even with P̂(0) = P; at 1 kHz the
    # 'zero' method lets V_w grow from 0.57 to 15 and 'difference' has one +0.3 start-up jump.
    c = AdaptiveController(saturation="none", theta_derivative="filter", p_hat0=TRUE)
    r = engine.simulate(P, c, Reference(), duration=2.0, fs=1000.0, x0=(-0.02, 0.02, 0, 0, 0, 0))
    assert r.success
    v = r.lyapunov()["V_weighted"]
    assert np.all(np.diff(v) <= 1e-12)
    assert v[-1] < 0.01 * v[0]


def test_weighted_lyapunov_function_decreases_in_the_nominal_run_between_steps():
    # In the paper preset, V_w rises only (a) in the first 3 samples (backward differences of
    # θ* start from zero), (b) at reference steps: ω²/(s+ω)² makes ε̈*, ψ̈* jump, so v1, v2 and
    # therefore θ* jump and θ cannot equal θ* (Theorem 1 needs θ* twice differentiable), and
    # (c) while v1/v2/u2 saturate after the 8.5 s roll step (measured up to 8.66 s).
    # Everywhere else (about 91 % of the samples) it must decrease (measured max ΔV_w −1.6e-3).
    # The paper's unweighted V also rises outside these windows (at 8.80–8.84 s, measured).
    preset = scenarios.PRESETS["nominal"]
    r = preset.run()
    assert r.success
    t = r.t[:-1]
    exempt = t < 3 * r.dt - 1e-9
    for ts in preset.reference.step_times():
        exempt |= (t >= ts - r.dt - 1e-9) & (t <= ts + 0.25)
    d_weighted = np.diff(r.lyapunov()["V_weighted"])
    assert (~exempt).mean() > 0.85
    assert d_weighted[~exempt].max() < 0.0
    assert r.lyapunov()["V_weighted"][-1] < r.lyapunov()["V_weighted"][0]


@pytest.mark.parametrize(("w", "dt"), [(50.0, 0.01), (3.0, 0.01), (200.0, 0.001)])
def test_command_filter_closed_form_equals_matrix_exponential(w, dt):
    import scipy.linalg

    a = np.array([[0.0, 1.0, 0.0], [-w * w, -2.0 * w, w * w], [0.0, 0.0, 0.0]])
    m = scipy.linalg.expm(a * dt)
    expected = [m[0, 0], m[0, 1], m[1, 0], m[1, 1], m[0, 2], m[1, 2]]
    np.testing.assert_allclose(command_filter_matrices(w, dt), expected, rtol=1e-12, atol=1e-13)


# ---------------------------------------------------------------- robust options (issue 4)


def _one_step(controller, y, r):
    state = controller.init(DT)
    u, new, sig = controller.step(0.0, y, r, state)
    return u, new, dict(zip(controller.signal_names, sig, strict=True))


def test_robust_options_default_to_the_paper():
    c = AdaptiveController()
    assert c.min_v1 == -np.inf and c.leakage == 0.0 and not c.pause_when_saturated
    assert c.pitch_limit == np.inf and c.pitch_rate_limit == np.inf
    assert c.p_min == (-np.inf,) * 4 and c.p_max == (np.inf,) * 4
    assert c.feedforward_bandwidth == np.inf and c.feedforward_rate_limit == np.inf
    assert not c.normalized_gradient


def test_thrust_floor_keeps_v1_positive_and_pitch_continuous():
    # Roll far above its reference: the paper's law asks for negative thrust (v1 < 0).
    y, r = np.array([0.3, 0, 0, 0, 0, 0.0]), np.zeros(6)
    _, _, paper = _one_step(AdaptiveController(saturation="none"), y, r)
    assert paper["v1"] < 0
    _, _, floored = _one_step(AdaptiveController(saturation="none", min_v1=0.5), y, r)
    assert floored["v1"] == 0.5


def test_pitch_limit_bounds_theta_star_and_u1_realises_v1():
    y, r = np.zeros(6), np.array([0, 1.0, 0, 0, 0, 0.0])  # a large yaw error
    c = AdaptiveController(saturation="none", pitch_limit=0.3, p_hat0=(1.5, -4.4, 1.5, 0.26))
    (u1, _), _, sig = _one_step(c, y, r)
    assert sig["theta_star"] == pytest.approx(0.3)  # ψ below ψ*: pitch up to turn
    assert u1 * np.cos(0.3) == pytest.approx(sig["v1"], rel=1e-12)


def test_pitch_rate_limit_bounds_the_command_rate():
    c = AdaptiveController(theta_derivative="filter", pitch_rate_limit=0.5, filter_bandwidth=30.0)
    state = c.init(DT)
    rates = []
    for k in range(100):
        y, r = np.zeros(6), np.array([0, 1.0 if k else 0.0, 0, 0, 0, 0])
        _, state, sig = c.step(k * DT, y, r, state)
        rates.append(sig[c.signal_names.index("dtheta_cmd")])
    assert max(abs(v) for v in rates) <= 0.5 + 1e-12
    assert max(abs(v) for v in rates) == pytest.approx(0.5)  # the limit is reached


def test_projection_keeps_estimates_in_the_box():
    c = AdaptiveController(gamma=(1e3,) * 4, p_min=(0.1, -10, 0.1, 0.01), p_max=(5, 0, 5, 1))
    y, r = np.array([0.2, -0.3, 0.1, 1.0, -2.0, 3.0]), np.array([0, 0.5, 0, 0, 3.0, -2.0])
    _, new, _ = _one_step(c, y, r)
    p = c.estimates(new)
    assert np.all(p >= np.array(c.p_min)) and np.all(p <= np.array(c.p_max))
    assert np.any(p == np.array(c.p_min)) or np.any(p == np.array(c.p_max))


def test_pause_when_saturated_freezes_the_estimates():
    y, r = np.array([0.3, 0, 0, 0, 0, 0.0]), np.zeros(6)  # saturates v1
    _, new, sig = _one_step(AdaptiveController(pause_when_saturated=True), y, r)
    assert sig["saturated"] == 1.0
    np.testing.assert_array_equal(AdaptiveController.estimates(new), np.zeros(4))
    _, moved, _ = _one_step(AdaptiveController(), y, r)
    assert np.any(AdaptiveController.estimates(moved) != 0.0)


def test_leakage_decays_estimates_without_excitation():
    p0 = (1.0, -2.0, 0.5, 0.3)
    c = AdaptiveController(leakage=2.0, p_hat0=p0, gamma=(0.1, 0.2, 0.3, 0.4))
    # At rest on the reference with θ* = 0 every regressor·s product is zero but Υ_ε,2 s_ε.
    y = np.zeros(6)
    _, new, sig = _one_step(c, y, np.zeros(6))
    expected = np.array(p0) - DT * np.array(c.gamma) * 2.0 * np.array(p0)
    expected[1] -= DT * c.gamma[1] * (-1.0) * sig["s_eps"]
    np.testing.assert_allclose(c.estimates(new), expected, rtol=1e-12)


# A yaw acceleration demand ψ̈* on the reference, everything else at rest: Υ_ψ = ψ̈*, s_ψ = 0,
# so v2 is the feedforward alone. P̂ near the truth keeps v1 > 0.
P_NEAR = (1.5, -4.4, 1.5, 0.26)


def _v2_sequence(controller, dd_psi):
    state, out = controller.init(DT), []
    for k, a in enumerate(dd_psi):
        _, state, sig = controller.step(k * DT, np.zeros(6), np.array([0, 0, 0, 0, 0, a]), state)
        out.append(sig[idx("v2")])
    return out


def test_feedforward_rate_limit_ramps_a_jump_of_the_yaw_feedforward():
    c = AdaptiveController(saturation="none", p_hat0=P_NEAR, feedforward_rate_limit=10.0)
    v2 = _v2_sequence(c, [2.0, 2.0, 4.0, 4.0])
    # Starts at the raw ψ̈_r = 2 (v2 = 1.5 · 2 = 3 N), then the jump to 4 rad/s² moves by
    # 10 rad/s³ · 0.01 s a sample: v2 = 1.5 · 2.1, 1.5 · 2.2.
    assert v2 == pytest.approx([3.0, 3.0, 3.15, 3.3], rel=1e-12)
    assert _v2_sequence(AdaptiveController(saturation="none", p_hat0=P_NEAR), [2.0, 4.0]) == (
        pytest.approx([3.0, 6.0], rel=1e-12)
    )


def test_feedforward_low_pass_is_the_exact_first_order_step_response():
    w = 20.0
    c = AdaptiveController(saturation="none", p_hat0=P_NEAR, feedforward_bandwidth=w)
    v2 = _v2_sequence(c, [0.0, 4.0, 4.0, 4.0])
    a = math.exp(-w * DT)
    expected = [0.0, *(6.0 * (1.0 - a**n) for n in (1, 2, 3))]  # f_k = a f_{k-1} + (1 - a) 6
    assert v2 == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_normalized_gradient_divides_each_axis_by_one_plus_its_regressor_squared():
    c = AdaptiveController(
        p_hat0=TRUE, saturation="none", theta_derivative="zero", gamma=(0.5, 0.2, 0.3, 0.4),
        normalized_gradient=True,
    )  # fmt: skip
    y, r = np.array([0.1, -0.2, 0.05, 0.3, -0.4, 0.2]), np.array([0.0, 0.3, 0.1, 0.0, 1.0, -2.0])
    state = c.init(DT)
    _, new, sig = c.step(0.0, y, r, state)
    ref = by_hand(y, r, c, P)
    reg = ref["regressor"]
    s_axis = np.array([ref["s_eps"], ref["s_eps"], ref["s_psi"], ref["s_theta"]])
    norm = 1.0 + np.array([reg[0] ** 2 + reg[1] ** 2] * 2 + [reg[2] ** 2, reg[3] ** 2])
    expected = np.array(TRUE) - DT * np.array(c.gamma) * reg * s_axis / norm
    np.testing.assert_allclose(c.estimates(new), expected, rtol=1e-12, atol=1e-15)
    plain = dataclasses.replace(c, normalized_gradient=False)
    assert np.all(c.estimates(new) != plain.estimates(plain.step(0.0, y, r, plain.init(DT))[1]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(feedforward_bandwidth=0.0), "feedforward_bandwidth must be > 0"),
        (dict(feedforward_bandwidth="fast"), "feedforward_bandwidth must be a number"),
        (dict(feedforward_rate_limit=-1.0), "feedforward_rate_limit must be > 0"),
        (dict(feedforward_rate_limit=math.nan), "feedforward_rate_limit must be a finite"),
        (dict(normalized_gradient=1), "normalized_gradient must be true or false"),
    ],
)
def test_invalid_robust_option_is_config_error(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        AdaptiveController(**kwargs)

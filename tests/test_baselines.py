"""Baseline controllers: PID, adaptive SMC (sign and boundary layer), LQR; Quanser preset."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from cases import random_cases

from heli3dof.controllers import (
    CONTROLLERS,
    AdaptiveController,
    AdaptiveLabController,
    LQRController,
    PIDController,
    SMCController,
    lqr,
    make_controller,
)
from heli3dof.controllers.autopilot import MEMORY, thrust_and_pitch
from heli3dof.controllers.lqr import linearisation, lqr_gain
from heli3dof.controllers.nmpc import NMPCController
from heli3dof.errors import ConfigError
from heli3dof.model import plant
from heli3dof.model.params import PLANT_PRESETS, QUANSER_THRUST_CONSTANT, HeliParams, quanser_params
from heli3dof.model.references import Reference, Steps
from heli3dof.scenario import PRESETS, from_dict, load
from heli3dof.sim import engine
from heli3dof.sim.engine import Limits

P = HeliParams()
DT = 0.01


def sig_index(controller, name):
    return controller.signal_names.index(name)


# ---------------------------------------------------------------- PID


@pytest.mark.parametrize("derivative", ["measurement", "error"])
def test_pid_law_and_integrators_by_hand(derivative):
    # Per axis v = −kp e − ki I − kd d with d = •̇ ('measurement') or ė ('error'); the
    # integrator used at sample k is I_k = Σ_{j<k} e_j dt (saturation off: never held).
    # θ* derivatives are zero ('zero'), so the pitch loop's error rate is θ̇ in both modes.
    rng = np.random.default_rng(21)
    kp, ki, kd = (tuple(rng.uniform(0.5, 50.0, 3)) for _ in range(3))
    c = PIDController(
        kp=kp, ki=ki, kd=kd, derivative=derivative, saturation="none", theta_derivative="zero"
    )
    y, r = random_cases(8, seed=22)
    state = c.init(DT)
    integ = np.zeros(3)
    for yi, ri in zip(y, r, strict=True):
        u, state, sig = c.step(0.0, yi, ri, state)
        e_e, e_p = yi[0] - ri[0], yi[1] - ri[1]
        d_e = yi[3] if derivative == "measurement" else yi[3] - ri[2]
        d_p = yi[4] if derivative == "measurement" else yi[4] - ri[3]
        v1 = -kp[0] * e_e - ki[0] * integ[0] - kd[0] * d_e
        v2 = -kp[1] * e_p - ki[1] * integ[1] - kd[1] * d_p
        u1, theta_star = thrust_and_pitch(v1, v2, yi[0])
        e_t = yi[2] - theta_star
        u2 = -kp[2] * e_t - ki[2] * integ[2] - kd[2] * yi[5]
        assert sig[sig_index(c, "v1")] == pytest.approx(v1, rel=1e-12, abs=1e-12)
        assert sig[sig_index(c, "v2")] == pytest.approx(v2, rel=1e-12, abs=1e-12)
        assert u[0] == pytest.approx(u1, rel=1e-12)
        assert sig[sig_index(c, "theta_star")] == pytest.approx(theta_star, rel=1e-12)
        assert sig[sig_index(c, "theta_cmd")] == sig[sig_index(c, "theta_star")]
        assert u[1] == pytest.approx(u2, rel=1e-10, abs=1e-10)
        assert sig[sig_index(c, "saturated")] == 0.0
        recorded = sig[[sig_index(c, f"int_{a}") for a in ("eps", "psi", "theta")]]
        np.testing.assert_allclose(recorded, integ, rtol=1e-12, atol=1e-15)
        integ = integ + np.array([e_e, e_p, e_t]) * DT
    assert np.all(np.abs(integ) > 0)  # the sequence really exercised the integrators


def test_pid_first_step_integrates_the_error_times_dt():
    c = PIDController(saturation="none", theta_derivative="zero")
    y, r = random_cases(1, seed=3)
    state0 = c.init(DT)
    _, state1, sig0 = c.step(0.0, y[0], r[0], state0)
    names = [sig_index(c, f"int_{a}") for a in ("eps", "psi", "theta")]
    np.testing.assert_array_equal(sig0[names], 0.0)  # a fresh state has empty integrators
    np.testing.assert_array_equal(state0.memory, 0.0)  # and the input state is not mutated
    _, _, sig1 = c.step(DT, y[0], r[0], state1)
    e = [y[0, 0] - r[0, 0], y[0, 1] - r[0, 1], y[0, 2] - sig0[sig_index(c, "theta_star")]]
    np.testing.assert_allclose(sig1[names], np.array(e) * DT, rtol=1e-14)


def pitch_command_by_hand(method, theta_stars, w):
    """(θ_c, θ̇_c) per sample: θ* with backward differences, or the ZOH-exact ω²/(s+ω)²
    filter of θ* started at rest on the first θ* (independent of the package's matrices)."""
    if method == "difference":
        rates = np.concatenate([[0.0], np.diff(theta_stars) / DT])
        return np.column_stack([theta_stars, rates])
    a = np.array([[0.0, 1.0, 0.0], [-w * w, -2.0 * w, w * w], [0.0, 0.0, 0.0]])
    m = scipy.linalg.expm(a * DT)
    out, x = [], np.array([theta_stars[0], 0.0])
    for th in theta_stars:
        out.append(x.copy())
        x = m[:2, :2] @ x + m[:2, 2] * th
    return np.array(out)


@pytest.mark.parametrize("method", ["difference", "filter"])
def test_pid_pitch_loop_follows_the_pitch_command(method):
    # derivative='error': u2 = −kp (θ − θ_c) − kd (θ̇ − θ̇_c) with (θ_c, θ̇_c) the pitch command
    # of θ* ('difference': θ_c = θ*, backward differences; 'filter': ω²/(s+ω)² of θ*).
    c = PIDController(derivative="error", saturation="none", theta_derivative=method, ki=(0.0,) * 3)
    y, r = random_cases(5, seed=5)
    state = c.init(DT)
    u2, stars, cmds = [], [], []
    for k, (yi, ri) in enumerate(zip(y, r, strict=True)):
        u, state, sig = c.step(k * DT, yi, ri, state)
        u2.append(u[1])
        stars.append(sig[sig_index(c, "theta_star")])
        cmds.append(sig[sig_index(c, "theta_cmd")])
    command = pitch_command_by_hand(method, np.array(stars), c.filter_bandwidth)
    np.testing.assert_allclose(cmds, command[:, 0], rtol=1e-9, atol=1e-12)
    expected = -c.kp[2] * (y[:, 2] - command[:, 0]) - c.kd[2] * (y[:, 5] - command[:, 1])
    np.testing.assert_allclose(u2, expected, rtol=1e-9, atol=1e-9)
    assert np.all(command[2:, 1] != 0.0)  # the filter moves one sample after θ* does
    if method == "filter":  # the filtered command lags θ*
        assert np.abs(command[1:, 0] - np.array(stars[1:])).min() > 1e-3


def roll_step_run(saturation, limit, duration=10.0, limits=Limits()):
    """PID on a 1.2 rad roll step (through a fast filter) from hover at rest: with limit 5 N
    (hover needs 4.41 N) v1 sits on the limit for seconds while the arm climbs."""
    c = PIDController(saturation=saturation, limit=limit)
    ref = Reference(eps=(Steps(times=(0.0,), levels=(1.2,), omega_n=50.0),))
    return c, engine.simulate(P, c, ref, duration=duration, limits=limits)


def pure_integral(r):
    e = r.x[:, 0] - r.ref[:, 0]
    return np.concatenate([[0.0], np.cumsum(e[:-1]) * r.dt])


def test_pid_anti_windup_holds_the_roll_integrator_while_saturated():
    c, r = roll_step_run("virtual", 5.0)
    assert r.success
    v1, ie = r.signals["v1"], r.signals["int_eps"]
    clipped = np.abs(v1) >= c.limit
    # Measured: v1 = +5 N from the second sample (e = 0 at t = 0) to t = 2.24 s while the
    # arm climbs, then a few more clipped stretches around the overshoot until 3 s.
    assert v1[0] == 0.0
    first_free = 1 + int(np.argmin(clipped[1:]))
    assert first_free * r.dt > 2.0 and clipped[1:first_free].all()
    pure = pure_integral(r)
    # Pure integration would have wound up to ∫e dt = −1.8 rad s (−1800 N of ki ∫e) by then;
    # the conditional integrator holds at zero, i.e. it does not grow with time.
    assert pure[first_free] < -1.5
    np.testing.assert_array_equal(ie[: first_free + 1], 0.0)
    # Once out of the limit it integrates again and the loop settles without windup.
    assert np.abs(ie[first_free + 1 :]).max() > 1e-3
    e_end = r.x[-100:, 0] - r.ref[-100:, 0]
    assert np.abs(e_end).max() < 1e-3
    assert r.x[:, 0].max() < 1.2 + 0.15  # measured overshoot 0.096 rad


def test_pid_conditional_integration_rule_sample_by_sample():
    # For every sample and axis: ΔI = e dt unless the output is clipped and e pushes further
    # (−e · output > 0), then ΔI = 0.
    c, r = roll_step_run("virtual", 5.0)
    theta_cmd = r.signals["theta_cmd"]
    errors = np.column_stack(
        [r.x[:, 0] - r.ref[:, 0], r.x[:, 1] - r.ref[:, 1], r.x[:, 2] - theta_cmd]
    )
    outputs = np.column_stack([r.signals["v1"], r.signals["v2"], r.u[:, 1]])
    integ = np.column_stack([r.signals[f"int_{a}"] for a in ("eps", "psi", "theta")])
    held = (np.abs(outputs) >= c.limit) & (-errors * outputs > 0)
    expected = np.where(held, 0.0, errors * r.dt)[:-1]
    np.testing.assert_allclose(np.diff(integ, axis=0), expected, rtol=1e-9, atol=1e-17)
    assert held[:, 0].sum() > 250 and (~held[:, 0]).sum() > 500  # both branches exercised


def test_pid_integrator_stays_at_zero_when_the_limit_is_below_hover_thrust():
    # limit 3 N < hover thrust 4.41 N: v1 = +3 N for the whole 10 s; pure integration of the
    # roll error reaches −18.5 rad s (measured), growing without bound; the integrator holds.
    # The arm falls away from the reference, which the default limits call lost control
    # (roll error beyond π/2); the error rule is switched off to watch the integrator.
    lost = roll_step_run("virtual", 3.0)[1]
    assert lost.message.startswith("roll tracking error exceeded 1.57 rad at t = ")
    c, r = roll_step_run("virtual", 3.0, limits=Limits(max_error=math.inf))
    assert np.all(r.signals["v1"][1:] == 3.0)
    pure = pure_integral(r)
    assert pure[-1] < -15.0 and pure[-1] < 1.8 * pure[r.t.size // 2]
    np.testing.assert_array_equal(r.signals["int_eps"], 0.0)


def test_pid_anti_windup_also_acts_when_the_thrust_is_clipped():
    c, r = roll_step_run("inputs", 5.0)
    clipped = r.u[:, 0] >= c.limit
    assert clipped[1:100].all()  # u1 is on the limit from the second sample, as with 'virtual'
    assert np.abs(r.signals["int_eps"][clipped]).max() < 0.1
    assert r.success


# ---------------------------------------------------------------- adaptive SMC


@pytest.mark.parametrize("switching", ["sign", "boundary"])
def test_smc_law_and_gain_adaptation_by_hand(switching):
    # s = ė + λ e, v = −K s − k̂ σ(s), k̂ ← min(k̂ + dt γ max(|s| − δ, 0), k_max), k̂(0) = 0.
    lam, K = (30.0, 4.0, 12.0), (20.0, 2.0, 3.0)
    gamma, k_max = (20.0, 3.0, 6.0), (1.5, 0.1, 0.4)
    phi, dead = (5.0, 2.0, 4.0), (10.0, 1.0, 2.0)
    c = SMCController(
        lam=lam, K=K, gamma=gamma, k_max=k_max, phi=phi, dead_zone=dead, switching=switching,
        saturation="none", theta_derivative="zero",
    )  # fmt: skip
    assert c.name == ("smc" if switching == "sign" else "smc-boundary")

    def sigma(s, axis):
        if switching == "sign":
            return float(np.sign(s))
        return min(1.0, max(-1.0, s / phi[axis]))

    y, r = random_cases(30, seed=31)
    state = c.init(DT)
    k_hat = np.zeros(3)
    capped = dead_zone_hits = inside_layer = 0
    for yi, ri in zip(y, r, strict=True):
        u, state, sig = c.step(0.0, yi, ri, state)
        s_e = (yi[3] - ri[2]) + lam[0] * (yi[0] - ri[0])
        s_p = (yi[4] - ri[3]) + lam[1] * (yi[1] - ri[1])
        v1 = -K[0] * s_e - k_hat[0] * sigma(s_e, 0)
        v2 = -K[1] * s_p - k_hat[1] * sigma(s_p, 1)
        u1, theta_star = thrust_and_pitch(v1, v2, yi[0])
        s_t = yi[5] + lam[2] * (yi[2] - theta_star)
        u2 = -K[2] * s_t - k_hat[2] * sigma(s_t, 2)
        assert sig[sig_index(c, "v1")] == pytest.approx(v1, rel=1e-12, abs=1e-12)
        assert sig[sig_index(c, "v2")] == pytest.approx(v2, rel=1e-12, abs=1e-12)
        assert u[0] == pytest.approx(u1, rel=1e-12)
        assert u[1] == pytest.approx(u2, rel=1e-10, abs=1e-10)
        for name, s in (("s_eps", s_e), ("s_psi", s_p), ("s_theta", s_t)):
            assert sig[sig_index(c, name)] == pytest.approx(s, rel=1e-10, abs=1e-12)
        recorded = sig[[sig_index(c, f"k_{a}") for a in ("eps", "psi", "theta")]]
        np.testing.assert_allclose(recorded, k_hat, rtol=1e-13, atol=0)
        s = np.array([s_e, s_p, s_t])
        grown = k_hat + DT * np.array(gamma) * np.maximum(np.abs(s) - dead, 0.0)
        capped += int(np.sum(grown > k_max))
        dead_zone_hits += int(np.sum(np.abs(s) <= dead))
        inside_layer += int(np.sum(np.abs(s) < phi))
        k_hat = np.minimum(grown, k_max)
    np.testing.assert_allclose(state.memory[MEMORY.size :], k_hat, rtol=1e-13)
    # The sequence exercised the cap, the dead zone and (for 'boundary') the linear layer.
    assert capped > 0 and dead_zone_hits > 0 and inside_layer > 0
    assert np.any(k_hat == np.array(k_max))


def test_smc_names_follow_the_switching():
    assert SMCController().name == "smc" and SMCController().switching == "sign"
    assert SMCController(switching="boundary").name == "smc-boundary"
    assert make_controller("smc").name == "smc"
    assert make_controller("smc-boundary").name == "smc-boundary"
    with pytest.raises(ConfigError, match=r"'tanh'.*sign"):
        SMCController(switching="tanh")


@pytest.fixture(scope="module")
def smc_nominal():
    nominal = PRESETS["nominal"]
    return {
        name: dataclasses.replace(nominal, controller=make_controller(name)).run()
        for name in ("smc", "smc-boundary")
    }


def test_boundary_layer_removes_the_chattering_of_the_sign_law(smc_nominal):
    # Fig. 9a's discretisation chattering. Measured on the nominal preset (20 s, 100 Hz):
    # total variation of (v1, v2, u2) 49 700 N (sign) vs 325 N (boundary), a factor 153;
    # u2 changes sign at 45.3 % of the samples vs 1.8 %, and 75 % vs 11 % of its
    # (mean-removed) energy is above 10 Hz.
    sign, layer = smc_nominal["smc"], smc_nominal["smc-boundary"]
    assert sign.success and layer.success
    tv_sign = sign.metrics()["control_variation"]
    tv_layer = layer.metrics()["control_variation"]
    assert tv_sign > 50.0 * tv_layer

    def sign_changes(u):
        return np.mean(np.sign(u[1:]) != np.sign(u[:-1]))

    assert sign_changes(sign.u[:, 1]) > 0.3
    assert sign_changes(layer.u[:, 1]) < 0.05

    def high_frequency_share(r, f_cut=10.0):
        u = r.u[:, 1] - r.u[:, 1].mean()
        power = np.abs(np.fft.rfft(u)) ** 2
        f = np.fft.rfftfreq(u.size, r.dt)
        return power[f > f_cut].sum() / power.sum()

    assert high_frequency_share(sign) > 0.5 > 0.25 > high_frequency_share(layer)


def test_boundary_layer_smc_tracks_better_than_the_sign_law(smc_nominal):
    # Measured σ_e 1.66 (sign; 99 % of it pitch, θ cannot follow the chattering θ*) vs 0.018.
    sign, layer = (smc_nominal[k].metrics() for k in ("smc", "smc-boundary"))
    assert layer["sigma_e"] < 0.05 < 0.5 < sign["sigma_e"]
    assert sign["saturation_fraction"] > 0.3 > 0.05 > layer["saturation_fraction"]


# ---------------------------------------------------------------- LQR


DEFAULT_LQR = LQRController()


def test_the_lqr_gain_is_solved_once_per_design_and_handed_out_as_copies():
    """The cache behind lqr_gain: a second controller of the same design does not solve the
    Riccati equation again, and a caller that changes its gain does not change the next one."""
    lqr._lqr_gain.cache_clear()
    k, p = lqr_gain(PLANT_PRESETS["quanser"], DEFAULT_LQR.q, DEFAULT_LQR.r)
    k[:], p[:] = 0.0, 0.0
    LQRController(model="quanser").kernel(0.01)
    again, _ = lqr_gain(PLANT_PRESETS["quanser"], list(DEFAULT_LQR.q), DEFAULT_LQR.r)
    assert lqr._lqr_gain.cache_info().misses == 1
    assert np.abs(again).max() > 0.0
    with pytest.raises(ConfigError, match="lqr weights"):
        lqr_gain(PLANT_PRESETS["quanser"], DEFAULT_LQR.q, (0.0, 1.0))


@pytest.mark.parametrize("model", sorted(PLANT_PRESETS))
def test_lqr_gain_solves_the_riccati_equation(model):
    p_model = PLANT_PRESETS[model]
    a, b = linearisation(p_model)
    q, r = np.diag(DEFAULT_LQR.q), np.diag(DEFAULT_LQR.r)
    k, p = lqr_gain(p_model, DEFAULT_LQR.q, DEFAULT_LQR.r)
    assert k.shape == (2, 8) and p.shape == (8, 8)
    np.testing.assert_allclose(p, p.T, atol=1e-9 * np.abs(p).max())
    assert np.linalg.eigvalsh(0.5 * (p + p.T)).min() > 0  # measured 0.0104 / 0.0069
    residual = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q
    assert np.abs(residual).max() < 1e-8 * max(1.0, np.abs(q).max())
    np.testing.assert_allclose(k, np.linalg.solve(r, b.T @ p), rtol=1e-12, atol=1e-12)
    eig = np.linalg.eigvals(a - b @ k)
    assert eig.real.max() < -0.05  # slowest: the yaw integrator, −0.100 for both presets
    np.testing.assert_allclose(LQRController(model=model).gain(), k, rtol=1e-12)


@pytest.mark.parametrize("model", sorted(PLANT_PRESETS))
def test_lqr_linearisation_is_the_jacobian_of_eq1_about_hover(model):
    p_model = PLANT_PRESETS[model]
    a, b = linearisation(p_model)
    x0, u0 = np.zeros(6), np.array([p_model.hover_thrust, 0.0])
    np.testing.assert_allclose(plant.rhs(x0, u0, p_model), 0.0, atol=1e-14)
    h = 1e-6
    jx = np.column_stack(
        [
            (plant.rhs(x0 + h * ei, u0, p_model) - plant.rhs(x0 - h * ei, u0, p_model)) / (2 * h)
            for ei in np.eye(6)
        ]
    )
    ju = np.column_stack(
        [
            (plant.rhs(x0, u0 + h * ei, p_model) - plant.rhs(x0, u0 - h * ei, p_model)) / (2 * h)
            for ei in np.eye(2)
        ]
    )
    np.testing.assert_allclose(a[:6, :6], jx, atol=1e-7)
    np.testing.assert_allclose(b[:6], ju, atol=1e-7)
    # The integral states integrate the roll and yaw errors, nothing else.
    expected = np.zeros((2, 8))
    expected[0, 0] = expected[1, 1] = 1.0
    np.testing.assert_array_equal(a[6:], expected)
    np.testing.assert_array_equal(b[6:], 0.0)
    assert a[4, 2] != 0.0 and b[3, 0] != 0.0 and b[5, 1] != 0.0


@pytest.mark.parametrize("model", sorted(PLANT_PRESETS))
def test_lqr_step_is_hover_thrust_minus_k_z(model):
    c = LQRController(model=model, saturation="none")
    k = c.gain()
    u10 = PLANT_PRESETS[model].hover_thrust
    y, r = random_cases(6, seed=41)
    state = c.init(DT)
    integ = np.zeros(2)
    for yi, ri in zip(y, r, strict=True):
        u, state, sig = c.step(0.0, yi, ri, state)
        z = np.array([yi[0] - ri[0], yi[1] - ri[1], yi[2], yi[3] - ri[2], yi[4] - ri[3], yi[5],
                      *integ])  # fmt: skip
        du = -k @ z
        assert u[0] == pytest.approx(u10 + du[0], rel=1e-12, abs=1e-12)
        assert u[1] == pytest.approx(du[1], rel=1e-12, abs=1e-12)
        # Recorded virtual inputs are Eq. 2 of the applied thrust; θ* is θ itself.
        assert sig[0] == pytest.approx(math.cos(yi[2]) * u[0], rel=1e-14)
        assert sig[1] == pytest.approx(math.cos(yi[0]) * math.sin(yi[2]) * u[0], rel=1e-14)
        assert sig[2] == yi[2] and sig[3] == 0.0
        np.testing.assert_allclose(sig[4:6], integ, rtol=1e-14)
        integ = integ + DT * z[:2]


def test_lqr_clips_the_inputs_and_holds_its_integrators():
    c = LQRController(limit=2.0)
    y = np.array([-0.8, 1.0, 0.0, 0.0, 0.0, 0.0])
    u, state, sig = c.step(0.0, y, np.zeros(6), c.init(DT))
    assert np.max(np.abs(u)) == 2.0 and sig[3] == 1.0
    np.testing.assert_array_equal(state.memory, 0.0)


@pytest.mark.parametrize("model", sorted(PLANT_PRESETS))
def test_hover_is_an_equilibrium_under_lqr(model):
    p_model = PLANT_PRESETS[model]
    c = LQRController(model=model)
    u, _, _ = c.step(0.0, np.zeros(6), np.zeros(6), c.init(DT))
    assert tuple(u) == (p_model.hover_thrust, 0.0)
    r = engine.simulate(p_model, c, Reference(), duration=5.0)
    assert r.success
    assert np.abs(r.x).max() < 1e-10
    np.testing.assert_allclose(r.u[:, 0], p_model.hover_thrust, rtol=1e-10)


def test_lqr_tracks_the_nominal_steps_like_its_linear_design():
    # The design's own prediction: the linear error system ż = (A − BK) z − E [ε̈*, ψ̈*]
    # driven by the Fig. 3 references gives σ_e(ε) + σ_e(ψ) = 0.0620 (continuous time);
    # the sampled nonlinear loop measures 0.0625 (+4 %, θ peaks at 0.52 rad). The bound:
    # within 15 % of the linear prediction, and far below the paper's PID (σ_e = 0.40).
    nominal = PRESETS["nominal"]
    r = dataclasses.replace(nominal, controller=DEFAULT_LQR).run()
    assert r.success and r.signals["saturated"].max() == 0.0
    m = r.metrics(nominal.events())
    measured = m["sigma_e_eps"] + m["sigma_e_psi"]
    assert m["sigma_e_theta"] == 0.0  # θ* is recorded as θ
    a, b = linearisation(P)
    k = DEFAULT_LQR.gain()
    e_in = np.zeros((8, 2))
    e_in[3, 0] = e_in[4, 1] = -1.0
    system = scipy.signal.StateSpace(a - b @ k, e_in, np.eye(8)[:2], np.zeros((2, 2)))
    _, e_lin, _ = scipy.signal.lsim(system, r.ref[:, 4:6], r.t)
    predicted = np.trapezoid(e_lin**2, r.t, axis=0).sum()
    assert measured == pytest.approx(predicted, rel=0.15)
    assert measured < 0.1
    # Errors settle after each step: small over the last second.
    assert np.abs(r.errors[-100:, :2]).max() < 0.02


# ---------------------------------------------------------------- Quanser preset


def test_quanser_preset_is_the_lab_manual_lumped_mass_model():
    q = quanser_params()
    assert PLANT_PRESETS["quanser"] == q
    m_h, m_w, l_a, l_w, l_h = 1.15, 1.87, 0.6604, 0.4699, 0.1778
    assert (q.M_h, q.M_w, q.L_a, q.L_w, q.L_h) == (m_h, m_w, l_a, l_w, l_h)
    assert q.J_eps == pytest.approx(m_w * l_w**2 + m_h * l_a**2, rel=1e-14)
    assert q.J_psi == pytest.approx(m_w * l_w**2 + m_h * (l_a**2 + l_h**2), rel=1e-14)
    assert q.J_theta == pytest.approx(m_h * l_h**2, rel=1e-14)
    assert q.J_eps == pytest.approx(0.9145, abs=1e-4)
    # The counterweight outweighs the body: G = g (m_h L_a − m_w L_w) = −1.170 N m < 0, so the
    # rotors must push up: hover thrust −G/L_a = 1.771 N, 0.886 N per motor.
    assert q.G < 0
    assert abs(q.G - (-1.1699)) < 1e-4
    per_motor_volts = 0.5 * q.hover_thrust / QUANSER_THRUST_CONSTANT
    assert QUANSER_THRUST_CONSTANT == 0.1188
    assert per_motor_volts == pytest.approx(7.46, abs=0.02)  # computed 7.456 V


def test_quanser_params_overrides_feed_the_inertias():
    q = quanser_params(m_h=2.0, L_h=0.2)
    assert q.J_theta == pytest.approx(2.0 * 0.2**2, rel=1e-14)
    assert q.J_psi - q.J_eps == pytest.approx(2.0 * 0.2**2, rel=1e-12)


# ---------------------------------------------------------------- every controller, every preset


#: Runs that lose control within the first 2 s (measured): from the 0.25 rad initial errors
#: and at the start of the excitation run, v1 changes sign, so θ* swings between ±π/2
#: (S = sgn v1 in Eq. 5) and θ cannot follow.
LOST_WITHIN_2S = {
    ("adaptive", "initial-conditions"): "pitch tracking error exceeded 1.57 rad at t = 1.01 s",
    ("adaptive", "excitation"): "pitch tracking error exceeded 1.57 rad at t = 0.13 s",
    ("pid", "excitation"): "pitch tracking error exceeded 1.57 rad at t = 0.23 s",
    ("smc-boundary", "initial-conditions"): "pitch tracking error exceeded 1.57 rad at t = 1.72 s",
    ("smc-boundary", "excitation"): "pitch tracking error exceeded 1.57 rad at t = 0.34 s",
}


def check_run_contracts(name, controller, r, scenario):
    """Physical and interface contracts of one short run."""
    lost = LOST_WITHIN_2S.get((name, scenario.name))
    if lost is None:
        assert r.success, (name, scenario.name, r.message)
        assert r.t.size == 201
    else:
        assert not r.success and r.message.startswith(lost), r.message
    assert set(controller.signal_names) <= set(r.signals)
    assert list(controller.signal_names[:4]) == ["v1", "v2", "theta_star", "saturated"]
    assert np.all(np.isfinite(r.u)) and np.all(np.isfinite(r.x))
    assert set(np.unique(r.signals["saturated"])) <= {0.0, 1.0}
    v1, v2, theta_star = r.signals["v1"], r.signals["v2"], r.signals["theta_star"]
    # What the controller saw (measured angles on the realistic presets).
    eps, theta = r.signals.get("y_eps", r.x[:, 0]), r.signals.get("y_theta", r.x[:, 2])
    limit = controller.limit
    if isinstance(controller, LQRController | NMPCController):  # no θ*: it records θ
        assert np.abs(r.u).max() <= limit
        np.testing.assert_allclose(v1, np.cos(theta) * r.u[:, 0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(v2, np.cos(eps) * np.sin(theta) * r.u[:, 0], atol=1e-13)
        np.testing.assert_array_equal(theta_star, theta)
    elif isinstance(controller, AdaptiveLabController):
        # Per-motor allocation: no rotor command beyond its limit; where nothing is clipped
        # and θ* not held, (u1, θ*) realise (v1, v2) at the estimated roll (Eqs. 5-6).
        lo, hi = controller.forces()
        front, back = 0.5 * (r.u[:, 0] + r.u[:, 1]), 0.5 * (r.u[:, 0] - r.u[:, 1])
        assert front.min() >= lo - 1e-12 and front.max() <= hi + 1e-12
        assert back.min() >= lo - 1e-12 and back.max() <= hi + 1e-12
        free = (r.signals["saturated"] == 0) & (r.signals["pitch_limited"] == 0)
        realised = np.array(
            [thrust_and_pitch(a, b, e) for a, b, e in zip(v1, v2, r.signals["eps_hat"],
                                                           strict=True)]
        )  # fmt: skip
        np.testing.assert_allclose(r.u[free, 0], realised[free, 0], rtol=1e-12)
        np.testing.assert_allclose(theta_star[free], realised[free, 1], rtol=1e-12, atol=1e-15)
        assert np.all(np.abs(theta_star) <= controller.pitch_limit)
    else:  # autopilot, 'virtual' saturation: (u1, θ*) realise the clipped (v1, v2)
        assert controller.saturation == "virtual"
        assert max(np.abs(v1).max(), np.abs(v2).max(), np.abs(r.u[:, 1]).max()) <= limit
        realised = np.array(
            [thrust_and_pitch(a, b, e) for a, b, e in zip(v1, v2, eps, strict=True)]
        )
        # Where the pitch limit holds θ*, u1 realises v1 alone: u1 cos θ* = v1.
        held = np.abs(theta_star) == controller.pitch_limit
        np.testing.assert_allclose(r.u[~held, 0], realised[~held, 0], rtol=1e-13)
        np.testing.assert_allclose(theta_star[~held], realised[~held, 1], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(r.u[held, 0] * np.cos(theta_star[held]), v1[held], rtol=1e-13)
        assert np.all(np.abs(theta_star) <= controller.pitch_limit)
    m = r.metrics(scenario.events())
    assert np.isfinite(m["sigma_e"]) and m["sigma_c"] > 0


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_runs_every_preset(name):
    # Measured: every controller keeps control over the first 2 s of every preset (the
    # disturbance jumps come later) but LOST_WITHIN_2S.
    for scenario in PRESETS.values():
        controller = make_controller(name)
        if isinstance(controller, AdaptiveLabController) and (
            scenario.plant.hover_thrust > 2 * controller.forces()[1]
        ):
            continue  # motors its prior knows cannot hold this plant (Quanser's on mass-x2)
        run = dataclasses.replace(scenario, controller=controller, duration=2.0)
        r = run.run()
        assert r.info.controller_name == name and r.info.scenario == scenario.name
        check_run_contracts(name, controller, r, run)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_python_protocol_is_bit_identical_to_the_compiled_loop(name):
    # Nonzero initial state (saturating start) and a torque gust plus a sensor offset.
    base = from_dict(
        {
            "base": "initial-conditions",
            "duration": 1.5,
            "disturbances": {
                "torques": [{"axis": "psi", "value": 0.3, "start": 0.2, "end": 0.6}],
                "offsets": [{"axis": "eps", "value": 0.01, "start": 0.5}],
            },
        }
    )
    # The paper preset loses control at 1.01 s by the error rule here; it is off, to compare
    # the whole 1.5 s.
    run = dataclasses.replace(
        base, controller=make_controller(name), limits=Limits(max_error=math.inf)
    )
    compiled, python = run.run(), run.run(python=True)
    assert compiled.success and python.success
    np.testing.assert_array_equal(compiled.x, python.x)
    np.testing.assert_array_equal(compiled.u, python.u)
    assert compiled.signals.keys() == python.signals.keys()
    for key in compiled.signals:
        np.testing.assert_array_equal(compiled.signals[key], python.signals[key], err_msg=key)
    assert np.abs(compiled.u).max() > 0


# ---------------------------------------------------------------- scenario files


def test_scenario_file_builds_a_pid_controller(tmp_path):
    path = tmp_path / "pid.toml"
    path.write_text(
        'base = "nominal"\nduration = 2.0\n'
        '[controller]\nname = "pid"\nkp = [900.0, 15.0, 80.0]\nderivative = "error"\n'
    )
    s = load(path)
    assert isinstance(s.controller, PIDController)
    assert s.controller.kp == (900.0, 15.0, 80.0)
    assert s.controller.derivative == "error"
    assert s.controller.ki == PIDController().ki and s.controller.kd == PIDController().kd
    r = s.run()
    assert r.success and r.info.controller_name == "pid"
    assert r.info.controller.kp == (900.0, 15.0, 80.0)
    assert "int_eps" in r.signals


def test_scenario_file_switches_between_registry_variants():
    s = from_dict({"base": "nominal", "controller": {"name": "smc-boundary", "lam": [1, 2, 3]}})
    assert s.controller.name == "smc-boundary" and s.controller.lam == (1.0, 2.0, 3.0)
    s2 = from_dict({"base": "nominal", "controller": {"name": "lqr", "model": "quanser"}})
    assert isinstance(s2.controller, LQRController) and s2.controller.model == "quanser"
    # The base's gains are not carried over to another controller type.
    s3 = from_dict({"base": "nominal", "controller": {"name": "adaptive"}})
    assert s3.controller == AdaptiveController()


def test_unknown_pid_gain_in_a_scenario_file_names_the_valid_gains():
    with pytest.raises(ConfigError) as info:
        from_dict({"base": "nominal", "controller": {"name": "pid", "eta": [1.0, 2.0, 3.0]}})
    message = str(info.value)
    assert "[controller]" in message and "'eta'" in message and "'pid'" in message
    for gain in ("kp", "ki", "kd", "derivative", "limit", "saturation", "theta_derivative"):
        assert f"'{gain}'" in message, gain


def test_invalid_baseline_values_are_config_errors():
    with pytest.raises(ConfigError, match=r"kd needs 3"):
        from_dict({"controller": {"name": "pid", "kd": [1.0]}})
    with pytest.raises(ConfigError, match=r"derivative 'rate'"):
        PIDController(derivative="rate")
    with pytest.raises(ConfigError, match=r"lqr model 'heavy'.*paper"):
        LQRController(model="heavy")
    with pytest.raises(ConfigError, match=r"lqr r\[1\] must be > 0"):
        LQRController(r=(1.0, 0.0))
    with pytest.raises(ConfigError, match=r"phi\[0\] must be > 0"):
        SMCController(phi=(0.0, 1.0, 1.0))


@pytest.mark.parametrize("q", [(0.0,) * 8, (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0)])
def test_lqr_weights_that_do_not_stabilise_are_config_errors(q):
    with pytest.raises(ConfigError, match="do not stabilise"):
        LQRController(q=q)

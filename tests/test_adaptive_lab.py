"""adaptive-lab (issue 12): each ingredient against a hand-computed step, the allocation's
limits, V bounded on the lab run, and the preset targets (tightened loss rule)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from heli3dof.controllers import CONTROLLERS, AdaptiveLabController, make_controller
from heli3dof.controllers.adaptive_lab import PARAMS, SIGNALS, STATE, allocate
from heli3dof.controllers.estimator import (
    EST_PARAMS,
    EST_STATE,
    commit,
    estimate,
    estimator_params,
    kalman_gains,
)
from heli3dof.errors import ConfigError
from heli3dof.model.params import PLANT_PRESETS
from heli3dof.scenario import PRESETS
from heli3dof.studies.realism import ideal_twin

DT = 0.01
PAPER = PLANT_PRESETS["paper"]
LAB = {"realistic": "adaptive-lab", "quanser-nominal": "adaptive-lab-quanser"}
LQR_SIGMA = {"realistic": 0.049, "quanser-nominal": 0.198}
#: lqr's control variation Σ|Δv1| + |Δv2| + |Δu2| [N] on the lab presets (heli3dof compare
#: realistic quanser-nominal --controllers lqr): the lab controller stays within 2 × of it.
LQR_VARIATION = {"realistic": 1133.0, "quanser-nominal": 491.1}


def sig(name):
    return SIGNALS.index(name)


# ------------------------------------------------------------------ thrust allocation


def test_allocation_never_commands_a_motor_beyond_its_limit():
    rng = np.random.default_rng(3)
    for lo, hi in ((-2.85, 2.85), (0.0, 4.0), (-10.0, 10.0)):
        for u1, u2 in rng.uniform(-30, 30, (2000, 2)):
            for reserve, share in ((0.0, 0.0), (0.3, 0.0), (100.0, 0.0), (0.3, 1.0), (0, 50)):
                a1, a2, front, back, _, _ = allocate(u1, u2, lo, hi, reserve, share)
                assert lo - 1e-12 <= 0.5 * (a1 + a2) <= hi + 1e-12
                assert lo - 1e-12 <= 0.5 * (a1 - a2) <= hi + 1e-12
                assert (front, back) == pytest.approx((0.5 * (a1 + a2), 0.5 * (a1 - a2)))


def test_allocation_realises_u1_u2_exactly_inside_the_limits():
    rng = np.random.default_rng(4)
    for front, back in rng.uniform(-2.5, 2.5, (500, 2)):
        u1, u2 = front + back, front - back
        if abs(u1) > 5.7 - 0.3:
            continue
        a1, a2, f, b, c1, c2 = allocate(u1, u2, -2.85, 2.85, 0.3)
        assert (a1, a2, c1, c2) == (u1, u2, 0.0, 0.0)  # exactly the demand
        assert (f, b) == pytest.approx((front, back), abs=1e-15)


def test_allocation_gives_elevation_priority():
    # u1 within [2 lo + r, 2 hi − r] first, u2 gets what the motors leave: here ±0.3 N.
    u1, u2, front, back, c1, c2 = allocate(8.0, 3.0, -2.85, 2.85, 0.3)
    assert (u1, c1, c2) == (pytest.approx(5.4), 1.0, 1.0)
    assert u2 == pytest.approx(0.3) and front == pytest.approx(2.85)


def test_allocation_gives_the_pitch_its_share_first():
    # Share 0.855 N (15 % of the range): r = max(0.3, min(|u2|, 0.855)) = 0.855, so
    # u1 = 5.7 − 0.855 = 4.845 and u2 = 0.855 (front 2.85, back 1.995).
    u1, u2, front, back, c1, c2 = allocate(8.0, 3.0, -2.85, 2.85, 0.3, 0.855)
    assert (u1, u2) == (pytest.approx(4.845), pytest.approx(0.855)) and (c1, c2) == (1.0, 1.0)
    assert (front, back) == (pytest.approx(2.85), pytest.approx(1.995))
    # A demand inside the share is realised exactly; the elevation takes the rest.
    u1, u2, front, back, c1, c2 = allocate(8.0, -0.5, -2.85, 2.85, 0.3, 0.855)
    assert (u1, u2, c1, c2) == (pytest.approx(5.2), -0.5, 1.0, 0.0)
    # Inside the limits the share changes nothing.
    assert allocate(3.0, 0.5, -2.85, 2.85, 0.3, 0.855)[:2] == (3.0, 0.5)


# ------------------------------------------------------------------ estimator


def est_vector(delay=0, lag=0.0, gyro=False):
    return estimator_params(
        DT, model=PAPER, gyroscopic=gyro, rotor_lag=lag, force_limits=(-10.0, 10.0),
        delay=delay, quanta=(1e-3, 1e-3, 1e-3), noise_std=(0.0, 0.0, 0.0),
        accel_psd=(1e-3,) * 3, dist_psd=(1e-2,) * 3, dist_max=(5.0, 5.0, 20.0),
    )  # fmt: skip


def test_estimator_step_by_hand_without_delay():
    ep, es = est_vector(), np.zeros(EST_STATE.size)
    y0 = np.array([0.1, 0.2, 0.05, 0, 0, 0])
    xhat = np.empty(6)
    estimate(ep, es, y0, xhat)  # first sample: the measured angles, zero rates
    assert xhat == pytest.approx([0.1, 0.2, 0.05, 0, 0, 0])
    f_f, f_b = 3.0, 1.5
    commit(ep, es, xhat, f_f, f_b)
    u1, u2 = f_f + f_b, f_f - f_b
    a_e = (PAPER.G * math.cos(0.1) + PAPER.L_a * math.cos(0.05) * u1) / PAPER.J_eps
    a_p = PAPER.L_a * math.cos(0.1) * math.sin(0.05) * u1 / PAPER.J_psi
    a_t = PAPER.L_h * u2 / PAPER.J_theta
    y1 = np.array([0.1005, 0.2002, 0.0503, 0, 0, 0])
    estimate(ep, es, y1, xhat)
    gains = kalman_gains(DT, (1e-3,) * 3, (0, 0, 0), (1e-3,) * 3, (1e-2,) * 3)
    for axis, (a, m0) in enumerate(zip((a_e, a_p, a_t), y0[:3], strict=True)):
        pred = np.array([m0 + 0.5 * DT * DT * a, DT * a, 0.0])  # model prediction
        want = pred + gains[axis] * (y1[axis] - pred[0])
        assert xhat[axis] == pytest.approx(want[0], rel=1e-12)
        assert xhat[3 + axis] == pytest.approx(want[1], rel=1e-12)


def test_estimator_predicts_through_the_delay_and_the_rotor_lag():
    tau = 0.03
    ep, es = est_vector(delay=1, lag=tau), np.zeros(EST_STATE.size)
    xhat = np.empty(6)
    y = np.array([0.0, 0.0, 0.0, 0, 0, 0])
    estimate(ep, es, y, xhat)
    commit(ep, es, xhat, 0.0, 0.0)  # k = 0: rotors start at the first command
    estimate(ep, es, y, xhat)  # k = 1: the measurement is still of k = 0
    commit(ep, es, xhat, 1.0, 0.0)  # a front-rotor step
    f_front = es[EST_STATE.at("est_rotor")]
    assert f_front == pytest.approx(1.0 - math.exp(-DT / tau))
    estimate(ep, es, y, xhat)  # k = 2: measures k = 1, predicts k = 1 → 2 with the step
    mean = 1.0 - tau / DT * (1.0 - math.exp(-DT / tau))  # mean front force over the sample
    a_t = PAPER.L_h * mean / PAPER.J_theta
    assert xhat[5] == pytest.approx(DT * a_t, rel=1e-9)


def test_estimator_delay_prior_bounded():
    with pytest.raises(ValueError, match="delay prior"):
        est_vector(delay=9)


# ------------------------------------------------------------------ the controller's step


def controller(**changes):
    base = {"use_estimate": False, "pitch_horizon": 0.0, "theta_star_rate": math.inf}
    return AdaptiveLabController(**(base | changes))


def step(c, y, r, state=None):
    state = state or c.init(DT)
    return c.step(0.0, y, r, state)


def test_first_step_is_the_paper_law_through_eqs_5_6_by_hand():
    c = controller(tilt_reserve=0.0, thrust_reserve=0.0)
    y = np.array([0.05, 0.02, 0.02, 0.1, -0.01, 0.05])
    r = np.array([0.1, 0.0, 0.0, 0.1, 0.2, 0.05])
    u, _, s = step(c, y, r)
    g, p0 = c.absolute_gains(), PAPER.regressor_params()
    (eta_e, eta_p, eta_t), (k_e, k_p, k_t) = c.eta, g["K"]
    s_e = (y[3] - r[2]) + eta_e * (y[0] - r[0])
    s_p = (y[4] - r[3]) + eta_p * (y[1] - r[1])
    v1 = (r[4] - eta_e * (y[3] - r[2])) * p0[0] - math.cos(y[0]) * p0[1] - k_e * s_e
    v2 = (r[5] - eta_p * (y[4] - r[3])) * p0[2] - k_p * s_p  # first sample: raw ψ̈_r
    theta_star = math.atan(v2 / (math.cos(y[0]) * v1))
    u1 = math.sqrt(v1**2 + v2**2 / math.cos(y[0]) ** 2)
    # the command filter starts at θ* with zero rate and acceleration
    s_t = y[5] + eta_t * (y[2] - theta_star)
    u2 = (-eta_t * y[5]) * p0[3] - k_t * s_t
    assert s[sig("v1")] == pytest.approx(v1) and s[sig("v2")] == pytest.approx(v2)
    assert s[sig("theta_star")] == pytest.approx(theta_star)
    assert abs(u2) < 2 * 10.0 - u1  # inside the allocation's limits: realised exactly
    assert u == pytest.approx([u1, u2])
    assert s[sig("s_eps")] == pytest.approx(s_e) and s[sig("s_theta")] == pytest.approx(s_t)


def test_adaptation_step_by_hand_and_projection():
    c = controller()
    y = np.array([0.05, 0.1, 0.02, 0.1, -0.2, 0.3])
    r = np.array([0.1, 0.0, 0.0, 0.1, 0.2, 0.4])
    _, state, s = step(c, y, r)
    g = c.absolute_gains()
    eta_e = c.eta[0]
    grad_g = -math.cos(y[0]) * s[sig("s_eps")]
    grad_j = (r[4] - eta_e * (y[3] - r[2])) * s[sig("s_eps")]
    p = AdaptiveLabController.estimates(state)
    assert p[0] == pytest.approx(g["p_hat0"][0] - DT * g["gamma"][0] * grad_j)
    assert p[1] == pytest.approx(g["p_hat0"][1] - DT * g["gamma"][1] * grad_g)
    big = controller(gamma=(1e6, 1e6, 1e6, 1e6))
    _, state, _ = step(big, y, r)
    p = AdaptiveLabController.estimates(state)
    assert np.all(p >= g["p_min"] - 1e-12) and np.all(p <= g["p_max"] + 1e-12)


def test_pitch_prediction_uses_the_estimated_rotor_force():
    # Horizon h: θ_p = θ + h θ̇ + ½h²α, θ̇_p = θ̇ + hα; at the first sample α = d = 0.
    h = 0.03
    y = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.3])
    r = np.zeros(6)
    _, _, with_h = step(controller(pitch_horizon=h), y, r)
    eta_t = controller().eta[2]
    th_c = with_h[sig("theta_cmd")]
    assert with_h[sig("s_theta")] == pytest.approx(0.3 + eta_t * (0.02 + h * 0.3 - th_c))


def test_pitch_share_follows_the_low_passed_pitch_demand():
    # v1 far beyond the motors (ε̈_r = 50): u1 is clipped every sample, and the pitch gets
    # r = max(r0, min(|need|, r_p)) with need the pitch demand low-passed at ω_p:
    # need_k = a need_(k-1) + (1 − a) u2_k, a = exp(−ω_p dt), need_0 = u2_0.
    c = controller(model="quanser")
    lo, hi = c.forces()
    r0, r_p = c.thrust_reserve * (hi - lo), c.pitch_priority * (hi - lo)
    a = math.exp(-c.priority_bandwidth * DT)
    r = np.array([0.0, 0.0, 0.0, 0.0, 50.0, 0.0])
    for sign in (1.0, None):  # a sustained pitch error, then one that flips every sample
        state, need, shares = c.init(DT), None, []
        for k in range(100):
            theta = 0.1 * (sign if sign is not None else (-1.0) ** k)
            y = np.array([0.0, 0.0, theta, 0.0, 0.0, 0.0])
            u, state, s = c.step(k * DT, y, r, state)
            u2 = s[sig("u2_demand")]
            need = u2 if need is None else a * need + (1.0 - a) * u2
            share = max(r0, min(abs(need), r_p))
            assert u[0] == pytest.approx(2 * hi - share, abs=1e-12)
            assert abs(u[1]) <= share + 1e-12
            shares.append(share)
        if sign is not None:
            assert shares[-1] == pytest.approx(r_p)  # sustained: the whole share
        else:
            assert max(shares[-10:]) < 0.5 * r_p  # chatter averages out: elevation keeps it


def test_thrust_aware_pitch_limit_and_rate_limit():
    c = controller(model="quanser", tilt_reserve=0.15, theta_star_rate=1.0)
    lo, hi = c.forces()
    cap = 2 * hi - 0.15 * (hi - lo)
    y, r = np.zeros(6), np.array([0.0, 0.0, 0.0, 0.0, 0.0, 5.0])  # a big yaw demand
    u, state, s = step(c, y, r)
    v1 = s[sig("v1")]
    assert abs(s[sig("theta_star")]) == pytest.approx(min(c.pitch_limit, math.acos(v1 / cap)))
    assert u[0] == pytest.approx(v1 / math.cos(s[sig("theta_star")]))
    assert s[sig("pitch_limited")] == 1.0
    # The next θ* moves at most R dt from the last one.
    y2 = y.copy()
    r2 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -5.0])
    _, _, s2 = c.step(DT, y2, r2, state)
    assert abs(s2[sig("theta_star")] - s[sig("theta_star")]) <= 1.0 * DT + 1e-12


def test_pause_per_axis_while_the_motors_clip():
    c = AdaptiveLabController(model="quanser", use_estimate=False)
    y, r = np.zeros(6), np.array([0.5, 0.0, 0.0, 0.0, 30.0, 0.0])  # u1 far beyond 5.7 N
    _, state, s = step(c, y, r)
    assert s[sig("saturated")] == 1.0
    p = AdaptiveLabController.estimates(state)
    g = c.absolute_gains()
    assert p[:3] == pytest.approx(g["p_hat0"][:3])  # roll and yaw held


def test_layouts_and_registry():
    c = make_controller("adaptive-lab")
    kind, cp, cs = c.kernel(DT)
    assert cp.shape == (PARAMS.size,) and cs.shape == (STATE.size,)
    assert EST_PARAMS.size + PARAMS.at("est_gain") == PARAMS.size
    assert make_controller("adaptive-lab-quanser").model == "quanser"
    assert "lqr-kalman" in CONTROLLERS and make_controller("lqr-kalman").rates == "kalman"
    with pytest.raises(ConfigError):
        AdaptiveLabController(model="nope")
    with pytest.raises(ConfigError):
        AdaptiveLabController(p_box=(1.2, 2.0))


# ------------------------------------------------------------------ runs


@pytest.fixture(scope="module")
def lab_runs():
    out = {}
    for preset, name in LAB.items():
        for scenario in (PRESETS[preset], ideal_twin(PRESETS[preset])):
            run = dataclasses.replace(scenario, controller=make_controller(name))
            result = run.run()
            out[scenario.name] = (run, result, result.metrics(run.events()))
    return out


@pytest.mark.parametrize("preset", list(LAB))
def test_lab_preset_targets(lab_runs, preset):
    run, result, m = lab_runs[preset]
    _, twin, mt = lab_runs[f"{preset} (ideal)"]
    assert result.success and twin.success, (result.message, twin.message)
    assert m["sigma_e"] <= 2.0 * mt["sigma_e"]
    assert m["sigma_e"] <= LQR_SIGMA[preset]
    assert m["actuator_saturation"] <= 0.10
    # smooth enough for real motors (issue 26): the tracking-first tuning swung u2 by ±4 N
    assert m["control_variation"] <= 2.0 * LQR_VARIATION[preset]


def test_lqr_variation_is_the_measured_one(lab_runs):
    for preset in LAB:
        run = dataclasses.replace(PRESETS[preset], controller=make_controller("lqr"))
        m = run.run().metrics(run.events())
        assert m["control_variation"] == pytest.approx(LQR_VARIATION[preset], rel=1e-3)


def test_tracking_tuning_is_one_option_away_and_chatters():
    from heli3dof.controllers.adaptive_lab import TRACKING_TUNING

    preset = "quanser-nominal"
    run = dataclasses.replace(
        PRESETS[preset], controller=make_controller(LAB[preset], **TRACKING_TUNING)
    )
    m = run.run().metrics(run.events())
    assert m["control_variation"] > 2.0 * LQR_VARIATION[preset]  # what the default avoids


def test_lyapunov_bounded_on_the_nominal_lab_run(lab_runs):
    run, result, _ = lab_runs["quanser-nominal"]
    v = result.lyapunov()["V"]
    assert np.all(np.isfinite(v)) and v.max() < 3.0 and v[-1] < 1.5


def test_estimates_stay_in_the_projection_box(lab_runs):
    for preset, name in LAB.items():
        _, result, _ = lab_runs[preset]
        g = make_controller(name).absolute_gains()
        for i, key in enumerate(("P_eps_J", "P_eps_G", "P_psi", "P_theta")):
            s = result.signals[key]
            assert s.min() >= g["p_min"][i] - 1e-12 and s.max() <= g["p_max"][i] + 1e-12


def test_estimator_rates_beat_the_sensor_stage_on_the_realistic_run(lab_runs):
    _, result, _ = lab_runs["realistic"]
    s = result.signals
    for i, axis in enumerate(("eps", "psi", "theta")):
        true = result.x[:, 3 + i]
        est = np.sqrt(np.mean((s[f"d{axis}_hat"] - true) ** 2))
        sensor = np.sqrt(np.mean((s[f"y_d{axis}"] - true) ** 2))
        assert est < 0.5 * sensor


@pytest.mark.parametrize(
    "preset", ["nominal", "disturbances", "mass-x2", "mass-half", "initial-conditions", "sine"]
)
def test_keeps_control_on_the_paper_experiments(preset):
    run = dataclasses.replace(PRESETS[preset], controller=make_controller("adaptive-lab"))
    result = run.run()
    assert result.success, result.message


def test_lqr_kalman_runs_and_keeps_control():
    for preset in LAB:
        run = dataclasses.replace(PRESETS[preset], controller=make_controller("lqr-kalman"))
        result = run.run()
        assert result.success, result.message
        assert result.info.controller.name == "lqr-kalman"


GAINS = [("eta", i) for i in range(3)] + [("K", i) for i in range(3)]
GAINS += [("gamma", i) for i in range(4)]
GAINS += [(k, None) for k in ("theta_star_rate", "filter_bandwidth", "pitch_horizon",
                               "feedforward_rate_limit", "min_tilt", "pitch_priority",
                               "priority_bandwidth")]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("key, index", GAINS)
def test_ten_percent_on_each_gain_keeps_control_and_the_lqr_bound(key, index):
    # Measured (tools/gain_margin_adaptive_lab.py): worst σ_e 0.0414 (realistic) and 0.137
    # (quanser-nominal) over every ±10 % change, against lqr's 0.049 and 0.198; worst control
    # variation 1.80 and 1.55 × lqr's.
    for preset, name in LAB.items():
        base = make_controller(name)
        value = getattr(base, key)
        for factor in (0.9, 1.1):
            new = value * factor if index is None else tuple(
                v * factor if j == index else v for j, v in enumerate(value)
            )  # fmt: skip
            run = dataclasses.replace(
                PRESETS[preset], controller=dataclasses.replace(base, **{key: new})
            )
            result = run.run()
            assert result.success, (preset, key, index, factor, result.message)
            m = result.metrics(run.events())
            assert m["sigma_e"] <= LQR_SIGMA[preset], (preset, key)
            assert m["control_variation"] <= 2.0 * LQR_VARIATION[preset], (preset, key)


def test_a_top_heavy_prior_keeps_the_thrust_floor_off(tmp_path):
    # A rig whose body outweighs its counterweight has a negative hover thrust −G/L_a: the
    # floor "off" (−inf · the hover thrust) once became +inf, so v1 was inf from the start.
    plant = dataclasses.replace(PRESETS["quanser-nominal"].plant, M_h=1.55, L_a=0.70)
    prior = tmp_path / "rig.toml"
    prior.write_text("[plant]\n" + "".join(f"{f.name} = {getattr(plant, f.name)!r}\n"
                                           for f in dataclasses.fields(plant)))  # fmt: skip
    c = make_controller("adaptive-lab-quanser", prior=str(prior))
    assert c.nominal.hover_thrust < 0
    assert c.kernel(0.01)[1][PARAMS.at("min_v1")] == -math.inf
    rig = dataclasses.replace(PRESETS["quanser-nominal"], plant=c.nominal, controller=c)
    result = rig.run()
    assert result.success and np.isfinite(result.signals["v1"]).all(), result.message
    floor = dataclasses.replace(c, min_v1_fraction=0.5)  # on: half the (negative) hover thrust
    assert floor.kernel(0.01)[1][PARAMS.at("min_v1")] == 0.5 * c.nominal.hover_thrust

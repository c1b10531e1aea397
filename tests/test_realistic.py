"""Realistic plant and sensors (issue 6): physics and contracts of extensions.py, sensors.py and
their use by the engine, the scenarios, the metrics and the CLI.

Most tests call the compiled pieces directly (``derivatives``, ``rk4_step_extended``,
``apply_stops``, ``actuate``, ``command_rotors``, ``sense``) so that they run in milliseconds;
the closed-loop ones use runs of 2-3 s.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest

from heli3dof import scenario as scenarios
from heli3dof.cli import main
from heli3dof.controllers import AdaptiveController, make_controller
from heli3dof.errors import ConfigError
from heli3dof.model.disturbances import Disturbances, InputTorque, StateJump
from heli3dof.model.extensions import (
    PlantExtensions,
    actuate,
    apply_stops,
    command_rotors,
    derivatives,
    rk4_step_extended,
)
from heli3dof.model.params import QUANSER_THRUST_CONSTANT, HeliParams
from heli3dof.model.sensors import Sensors, sense, sensor_buffers
from heli3dof.sim.engine import AUX_NAMES, Limits, simulate, simulate_batch
from heli3dof.sim.metric_kernels import METRIC_NAMES

P = HeliParams()
PV = P.vector()
NOMINAL = scenarios.PRESETS["nominal"]
REF = NOMINAL.reference
CTRL = AdaptiveController()
FRICTION = dict(viscous=(0.05, 0.05, 0.005), coulomb=(0.01, 0.01, 0.002))
# Active (so rk4_step_extended integrates) but inert here: rotors at rest with zero commands.
INERT = PlantExtensions(rotor_lag=0.03)
# A state that moves on every axis (u = 0 from here: the arm swings under gravity).
Z0 = (0.3, 0.0, 0.2, 0.5, 3.0, 2.0, 0.0, 0.0)


def integrate(ext: PlantExtensions, z0=Z0, h=1e-3, n=3000, cmd=(0.0, 0.0), tau=(0.0, 0.0, 0.0)):
    """(n + 1, 8) states of ``rk4_step_extended`` from z0 with the rotor commands held."""
    z, work, tau = np.array(z0, float), np.empty((5, 8)), np.array(tau, float)
    e = ext.vector()
    out = [z.copy()]
    for _ in range(n):
        rk4_step_extended(z, cmd[0], cmd[1], tau, PV, e, h, work)
        out.append(z.copy())
    return np.array(out)


def energy(Z, gyroscopic: bool) -> np.ndarray:
    """½J_ε ε̇² + ½J_ψ c ψ̇² + ½J_θ θ̇² − G sin ε, c = cos² ε with the gyroscopic terms, else 1."""
    c = np.cos(Z[:, 0]) ** 2 if gyroscopic else 1.0
    kinetic = P.J_eps * Z[:, 3] ** 2 + P.J_psi * c * Z[:, 4] ** 2 + P.J_theta * Z[:, 5] ** 2
    return 0.5 * kinetic - P.G * np.sin(Z[:, 0])


def all_series(r) -> np.ndarray:
    """Everything a run recorded, as one array (for bit-for-bit comparisons)."""
    return np.hstack([r.t[:, None], r.x, r.ref, r.u, *(v[:, None] for v in r.signals.values())])


class Constant:
    """Plain-Python controller holding (u1, u2)."""

    name = "constant"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def __init__(self, u1, u2):
        self.u1, self.u2 = u1, u2

    def init(self, dt):
        return None

    def step(self, t, y, ref, state):
        return (self.u1, self.u2), state, np.array([self.u1, self.u2, 0.0, 0.0])


# ---------------------------------------------------------------- 1. friction


def test_friction_dissipates_energy_with_zero_thrust():
    Z = integrate(PlantExtensions(**FRICTION))
    E = energy(Z, gyroscopic=False)
    # dE/dt = −Σ ω f(ω) ≤ 0; ψ̇ and θ̇ never cross zero (no restoring torque), so every step
    # loses at least ~h b ψ̇² ≈ 1e-5 J, far above RK4's error at h = 1e-3.
    assert np.all(np.diff(E) < 0.0)
    assert E[-1] < E[0] - 0.5  # measured: 5.737 J -> 4.020 J over 3 s
    # Without friction the same integrator conserves it (the decrease is friction's).
    E_free = energy(integrate(INERT), gyroscopic=False)
    assert np.ptp(E_free) < 1e-9 * abs(E_free[0])


def test_viscous_decay_matches_the_exponential():
    b_psi, b_theta = 0.05, 0.005
    Z = integrate(PlantExtensions(viscous=(0.05, b_psi, b_theta)))
    t = np.arange(Z.shape[0]) * 1e-3
    # With u = 0, J ω̇ = −b ω on yaw and pitch: ω(t) = ω0 exp(−b t / J); and the angle
    # θ(t) = θ0 + ω0 J/b (1 − exp(−b t / J)). Measured error ~2e-15 relative.
    for axis, b, J in ((1, b_psi, P.J_psi), (2, b_theta, P.J_theta)):
        decay = np.exp(-b * t / J)
        np.testing.assert_allclose(Z[:, 3 + axis], Z0[3 + axis] * decay, rtol=1e-12, atol=0)
        angle = Z0[axis] + Z0[3 + axis] * J / b * (1.0 - decay)
        np.testing.assert_allclose(Z[:, axis], angle, rtol=0, atol=1e-12)


def test_coulomb_friction_is_the_smoothed_sign():
    ext = PlantExtensions(coulomb=(0.0, 0.0, 0.02), coulomb_velocity=0.01).vector()
    out = np.empty(8)
    for rate in (-1.0, -0.01, 0.0, 0.003, 2.0):
        z = np.array([0.0, 0.0, 0.0, 0.0, 0.0, rate, 0.0, 0.0])
        derivatives(z, 0.0, 0.0, np.zeros(3), PV, ext, out)
        assert out[5] == pytest.approx(-0.02 * math.tanh(rate / 0.01) / P.J_theta, rel=1e-14)


# ---------------------------------------------------------------- 2. gyroscopic terms


def test_gyroscopic_terms_conserve_energy_and_travel_momentum():
    Z = integrate(PlantExtensions(gyroscopic=True))
    E = energy(Z, gyroscopic=True)
    momentum = P.J_psi * np.cos(Z[:, 0]) ** 2 * Z[:, 4]
    # RK4 at h = 1e-3 over 3 s: measured 9e-12 (energy) and 5e-12 (momentum), relative.
    assert np.max(np.abs(E - E[0])) < 1e-8 * abs(E[0])
    assert np.max(np.abs(momentum - momentum[0])) < 1e-8 * abs(momentum[0])
    # The energy without cos² ε is not conserved by these dynamics (the test can tell).
    assert np.ptp(energy(Z, gyroscopic=False)) > 0.1 * abs(E[0])
    # And they change the trajectory: the centrifugal term lifts the arm.
    Z_off = integrate(INERT)
    assert np.max(np.abs(Z[:, :6] - Z_off[:, :6])) > 0.1


def test_gyroscopic_derivatives_by_hand():
    ext = PlantExtensions(gyroscopic=True).vector()
    z = np.array([0.4, 0.1, 0.2, 0.7, -1.3, 0.5, 0.0, 0.0])
    out = np.empty(8)
    u1 = 3.0
    derivatives(z, 0.5 * u1, 0.5 * u1, np.zeros(3), PV, ext, out)
    e, th, de, dp = z[0], z[2], z[3], z[4]
    dd_eps = (P.G * math.cos(e) + P.L_a * math.cos(th) * u1) / P.J_eps
    dd_eps -= P.J_psi / P.J_eps * math.sin(e) * math.cos(e) * dp**2
    dd_psi = P.L_a * math.cos(e) * math.sin(th) * u1 / (P.J_psi * math.cos(e) ** 2)
    dd_psi += 2.0 * math.tan(e) * de * dp
    assert out[3] == pytest.approx(dd_eps, rel=1e-13)
    assert out[4] == pytest.approx(dd_psi, rel=1e-13)


# ---------------------------------------------------------------- 3. rotor lag


def test_rotor_lag_follows_the_first_order_step_response():
    tau_r, h = 0.03, 1e-3
    ext = PlantExtensions(rotor_lag=tau_r).vector()
    z, aux, work = np.zeros(8), np.zeros(3), np.empty((5, 8))
    # Sample 0: the rotors start at the first command (no spin-up from zero).
    front, back = command_rotors(z, 0, 2.0, 0.5, ext, aux)
    assert (front, back) == (1.25, 0.75)
    assert (z[6], z[7]) == (1.25, 0.75) and (aux[0], aux[1], aux[2]) == (1.25, 0.75, 0.0)
    # Sample 1: a step in the command; the applied forces lag behind it.
    front, back = command_rotors(z, 1, 6.0, -1.0, ext, aux)
    assert (front, back) == (2.5, 3.5)
    assert (aux[0], aux[1]) == (1.25, 0.75)  # what acts at the sample's start
    start, target = np.array([1.25, 0.75]), np.array([2.5, 3.5])
    worst = 0.0
    for i in range(1, 201):
        rk4_step_extended(z, front, back, np.zeros(3), PV, ext, h, work)
        exact = start + (target - start) * (1.0 - math.exp(-i * h / tau_r))
        worst = max(worst, np.max(np.abs(z[6:] - exact)))
    assert worst < 1e-7  # RK4 on a linear ODE, h/τ = 1/30: measured 1.1e-8 N
    # The plant feels the lagging forces, not the command.
    out = np.empty(8)
    derivatives(z, front, back, np.zeros(3), PV, ext, out)
    assert out[6] == pytest.approx((front - z[6]) / tau_r, rel=1e-14)
    lagged = P.G * math.cos(z[0]) + P.L_a * math.cos(z[2]) * (z[6] + z[7])
    assert out[3] == pytest.approx(lagged / P.J_eps, rel=1e-13)


def test_rotor_lag_in_the_engine_starts_at_the_first_command():
    r = simulate(P, CTRL, REF, duration=0.5, extensions=PlantExtensions(rotor_lag=0.05))
    f_cmd = 0.5 * (r.u[:, 0] + r.u[:, 1])
    assert r.signals["rotor_front"][0] == f_cmd[0]
    assert np.max(np.abs(r.signals["rotor_front"][1:] - f_cmd[1:])) > 0.1  # lags later


# ---------------------------------------------------------------- 4. motor limits


@pytest.mark.parametrize("volts", [(-24.0, 24.0), (-5.0, 20.0), (0.0, 24.0)])
def test_actuate_clips_each_rotor_to_the_voltage_limits(volts):
    ext = PlantExtensions(thrust_constant=QUANSER_THRUST_CONSTANT, voltage_limits=volts)
    lo, hi = (QUANSER_THRUST_CONSTANT * v for v in volts)
    assert ext.force_limits() == (lo, hi)
    vec = ext.vector()
    rng = np.random.default_rng(1)
    clipped_seen = unclipped_seen = 0
    for u1, u2 in rng.uniform(-8.0, 8.0, (500, 2)):
        front, back, flag = actuate(u1, u2, vec)
        f, b = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        assert (front, back) == (min(max(f, lo), hi), min(max(b, lo), hi))
        outside = not (lo <= f <= hi and lo <= b <= hi)
        assert flag == float(outside)
        clipped_seen += outside
        unclipped_seen += not outside
    assert clipped_seen and unclipped_seen
    # Without a thrust constant the forces are as commanded.
    assert actuate(50.0, -30.0, PlantExtensions().vector()) == (10.0, 40.0, 0.0)


def test_actuator_saturation_metric_in_a_closed_loop_run():
    volts = (-5.0, 20.0)
    lo, hi = (QUANSER_THRUST_CONSTANT * v for v in volts)
    ext = PlantExtensions(thrust_constant=QUANSER_THRUST_CONSTANT, voltage_limits=volts)
    r = simulate(P, CTRL, REF, duration=3.0, extensions=ext)
    assert r.success
    flags = r.signals["actuator_saturated"]
    metric = r.metrics()["actuator_saturation"]
    assert metric == pytest.approx(flags[:-1].mean(), rel=1e-15)
    assert 0.0 < metric < 1.0  # measured 0.933: the test sees both cases
    front, back = r.signals["rotor_front"], r.signals["rotor_back"]
    assert front.min() >= lo and front.max() <= hi and back.min() >= lo and back.max() <= hi
    # No lag: the applied forces are the clipped commands; the flag marks the clipped samples.
    f_cmd, b_cmd = 0.5 * (r.u[:, 0] + r.u[:, 1]), 0.5 * (r.u[:, 0] - r.u[:, 1])
    np.testing.assert_array_equal(front, np.clip(f_cmd, lo, hi))
    np.testing.assert_array_equal(back, np.clip(b_cmd, lo, hi))
    outside = (f_cmd < lo) | (f_cmd > hi) | (b_cmd < lo) | (b_cmd > hi)
    np.testing.assert_array_equal(flags, outside.astype(float))
    # The batch engine computes the same metric.
    batch = simulate_batch([P], CTRL, REF, duration=3.0, extensions=ext, parallel=False)
    assert batch.metrics[0, METRIC_NAMES.index("actuator_saturation")] == metric


# ---------------------------------------------------------------- 5. joint stops

STOPS = dict(roll_stops=(-0.554, 0.554), pitch_stops=(-0.5585, 0.5585))
#: Limits that let a run rest on a stop (by default a second on a stop is lost control) and
#: drift from its reference (the open-loop pushes below spin the arm in yaw).
RESTING = Limits(max_stop_time=math.inf, max_error=math.inf)


def test_stops_hold_the_angles_while_the_rotors_push_into_them():
    # u1 = 20 N lifts the arm into its upper stop, u2 = 2 N tilts pitch into its stop
    # (θ̈ = L_h u2 / J_θ ≈ 7.5 rad/s²); without stops the roll angle passes π/2 at 0.58 s.
    push = Constant(20.0, 2.0)
    free = simulate(P, push, REF, duration=3.0)
    assert not free.success
    r = simulate(P, push, REF, duration=3.0, extensions=PlantExtensions(**STOPS), limits=RESTING)
    assert r.success and r.t.size == 301
    assert r.x[:, 0].max() == 0.554 and r.x[:, 2].max() == 0.5585
    assert np.mean(r.x[:, 0] == 0.554) > 0.5 and np.mean(r.x[:, 2] == 0.5585) > 0.5
    # Restitution 0: at the stop the rate is zeroed after every substep.
    assert np.all(r.x[r.x[:, 2] == 0.5585, 5] == 0.0)


def test_stops_hold_against_input_torques_in_the_compiled_loop():
    torques = Disturbances(
        torques=(InputTorque("eps", -30.0, start=0.5), InputTorque("theta", -5.0, start=1.0))
    )
    free = simulate(P, CTRL, REF, duration=3.0, disturbances=torques)
    assert not free.success
    r = simulate(
        P, CTRL, REF, duration=3.0, disturbances=torques, extensions=PlantExtensions(**STOPS),
        limits=RESTING,
    )  # fmt: skip
    assert r.success and r.t.size == 301
    assert r.x[:, 0].min() == -0.554 and r.x[:, 2].min() == -0.5585
    assert r.x[:, 0].max() <= 0.554 and r.x[:, 2].max() <= 0.5585
    assert np.mean(r.x[:, 0] == -0.554) > 0.5  # held at the stop for most of the run


def test_resting_on_a_stop_longer_than_the_limit_is_lost_control():
    # The rotors push the arm onto its upper roll stop (and the pitch onto its stop): held
    # there for the limit's time, the run is lost, and says where and since when.
    push = Constant(20.0, 2.0)
    ext = PlantExtensions(**STOPS)
    held = simulate(P, push, REF, duration=3.0, extensions=ext, limits=RESTING)
    on_roll = np.flatnonzero(held.x[:, 0] == 0.554)
    first = on_roll[0]
    assert np.all(np.diff(on_roll) == 1)  # it stays there
    drift = Limits(max_error=math.inf)  # the stop rule alone
    r = simulate(P, push, REF, duration=3.0, extensions=ext, limits=drift)
    assert not r.success and r.t.size == first + 100
    assert r.message == f"held at the roll stop for 1 s from t = {first * 0.01:.2f} s"
    limits = Limits(max_error=math.inf, max_stop_time=0.5)
    half = simulate(P, push, REF, duration=3.0, extensions=ext, limits=limits)
    assert half.t.size == first + 50 and "for 0.5 s" in half.message
    np.testing.assert_array_equal(half.x, held.x[: first + 50])


def test_a_state_jump_into_a_stop_is_held_at_the_stop():
    """A 1 rad pitch jump against a stop: the joint holds the angle at the stop."""
    jump = Disturbances(jumps=(StateJump(0.5, "theta", 1.0),))
    r = simulate(P, PID, REF, duration=1.0, disturbances=jump,
                 extensions=PlantExtensions(**STOPS))  # fmt: skip
    assert r.success
    assert r.x[:, 2].max() <= 0.5585
    assert r.signals["y_theta"].max() <= 0.5585


@pytest.mark.parametrize("restitution", [0.0, 0.4, 1.0])
def test_apply_stops_puts_the_angle_back_and_reverses_the_outward_rate(restitution):
    ext = PlantExtensions(**STOPS, restitution=restitution).vector()
    cases = [  # (z before, z after)
        ((0.6, 5.0, 0.0, 2.0, 1.0, 0.0), (0.554, 5.0, 0.0, -restitution * 2.0, 1.0, 0.0)),
        ((-0.6, 0, -0.7, -2.0, 0, -3.0), (-0.554, 0, -0.5585, restitution * 2, 0, restitution * 3)),
        ((0.0, 0.0, 0.6, 0.0, 0.0, -1.0), (0.0, 0.0, 0.5585, 0.0, 0.0, -1.0)),  # moving inward
        ((0.5, 0.0, -0.5, 3.0, 0.0, -3.0), (0.5, 0.0, -0.5, 3.0, 0.0, -3.0)),  # inside
    ]
    for before, after in cases:
        z = np.array([*before, 1.0, 1.0])
        apply_stops(z, ext)
        np.testing.assert_array_equal(z, [*after, 1.0, 1.0])
    # Pitch without stops: nothing happens to it.
    z = np.array([0.0, 0.0, 1.2, 0.0, 0.0, 4.0, 0.0, 0.0])
    apply_stops(z, PlantExtensions(roll_stops=(-0.5, 0.5), restitution=restitution).vector())
    assert z[2] == 1.2 and z[5] == 4.0


# ---------------------------------------------------------------- 6-8. sensors


def measure(sensors: Sensors, y, k=0, noise=None, dt=0.01):
    """What ``sense`` makes of one true state y (fresh buffers)."""
    sens = sensors.vector(dt)
    est, line = sensor_buffers(sens)
    y = np.array(y, float)
    sense(y, k, sens, np.zeros((1, 3)) if noise is None else noise, est, line, dt)
    return y


def test_quantisation_error_is_at_most_half_a_count():
    counts = (4096, 8192, 1000)
    sensors = Sensors(counts_per_rev=counts)
    q = np.array([2 * math.pi / c for c in counts])
    rng = np.random.default_rng(3)
    worst = np.zeros(3)
    for _ in range(2000):
        true = np.concatenate([rng.uniform(-1.5, 1.5, 3) * (1, 4, 1), rng.uniform(-3, 3, 3)])
        y = measure(sensors, true)
        error = np.abs(y[:3] - true[:3])
        assert np.all(error <= math.pi / np.array(counts) + 1e-15)
        multiples = y[:3] / q
        assert np.all(np.abs(multiples - np.round(multiples)) < 1e-9)
        assert np.array_equal(y[3:], true[3:])  # rates "exact": the true ones
        worst = np.maximum(worst, error)
    assert np.all(worst > 0.99 * q / 2)  # the bound is reached: the quantum is not finer


def test_noise_is_seeded_and_has_the_configured_std():
    std = np.array([1e-3, 2e-3, 5e-4])
    sensors = Sensors(noise_std=tuple(std))
    n = 20000
    noise = sensors.noise(n, seed=11)
    sens = sensors.vector(0.01)
    est, line = sensor_buffers(sens)
    true = np.array([0.1, -0.2, 0.05, 0.0, 0.0, 0.0])
    errors = np.empty((n, 3))
    for k in range(n):
        y = true.copy()
        sense(y, k, sens, noise, est, line, 0.01)
        errors[k] = y[:3] - true[:3]
    # Sample std of n Gaussian draws: relative standard error 1/√(2n) = 0.5 %; allow 3 %.
    np.testing.assert_allclose(errors.std(axis=0), std, rtol=0.03)
    assert np.all(np.abs(errors.mean(axis=0)) < 5 * std / math.sqrt(n))
    assert np.max(np.abs(np.corrcoef(errors.T) - np.eye(3))) < 0.05  # independent axes
    assert np.array_equal(noise, sensors.noise(n, seed=11))
    assert not np.array_equal(noise, sensors.noise(n, seed=12))


NOISY = Sensors(noise_std=(1e-3, 2e-3, 5e-4))
# The PID baseline keeps control under this noise (the paper's adaptive controller loses pitch
# within 2 s at 1e-3 rad), so the runs compare over their full length.
PID = make_controller("pid")


@pytest.fixture(scope="module")
def noisy_runs():
    return {s: simulate(P, PID, REF, duration=2.0, sensors=NOISY, seed=s) for s in (3, 4)}


def test_noise_in_a_run_is_reproducible_by_seed(noisy_runs):
    assert all(r.success for r in noisy_runs.values())
    again = simulate(P, PID, REF, duration=2.0, sensors=NOISY, seed=3)
    np.testing.assert_array_equal(all_series(again), all_series(noisy_runs[3]))
    assert not np.array_equal(noisy_runs[3].x, noisy_runs[4].x)
    # The controller saw the true angle plus exactly the seed's noise table.
    for s, r in noisy_runs.items():
        noise = NOISY.noise(r.t.size, s)
        for a, name in enumerate(("y_eps", "y_psi", "y_theta")):
            np.testing.assert_array_equal(r.signals[name], r.x[:, a] + noise[:, a])


def test_batch_with_seeds_equals_single_runs(noisy_runs):
    b = simulate_batch(
        [P, P], PID, REF, duration=2.0, sensors=NOISY, seeds=[3, 4], keep_series=True,
        parallel=False,
    )  # fmt: skip
    assert b.success.all()
    for i, s in enumerate((3, 4)):
        r = noisy_runs[s]
        np.testing.assert_array_equal(b.x[i], r.x)
        np.testing.assert_array_equal(b.u[i], r.u)
        np.testing.assert_array_equal(b.aux[i], np.column_stack([r.signals[n] for n in AUX_NAMES]))
        m = r.metrics()
        np.testing.assert_array_equal(b.metrics[i], [m[name] for name in METRIC_NAMES])


def test_delay_shifts_the_measured_angles_by_whole_samples():
    d, counts = 3, (4096, 8192, 4096)
    sensors = Sensors(counts_per_rev=counts, delay=d)
    # 1 s: with 3 samples of delay the paper preset's yaw error passes π/2 at 1.13 s (measured).
    r = simulate(P, CTRL, REF, duration=1.0, x0=(0.1, 0.2, -0.05, 0, 0, 0), sensors=sensors)
    assert r.success
    for a, name in enumerate(("y_eps", "y_psi", "y_theta")):
        q = 2 * math.pi / counts[a]
        quantised = q * np.floor(r.x[:, a] / q + 0.5)
        seen = r.signals[name]
        np.testing.assert_array_equal(seen[d:], quantised[:-d])
        np.testing.assert_array_equal(seen[:d], np.full(d, quantised[0]))
    q = 2 * math.pi / counts[0]
    assert not np.array_equal(r.signals["y_eps"], q * np.floor(r.x[:, 0] / q + 0.5))
    # exact rates are delayed with the angles: the controller sees one sensor sample
    for a, name in enumerate(("y_deps", "y_dpsi", "y_dtheta")):
        np.testing.assert_array_equal(r.signals[name][d:], r.x[:-d, 3 + a])


# ---------------------------------------------------------------- 9. rate estimators

A_SINE, W_SINE, DT = 0.3, 2.0, 0.01
Q4096 = 2 * math.pi / 4096


def sine_rate_errors(sensors: Sensors, n=1000):
    """Times and rate-estimate errors of ``sense`` on ε = A sin ωt sampled at DT."""
    sens = sensors.vector(DT)
    est, line = sensor_buffers(sens)
    noise = np.zeros((1, 3))
    t = np.arange(n) * DT
    errors = np.empty(n)
    for k in range(n):
        rate = A_SINE * W_SINE * math.cos(W_SINE * t[k])
        y = np.array([A_SINE * math.sin(W_SINE * t[k]), 0.0, 0.0, rate, 0.0, 0.0])
        sense(y, k, sens, noise, est, line, DT)
        errors[k] = y[3] - rate
    return t, errors


def linear_filter_bounds(m_matrix, gain, output):
    """For a rate estimate x_k = M x_{k−1} + K m_k, r_k = c·x_k: the steady-state error
    amplitude A |H(e^{jωT}) − jω| on the sine, and the l1 norm Σ|c M^i K| of its impulse
    response (the worst-case gain from bounded measurement errors, e.g. quantisation)."""
    zinv = np.exp(-1j * W_SINE * DT)
    h = output @ np.linalg.solve(np.eye(len(gain)) - m_matrix * zinv, gain)
    lag = A_SINE * abs(h - 1j * W_SINE)
    l1, v = 0.0, np.array(gain, float)
    for _ in range(5000):
        l1 += abs(output @ v)
        v = m_matrix @ v
    return lag, l1


def difference_bounds(bandwidth):
    # r_k = (1 − α) r_{k−1} + (α/T)(m_k − m_{k−1}) as a 2-state filter [r, m_{k−1}].
    a = 1.0 - math.exp(-bandwidth * DT)
    M = np.array([[1.0 - a, -a / DT], [0.0, 0.0]])
    return linear_filter_bounds(M, np.array([a / DT, 1.0]), np.array([1.0, 0.0]))


def kalman_bounds(sensors):
    K = sensors.kalman_gains(DT)[0]
    M = (np.eye(2) - np.outer(K, [1.0, 0.0])) @ np.array([[1.0, DT], [0.0, 1.0]])
    return linear_filter_bounds(M, K, np.array([0.0, 1.0]))


def test_difference_bounds_are_the_filters_phase_lag():
    lag, l1 = difference_bounds(60.0)
    # Lag bound ≈ A ω² × (filter delay (1 − α)/α T + half a sample T/2) = 0.0206 rad/s; the
    # l1 norm of (α/T)(1 − z⁻¹)/(1 − (1 − α) z⁻¹) is 2α/T.
    a = 1.0 - math.exp(-60.0 * DT)
    assert lag == pytest.approx(A_SINE * W_SINE**2 * ((1 - a) / a * DT + DT / 2), rel=1e-2)
    assert lag < A_SINE * W_SINE * (W_SINE / 60.0) * 1.3  # about the continuous ω/bandwidth
    assert l1 == pytest.approx(2 * a / DT, rel=1e-12)


@pytest.mark.parametrize("counts", [0, 4096])
def test_difference_rate_error_on_a_sine(counts):
    t, e = sine_rate_errors(Sensors(counts_per_rev=(counts, 0, 0), rates="difference",
                                    bandwidth=60.0))  # fmt: skip
    lag, l1 = difference_bounds(60.0)
    worst = np.max(np.abs(e[t >= 2.0]))  # transient (1 − α)^200 ~ 1e-52: gone
    if counts == 0:  # the linear filter's steady state: the bound is the error (0.02059)
        assert 0.999 * lag <= worst <= lag * (1 + 1e-6)
    else:  # + quantisation (≤ q/2) through the filter: 0.0206 + 90.2 · 7.7e-4 = 0.090
        assert worst <= lag + l1 * Q4096 / 2  # measured 0.076
        assert worst > lag  # quantisation shows
    assert np.abs(e[0]) == pytest.approx(A_SINE * W_SINE)  # first sample: rate 0


@pytest.mark.parametrize("counts", [0, 4096])
def test_kalman_rate_error_on_a_sine(counts):
    sensors = Sensors(counts_per_rev=(counts, 0, 0), rates="kalman", kalman_accel_psd=50.0)
    t, e = sine_rate_errors(sensors)
    lag, l1 = kalman_bounds(sensors)
    worst = np.max(np.abs(e[t >= 2.0]))  # filter poles |z| < 0.27: the transient is gone
    if counts == 0:  # exact angles: the steady-state error of the linear filter, 0.00346
        assert lag < 0.004
        assert 0.999 * lag <= worst <= lag * (1 + 1e-6)
    else:  # bound 0.0037 + 318 · q/2 = 0.247, measured 0.225
        assert worst <= lag + l1 * Q4096 / 2


@pytest.mark.parametrize("counts", [0, 4096])
def test_levant_differentiator_converges_on_a_sine(counts):
    gain = 5.0  # L ≥ |ε''| = A ω² = 1.2 rad/s²: the differentiator's condition
    sensors = Sensors(counts_per_rev=(counts, 0, 0), rates="levant", levant_gain=gain)
    t, e = sine_rate_errors(sensors)
    # Levant (1998): in discrete time the rate error is O(L T) with exact samples and
    # O(√(L ε)) with measurement errors |ε| ≤ q/2; the constants are measured: 1.94 L T
    # (0.097 rad/s) exact, 0.128 rad/s with 4096 counts (= 0.097 + 0.49 √(L q/2)).
    bound = 2.5 * gain * DT + (math.sqrt(gain * Q4096 / 2) if counts else 0.0)
    assert np.abs(e[0]) == pytest.approx(A_SINE * W_SINE)  # starts at rate 0
    converged = np.flatnonzero(np.abs(e) > bound)[-1] + 1  # from here on within the bound
    assert t[converged] < 0.5  # finite-time convergence; measured 0.14 s exact, 0.08 s quantised
    assert np.max(np.abs(e[t >= 2.0])) <= bound


# ---------------------------------------------------------------- 10. all off = ideal


@pytest.fixture(scope="module")
def ideal_run():
    return simulate(P, CTRL, REF, duration=3.0)


def test_extensions_and_sensors_off_give_the_ideal_run_bit_for_bit(ideal_run):
    # Every parameter set except those that switch an extension on: still the ideal plant.
    ext = PlantExtensions(coulomb_velocity=0.5, voltage_limits=(-1.0, 1.0), restitution=0.7)
    sensors = Sensors(bandwidth=5.0, levant_gain=1.0, kalman_accel_psd=1.0)
    assert not ext.active and not sensors.active
    r = simulate(P, CTRL, REF, duration=3.0, extensions=ext, sensors=sensors, seed=99)
    np.testing.assert_array_equal(all_series(r), all_series(ideal_run))
    assert not set(AUX_NAMES) & set(r.signals)  # the ideal run records no sensor signals
    # The same through a scenario file that spells the defaults out.
    toml = """
    [extensions]
    viscous = [0.0, 0.0, 0.0]
    coulomb = [0.0, 0.0, 0.0]
    rotor_lag = 0.0
    gyroscopic = false
    [sensors]
    counts_per_rev = [0, 0, 0]
    noise_std = [0.0, 0.0, 0.0]
    delay = 0
    rates = "exact"
    """
    s = scenarios.from_dict(tomllib.loads(toml) | {"base": "nominal", "duration": 3.0})
    np.testing.assert_array_equal(all_series(s.run()), all_series(ideal_run))


def test_extended_integrator_with_nothing_acting_matches_the_ideal_one(ideal_run):
    # Stops at ±1.5 rad never bind here (|ε|, |θ| < 0.6), but make the extension active:
    # the engine then integrates with rk4_step_extended (plain RK4 on 8 states) instead of
    # plant.rk4_step (RK4 specialised for Eq. 1): same method, different rounding.
    ext = PlantExtensions(roll_stops=(-1.5, 1.5), pitch_stops=(-1.5, 1.5))
    assert ext.active
    r = simulate(P, CTRL, REF, duration=3.0, extensions=ext)
    assert r.success and np.max(np.abs(r.x[:, [0, 2]])) < 1.0
    assert set(AUX_NAMES) <= set(r.signals)
    diff = np.max(np.abs(r.x - ideal_run.x))
    assert diff < 1e-9  # measured 5e-14 over 3 s of closed loop (u: 1.2e-12)
    np.testing.assert_allclose(r.u, ideal_run.u, rtol=0, atol=1e-8)


# ---------------------------------------------------------------- 11. validation


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"viscous": (-0.1, 0.0, 0.0)}, r"extensions\.viscous\[0\] must be >= 0"),
        ({"viscous": (0.1, 0.1)}, r"extensions\.viscous needs 3 numbers"),
        ({"coulomb": (0.0, "a", 0.0)}, r"extensions\.coulomb\[1\] must be a number"),
        ({"coulomb_velocity": 0.0}, r"extensions\.coulomb_velocity must be > 0"),
        ({"rotor_lag": -0.01}, r"extensions\.rotor_lag must be >= 0"),
        ({"rotor_lag": math.nan}, r"extensions\.rotor_lag must be a finite number"),
        ({"thrust_constant": 0.0}, r"extensions\.thrust_constant must be > 0"),
        ({"voltage_limits": (24.0, -24.0)}, r"extensions\.voltage_limits needs low < high"),
        ({"roll_stops": (-2.0, 0.5)}, r"extensions\.roll_stops must be \(low, high\)"),
        ({"pitch_stops": (0.3, 0.1)}, r"extensions\.pitch_stops must be \(low, high\)"),
        ({"pitch_stops": 0.5}, r"extensions\.pitch_stops must be a list"),
        ({"restitution": 1.5}, r"extensions\.restitution must be in \[0, 1\]"),
        ({"gyroscopic": 1}, r"extensions\.gyroscopic must be true or false"),
    ],
)
def test_bad_plant_extensions_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PlantExtensions(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"counts_per_rev": (4096, 4096)}, r"sensors\.counts_per_rev needs 3 integers"),
        ({"counts_per_rev": (-1, 0, 0)}, r"sensors\.counts_per_rev\[0\] must be an integer"),
        ({"counts_per_rev": (0, 4096.5, 0)}, r"sensors\.counts_per_rev\[1\] must be an integer"),
        ({"noise_std": (0.0, 0.0, -1e-3)}, r"sensors\.noise_std\[2\] must be >= 0"),
        ({"delay": -1}, r"sensors\.delay must be an integer >= 0"),
        ({"delay": 1.5}, r"sensors\.delay must be an integer"),
        ({"rates": "euler"}, r"sensors\.rates 'euler' is not valid; valid: \['exact'"),
        ({"bandwidth": 0.0}, r"sensors\.bandwidth must be > 0"),
        ({"levant_gain": -1.0}, r"sensors\.levant_gain must be > 0"),
        ({"kalman_accel_psd": math.inf}, r"sensors\.kalman_accel_psd must be a finite"),
    ],
)
def test_bad_sensors_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Sensors(**kwargs)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"extensions": {"friction": 0.1}}, r"unknown key\(s\) \['friction'\] in \[extensions\]"),
        ({"sensors": {"resolution": 4096}}, r"unknown key\(s\) \['resolution'\] in \[sensors\]"),
        ({"extensions": {"viscous": [-1.0, 0.0, 0.0]}}, r"\[extensions\]: extensions\.viscous"),
        ({"sensors": {"rates": "magic"}}, r"\[sensors\]: sensors\.rates 'magic'"),
        ({"extensions": 3}, r"\[extensions\] must be a table"),
        *(
            ({key: 0}, rf"\[{key}\] must be a table")  # a TypeError for the controller once
            for key in ("controller", "plant", "reference", "disturbances", "limits", "sensors")
        ),
    ],
)
def test_bad_scenario_sections_are_config_errors(data, match):
    with pytest.raises(ConfigError, match=match):
        scenarios.from_dict(data)


def test_a_negative_seed_is_a_config_error():
    with pytest.raises(ConfigError, match="seed"):
        simulate(P, PID, REF, duration=0.1, sensors=NOISY, seed=-1)


def test_scenario_sections_override_single_fields():
    s = scenarios.from_dict(
        {"base": "realistic", "extensions": {"rotor_lag": 0.1}, "sensors": {"delay": 2}}
    )
    base = scenarios.PRESETS["realistic"]
    assert s.extensions == dataclasses.replace(base.extensions, rotor_lag=0.1)
    assert s.sensors == dataclasses.replace(base.sensors, delay=2)


# ---------------------------------------------------------------- 12. presets, CLI, paths


@pytest.mark.parametrize("name", ["quanser-nominal", "realistic"])
def test_realistic_presets_run_from_the_cli(name, capsys):
    # The paper's controller loses control on quanser-nominal: exit status 3, not 0.
    status = main(["run", name, "--json"])
    out = json.loads(capsys.readouterr().out)
    scenario = scenarios.PRESETS[name]
    assert scenario.extensions.active and scenario.sensors.active
    r = scenario.run()
    assert status == (0 if r.success else 3)
    saturation = out["metrics"]["actuator_saturation"]
    assert saturation == r.metrics()["actuator_saturation"]
    assert saturation == pytest.approx(r.signals["actuator_saturated"][:-1].mean(), rel=1e-15)
    assert out["success"] == r.success
    if scenario.extensions.thrust_constant is None:  # no motor limits: never clipped
        assert saturation == 0.0
    else:
        lo, hi = scenario.extensions.force_limits()
        for rotor in ("rotor_front", "rotor_back"):
            assert lo <= r.signals[rotor].min() and r.signals[rotor].max() <= hi


def test_python_path_equals_the_compiled_path_on_a_realistic_run():
    s = dataclasses.replace(scenarios.PRESETS["realistic"], duration=2.0, seed=5)
    compiled, python = s.run(), s.run(python=True)
    assert set(compiled.signals) == set(python.signals)
    np.testing.assert_array_equal(all_series(python), all_series(compiled))
    assert compiled.success == python.success and compiled.message == python.message


def test_integral_floats_are_integers():
    """Sweeps draw numbers as floats: an integral one is accepted as the integer."""
    assert Sensors(counts_per_rev=(0, 4096.0, 0), delay=2.0) == Sensors(
        counts_per_rev=(0, 4096, 0), delay=2
    )


@pytest.mark.parametrize("counts, sigma", [(0, 1e-3), (4096, 0.0), (4096, 5e-4)])
def test_kalman_gains_are_the_limit_of_the_covariance_recursion(counts, sigma):
    """The steady-state gains (DARE) equal those the time-varying Kalman filter of the
    constant-velocity model converges to, iterated here from its textbook recursion."""
    s = Sensors(counts_per_rev=(counts,) * 3, noise_std=(sigma,) * 3, rates="kalman")
    dt, q = DT, s.kalman_accel_psd
    a = np.array([[1.0, dt], [0.0, 1.0]])
    qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    quantum = 2 * np.pi / counts if counts else 0.0
    r = quantum**2 / 12 + sigma**2
    p = np.eye(2)
    for _ in range(5000):
        prior = a @ p @ a.T + qm
        gain = prior[:, 0] / (prior[0, 0] + r)
        p = (np.eye(2) - np.outer(gain, [1.0, 0.0])) @ prior
    np.testing.assert_allclose(s.kalman_gains(dt)[0], gain, rtol=1e-9)

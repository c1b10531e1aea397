"""The sampled-data engine: accuracy, the three execution paths, batches, disturbances, failures."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from heli3dof import scenario as scenarios
from heli3dof.controllers import AdaptiveController
from heli3dof.errors import ConfigError
from heli3dof.model.disturbances import Disturbances, InputTorque, MeasurementOffset, StateJump
from heli3dof.model.params import HeliParams
from heli3dof.model.references import Reference, Steps
from heli3dof.sim.engine import Limits, simulate, simulate_batch
from heli3dof.sim.metric_kernels import METRIC_NAMES

P = HeliParams()
NOMINAL = scenarios.PRESETS["nominal"]
NOMINAL_3S = dataclasses.replace(NOMINAL, duration=3.0)


@pytest.fixture(scope="module")
def nominal_3s():
    return NOMINAL_3S.run()


def series(r):
    """Everything a run recorded, as one array."""
    return np.hstack([r.t[:, None], r.x, r.ref, r.u, *(v[:, None] for v in r.signals.values())])


class Constant:
    """Plain-Python controller holding (u1, u2); records what the engine hands it."""

    name = "constant"
    signal_names = ("v1", "v2", "theta_star", "saturated", "calls", "t", "psi_seen", "psi_ref")

    def __init__(self, u1, u2=0.0, nan_after=math.inf):
        self.u1, self.u2, self.nan_after = u1, u2, nan_after

    def init(self, dt):
        return 0

    def step(self, t, y, ref, state):
        u1 = math.nan if t >= self.nan_after else self.u1
        signals = np.array([u1, 0.0, 0.0, 0.0, state, t, y[1], ref[1]])
        return (u1, self.u2), state + 1, signals


# ---------------------------------------------------------------- accuracy


def test_engine_matches_solve_ivp_with_the_recorded_inputs_held(nominal_3s):
    r = nominal_3s
    assert r.success and r.t.size == 301

    def f(t, x, u1, u2):  # Eq. 1 written out
        e, _, th, de, dp, dth = x
        return [
            de, dp, dth,
            (P.G * math.cos(e) + P.L_a * math.cos(th) * u1) / P.J_eps,
            P.L_a * math.cos(e) * math.sin(th) * u1 / P.J_psi,
            P.L_h * u2 / P.J_theta,
        ]  # fmt: skip

    x = r.x[0].copy()
    worst_angle = worst_rate = 0.0
    for k in range(r.t.size - 1):  # one continuous trajectory from x0, u held over each sample
        sol = solve_ivp(
            f, (r.t[k], r.t[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-12, args=tuple(r.u[k])
        )
        x = sol.y[:, -1]
        worst_angle = max(worst_angle, np.abs(x[:3] - r.x[k + 1, :3]).max())
        worst_rate = max(worst_rate, np.abs(x[3:] - r.x[k + 1, 3:]).max())
    # Measured 2.8e-12 rad and 2.3e-12 rad/s (RK4, 10 substeps of 1 ms).
    assert worst_angle < 1e-8 and worst_rate < 1e-8
    assert np.abs(r.x[:, 1]).max() > 0.3  # the run actually moved (ψ step at 1 s)


def test_time_grid_and_reference_rows(nominal_3s):
    r = nominal_3s
    np.testing.assert_array_equal(r.t, np.arange(301) * 0.01)
    np.testing.assert_array_equal(r.ref, NOMINAL.reference.sample(r.t))
    np.testing.assert_array_equal(r.x[0], 0.0)
    assert r.dt == 0.01 and r.t_fail is None and r.message == "completed"


# ---------------------------------------------------------------- the three execution paths

CASES_SCRIPT = textwrap.dedent(
    """
    import dataclasses
    import math
    import numpy as np
    from heli3dof import scenario as scenarios
    from heli3dof.sim.engine import Limits
    from heli3dof.controllers import AdaptiveController
    from heli3dof.model.disturbances import Disturbances, InputTorque, MeasurementOffset, StateJump

    def cases():
        p = scenarios.PRESETS
        mixed = Disturbances(
            jumps=(StateJump(1.2, "theta", 0.3),),
            torques=(InputTorque("eps", 0.5, start=0.5, end=1.5),),
            offsets=(MeasurementOffset("psi", 0.1, start=2.0, end=2.5),),
        )
        filt = AdaptiveController(theta_derivative="filter", saturation="inputs")
        return [
            dataclasses.replace(p["nominal"], duration=3.0),
            dataclasses.replace(p["nominal"], duration=3.0, controller=filt, disturbances=mixed),
            p["disturbances"],  # loses control at 4.13 s
            dataclasses.replace(
                p["initial-conditions"], substeps=1,
                controller=AdaptiveController(theta_derivative="zero", saturation="none"),
            ),
            # the extended plant and every sensor stage (noise, encoders, delay, estimator); the
            # paper preset's pitch error passes π/2 at 0.02 s there, so that rule is off
            dataclasses.replace(p["realistic"], duration=2.0, seed=4,
                                limits=Limits(max_error=math.inf)),
            dataclasses.replace(p["quanser-nominal"], duration=2.0),
        ]

    def record(r):
        cols = [r.t[:, None], r.x, r.ref, r.u, *(v[:, None] for v in r.signals.values())]
        return np.hstack(cols)
    """
)


def _cases():
    namespace: dict = {}
    exec(CASES_SCRIPT, namespace)
    return namespace["cases"](), namespace["record"]


@pytest.mark.slow
def test_compiled_run_is_bit_identical_to_numba_disable_jit(tmp_path):
    out = tmp_path / "nojit.npz"
    script = CASES_SCRIPT + textwrap.dedent(
        f"""
        import numba
        assert numba.config.DISABLE_JIT
        results = [s.run() for s in cases()]
        np.savez({str(out)!r}, *[record(r) for r in results],
                 messages=np.array([r.message for r in results]))
        """
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    subprocess.run([sys.executable, "-c", script], env=env, check=True, timeout=120)
    cases, record = _cases()
    compiled = [s.run() for s in cases]
    with np.load(out) as nojit:
        assert list(nojit["messages"]) == [r.message for r in compiled]
        for i, r in enumerate(compiled):
            assert np.array_equal(nojit[f"arr_{i}"], record(r)), cases[i].name
    assert [r.success for r in compiled] == [True, False, False, True, True, True]


def test_python_protocol_path_is_bit_identical_to_the_compiled_path():
    cases, record = _cases()
    for s in cases:
        compiled, python = s.run(), s.run(python=True)
        assert np.array_equal(record(compiled), record(python)), s.name
        assert compiled.message == python.message


def test_same_scenario_twice_gives_identical_arrays(nominal_3s):
    again = NOMINAL_3S.run()
    assert np.array_equal(series(again), series(nominal_3s))
    assert again.signals.keys() == nominal_3s.signals.keys()


@pytest.mark.slow
def test_compiled_loop_is_served_from_the_disk_cache(nominal_3s):
    # This process compiled (or loaded) and cached the loop (fixture); a second process must load
    # it instead of compiling again. Regression: when _loop took the step function as an
    # argument, numba keyed the entry on that dispatcher object, no process ever hit the cache,
    # each appended an index entry, and after ~22 processes every simulate() failed with
    # ReferenceError ('underlying object has vanished').
    script = textwrap.dedent(
        """
        import dataclasses
        from heli3dof.sim import kernels
        from heli3dof import scenario as scenarios
        dataclasses.replace(scenarios.PRESETS["nominal"], duration=0.05).run()
        nominal = scenarios.PRESETS["nominal"]
        loop = kernels.loop_for(nominal.controller.kind, nominal.extensions.active)
        print(sum(loop.stats.cache_hits.values()))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120
    )
    assert int(done.stdout.split()[-1]) >= 1


@pytest.mark.slow
def test_batch_kernels_are_served_from_the_disk_cache():
    # The batch kernels are closures specialised on the controller kind; a dispatcher among a
    # closure's variables pickles with a random id, which changes numba's cache key in every
    # process: each process compiled the batch again. The second process must only load it.
    script = textwrap.dedent(
        """
        from heli3dof.scenario import PRESETS
        from heli3dof.sim import engine, kernels, lanes
        s = PRESETS["nominal"]
        for method, module in (("scalar", kernels), ("lanes", lanes)):
            engine.simulate_batch([s.plant] * 2, s.controller, s.reference, duration=0.05,
                                  method=method, parallel=False)
            b = module.batch_for(s.controller.kind, False)
            print(sum(b.stats.cache_hits.values()), sum(b.stats.cache_misses.values()))
        """
    )
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, check=True,
            timeout=300,
        )  # fmt: skip
    assert [int(v) for v in done.stdout.split()] == [1, 0, 1, 0]  # scalar, lanes: hit, miss


# ---------------------------------------------------------------- plain-Python controllers


def test_python_controller_protocol_and_hover():
    ref = Reference(psi=(Steps(times=(0.5,), levels=(0.3,)),))
    r = simulate(P, Constant(P.hover_thrust), ref, duration=2.0)
    assert r.success and r.t.size == 201
    # u1 = −G/L_a at ε = θ = 0 is an equilibrium: the helicopter stays at rest.
    assert np.abs(r.x).max() < 1e-12
    # The engine threads the returned state back and hands over t_k, y_k and the reference row.
    np.testing.assert_array_equal(r.signals["calls"], np.arange(201))
    np.testing.assert_array_equal(r.signals["t"], r.t)
    np.testing.assert_array_equal(r.signals["psi_seen"], r.x[:, 1])
    np.testing.assert_array_equal(r.signals["psi_ref"], ref.sample(r.t)[:, 1])
    np.testing.assert_array_equal(r.u, np.tile([P.hover_thrust, 0.0], (201, 1)))
    assert "V" not in r.signals  # no lyapunov() on this controller


def test_controller_nan_is_reported_not_raised():
    r = simulate(P, Constant(P.hover_thrust, nan_after=0.5), Reference(), duration=2.0)
    assert not r.success
    assert r.message == "controller output became non-finite at t = 0.50 s"
    assert r.t_fail == pytest.approx(0.5) and r.t.size == 50
    assert np.all(np.isfinite(r.x)) and np.all(np.isfinite(r.u))


def test_non_finite_state_is_reported():
    # A finite but absurd u2 overflows θ̈ = L_h u2 / J_θ to inf during the first sample.
    r = simulate(P, Constant(P.hover_thrust, u2=1.7e308), Reference(), duration=1.0)
    assert not r.success
    assert r.message == "state became non-finite at t = 0.01 s"
    assert r.t.size == 1


# ---------------------------------------------------------------- disturbances in the loop


def test_state_jump_is_added_at_the_first_sample_at_or_after_its_time():
    base = NOMINAL_3S.run()
    for axis, index, value in (("psi", 1, 0.2), ("dtheta", 5, -0.5)):
        jumped = dataclasses.replace(
            NOMINAL_3S, disturbances=Disturbances(jumps=(StateJump(1.005, axis, value),))
        ).run()
        k = 101  # 1.005 s rounds up to the sample at 1.01 s
        np.testing.assert_array_equal(jumped.x[:k], base.x[:k])
        np.testing.assert_array_equal(jumped.u[:k], base.u[:k])
        delta = np.zeros(6)
        delta[index] = value
        np.testing.assert_array_equal(jumped.x[k], base.x[k] + delta)
        assert not np.array_equal(jumped.u[k], base.u[k])  # the controller saw the jump


@pytest.mark.parametrize("axis, index", [("psi", 1), ("theta", 2)])
def test_input_torque_adds_tau_over_j_to_the_acceleration(axis, index):
    # At hover with θ = 0 the only ψ (or θ) acceleration is the torque: a parabola while it acts
    # (samples 50..99), a straight line afterwards.
    tau = 0.2 if axis == "psi" else 0.01
    inertia = P.J_psi if axis == "psi" else P.J_theta
    dist = Disturbances(torques=(InputTorque(axis, tau, start=0.5, end=1.0),))
    r = simulate(P, Constant(P.hover_thrust), Reference(), duration=2.0, disturbances=dist)
    a = tau / inertia
    t = r.t
    active = np.clip(t - 0.5, 0.0, 0.5)
    expected_rate = a * active
    expected_angle = 0.5 * a * active**2 + a * 0.5 * np.clip(t - 1.0, 0.0, None)
    np.testing.assert_allclose(r.x[:, index], expected_angle, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.x[:, 3 + index], expected_rate, rtol=1e-12, atol=1e-15)


def test_input_torque_on_roll_and_rounding_of_its_window():
    # Window [0.503, 0.6) s starts at the sample 0.51 s; over 0.09 s ε̈ ≈ τ/J_ε (ε stays ~1e-3,
    # so the cos ε change of the gravity-thrust balance is ~1e-6 relative).
    tau = 0.3
    dist = Disturbances(torques=(InputTorque("eps", tau, start=0.503, end=0.6),))
    r = simulate(P, Constant(P.hover_thrust), Reference(), duration=1.0, disturbances=dist)
    assert np.abs(r.x[:52]).max() < 1e-12  # nothing before 0.51 s (state at 0.51 still rest)
    assert r.x[60, 3] == pytest.approx(tau / P.J_eps * 0.09, rel=1e-5)
    assert r.x[60, 0] == pytest.approx(0.5 * tau / P.J_eps * 0.09**2, rel=1e-5)
    # Torque off: the hover thrust now slightly exceeds the gravity torque G cos ε, so the rate
    # keeps growing, by (G/J_ε)(cos ε − 1) ~ 1e-4 relative over 0.2 s.
    assert r.x[60, 3] <= r.x[80, 3] <= r.x[60, 3] * (1 + 1e-3)


def test_measurement_offset_changes_what_the_controller_sees_not_the_state():
    dist = Disturbances(offsets=(MeasurementOffset("psi", 0.3, start=0.5, end=0.7),))
    r = simulate(P, Constant(P.hover_thrust), Reference(), duration=1.0, disturbances=dist)
    seen = r.signals["psi_seen"]
    window = (r.t >= 0.5 - 1e-9) & (r.t < 0.7 - 1e-9)
    assert window.sum() == 20
    np.testing.assert_array_equal(seen[window], r.x[window, 1] + 0.3)
    np.testing.assert_array_equal(seen[~window], r.x[~window, 1])
    assert np.abs(r.x).max() < 1e-12
    # With the adaptive controller: same true state at the sample where the offset starts,
    # a different input there, and the difference reaches the state one sample later.
    base = NOMINAL_3S.run()
    off = dataclasses.replace(
        NOMINAL_3S,
        disturbances=Disturbances(offsets=(MeasurementOffset("eps", 0.05, start=1.5, end=1.6),)),
    ).run()
    k = 150
    np.testing.assert_array_equal(off.x[: k + 1], base.x[: k + 1])
    assert not np.array_equal(off.u[k], base.u[k])
    assert not np.array_equal(off.x[k + 1], base.x[k + 1])


# ---------------------------------------------------------------- loss of control


def test_disturbances_preset_loses_control_and_says_so():
    # The paper preset: 1 rad yaw jump at 4 s saturates v2, θ* swings between ±π/2 and the
    # pitch cannot follow (Fig. 6 shows recovery; this reproduction does not).
    r = scenarios.PRESETS["disturbances"].run()
    assert not r.success
    # Measured: "pitch tracking error exceeded 1.57 rad at t = 4.13 s", 413 samples kept;
    # without that rule the pitch angle itself leaves ±π/2 at 4.55 s.
    assert re.fullmatch(r"pitch tracking error exceeded 1\.57 rad at t = 4\.\d\d s", r.message)
    assert r.t_fail == pytest.approx(4.13)
    assert f"{r.t_fail:.2f}" in r.message and 4.0 < r.t_fail < 5.0
    n = round(r.t_fail / r.dt)
    assert r.t.size == n and r.x.shape == (n, 6) and r.u.shape == (n, 2)
    assert all(v.size == n for v in r.signals.values())
    assert all(np.all(np.isfinite(a)) for a in (r.x, r.u, *r.signals.values()))
    assert np.abs(r.errors).max() <= 0.5 * math.pi  # every recorded sample was inside
    assert r.x[400, 1] - r.x[399, 1] > 0.99  # the 1 rad yaw jump at sample 400
    # The same run with the error rule off is the same trajectory, and at sample n it shows
    # the stated cause (then the pitch angle leaves ±π/2 at 4.55 s).
    free = dataclasses.replace(scenarios.PRESETS["disturbances"], limits=Limits(max_error=math.inf))
    unbounded = free.run()
    np.testing.assert_array_equal(unbounded.x[:n], r.x)
    assert (
        abs(unbounded.errors[n, 2]) > 0.5 * math.pi and np.abs(unbounded.errors[n, :2]).max() < 1.2
    )
    assert unbounded.message == "pitch angle left its bound at t = 4.55 s"
    assert np.isfinite(r.metrics()["sigma_e"])  # the truncated run still has metrics


def test_tiny_pitch_limit_stops_at_once():
    ic = scenarios.PRESETS["initial-conditions"]  # θ(0) = 0.25 rad
    r = dataclasses.replace(ic, limits=Limits(max_pitch=0.1)).run()
    assert not r.success and r.t_fail == 0.0 and r.t.size == 0
    assert r.message == "pitch angle left its bound at t = 0.00 s"
    assert math.isnan(r.metrics()["sigma_e"])
    # From rest, θ first moves after the ψ step at 1 s; the run stops when |θ| passes 1e-3.
    r = dataclasses.replace(NOMINAL_3S, limits=Limits(max_pitch=1e-3)).run()
    assert not r.success and r.message.startswith("pitch angle left its bound at t = 1.0")
    assert np.abs(r.x[:, 2]).max() <= 1e-3
    assert 1.0 < r.t_fail < 1.1


@pytest.mark.parametrize(
    "limits, message",
    [
        (Limits(max_roll=0.01), "roll angle left its bound"),
        (Limits(max_rate=0.05), "an angular rate left its bound"),
    ],
)
def test_other_limits_stop_the_run(limits, message):
    r = dataclasses.replace(NOMINAL_3S, limits=limits).run()
    assert not r.success and r.message.startswith(message)
    assert r.t_fail == pytest.approx(r.t.size * 0.01)
    if "roll" in message:
        assert np.abs(r.x[:, 0]).max() <= 0.01
    else:
        assert np.abs(r.x[:, 3:]).max() <= 0.05


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(duration=0.0), "duration"),
        (dict(duration=1.0, fs=-100.0), "fs"),
        (dict(duration=1.0, substeps=0), "substeps"),
        (dict(duration=1.0, substeps=2.5), "substeps"),
        (dict(duration=1.0, x0=(0.0,) * 5), "x0"),
        (dict(duration=1.0, x0=(0.0,) * 5 + (math.nan,)), "x0"),
    ],
)
def test_invalid_run_settings_are_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        simulate(P, AdaptiveController(), Reference(), **kwargs)
    with pytest.raises(ConfigError, match="max_pitch"):
        Limits(max_pitch=0.0)


# ---------------------------------------------------------------- batches

FACTORS = (0.5, 1.0, 1.5, 2.0)
PLANTS = [P.with_mass_factor(f) for f in FACTORS]


def assert_metrics_equal(batch_row, single):
    m = single.metrics()
    for j, name in enumerate(METRIC_NAMES):
        assert batch_row[j] == m[name] or (math.isnan(batch_row[j]) and math.isnan(m[name])), name


def test_batch_equals_single_runs_including_failures():
    s = scenarios.PRESETS["disturbances"]
    # With the error rule off only the doubled mass survives the 1 rad jumps.
    kw = dict(duration=6.0, disturbances=s.disturbances, limits=Limits(max_error=math.inf))
    b = simulate_batch(PLANTS, s.controller, s.reference, keep_series=True, **kw)
    lean = simulate_batch(PLANTS, s.controller, s.reference, **kw)
    assert lean.x is None and np.array_equal(lean.metrics, b.metrics, equal_nan=True)
    singles = [simulate(p, s.controller, s.reference, **kw) for p in PLANTS]
    assert list(b.success) == [r.success for r in singles]
    assert b.messages() == [r.message for r in singles]
    # Measured: only the doubled mass survives the 1 rad jumps (statuses [3, 3, 3, 0], samples
    # [456, 455, 491, 601]); what matters here is that both outcomes occur in one batch.
    assert 0 < b.success.sum() < len(PLANTS)
    names = s.controller.signal_names
    for i, r in enumerate(singles):
        n = b.samples[i]
        assert n == r.t.size
        np.testing.assert_array_equal(b.x[i, :n], r.x)
        np.testing.assert_array_equal(b.u[i, :n], r.u)
        np.testing.assert_array_equal(
            b.signals[i, :n], np.column_stack([r.signals[k] for k in names])
        )
        np.testing.assert_array_equal(b.x[i, n:], 0.0)
        assert_metrics_equal(b.metrics[i], r)


def test_batch_with_one_controller_per_run_and_per_run_x0():
    gains = [AdaptiveController(K=(k, 2.5, 3.0)) for k in (10.0, 25.0, 40.0, 60.0)]
    x0 = np.zeros((4, 6))
    x0[1, 0] = -0.05
    x0[3, 2] = 2.0  # beyond the pitch bound: fails at sample 0
    b = simulate_batch(
        [P] * 4, None, NOMINAL.reference, duration=3.0, controllers=gains, x0=x0, keep_series=True
    )
    for i, c in enumerate(gains):
        r = simulate(P, c, NOMINAL.reference, duration=3.0, x0=x0[i])
        assert b.samples[i] == r.t.size and b.messages()[i] == r.message
        np.testing.assert_array_equal(b.x[i, : r.t.size], r.x)
        assert_metrics_equal(b.metrics[i], r)
    assert b.status[3] == 3 and b.samples[3] == 0 and np.all(np.isnan(b.metrics[3]))
    assert b.messages()[3] == "pitch angle left its bound at t = 0.00 s"
    again = simulate_batch(
        [P] * 4, None, NOMINAL.reference, duration=3.0, controllers=gains, x0=x0, keep_series=True
    )
    assert np.array_equal(again.x, b.x) and np.array_equal(again.metrics, b.metrics, equal_nan=True)


def test_batch_with_per_run_references_and_disturbances():
    """Each run meets its own reference and disturbances (tables of unequal length are
    padded with rows that never act) exactly as a single run would."""
    refs = [Reference(psi=(Steps(times=(0.5,), levels=(a,)),)) for a in (0.1, 0.3, 0.6)]
    dists = [
        Disturbances(),
        Disturbances(jumps=(StateJump(1.0, "psi", 0.2), StateJump(1.5, "eps", -0.1))),
        Disturbances(
            torques=(InputTorque("theta", 0.05, 0.3, 1.2),),
            offsets=(MeasurementOffset("eps", 0.02, 1.0),),
        ),
    ]
    b = simulate_batch([P] * 3, AdaptiveController(), refs, duration=2.0,
                       disturbances=dists, keep_series=True)  # fmt: skip
    for i in range(3):
        r = simulate(P, AdaptiveController(), refs[i], duration=2.0, disturbances=dists[i])
        assert b.samples[i] == r.t.size and b.messages()[i] == r.message
        np.testing.assert_array_equal(b.x[i, : r.t.size], r.x)
        assert_metrics_equal(b.metrics[i], r)
    assert not np.array_equal(b.x[0], b.x[1])
    with pytest.raises(ConfigError, match="reference must be one reference or a sequence of 3"):
        simulate_batch([P] * 3, AdaptiveController(), refs[:2], duration=1.0)
    with pytest.raises(ConfigError, match="disturbances must be one disturbances"):
        simulate_batch([P] * 3, AdaptiveController(), refs, duration=1.0, disturbances=[1, 2, 3])


def test_batch_with_per_run_sensors_and_seeds():
    """Each run its own sensors (encoders, noise, delay, estimator) and seed: exactly the
    single runs."""
    from heli3dof.model.sensors import Sensors

    sensors = [
        Sensors(),
        Sensors(counts_per_rev=(4096, 8192, 4096), rates="difference", delay=2),
        Sensors(noise_std=(1e-3, 0.0, 5e-4), rates="kalman"),
    ]
    seeds = [0, 11, 12]
    b = simulate_batch([P] * 3, AdaptiveController(), NOMINAL.reference, duration=1.0,
                       sensors=sensors, seeds=seeds, keep_series=True)  # fmt: skip
    for i in range(3):
        r = simulate(P, AdaptiveController(), NOMINAL.reference, duration=1.0,
                     sensors=sensors[i], seed=seeds[i])  # fmt: skip
        assert b.samples[i] == r.t.size and b.messages()[i] == r.message
        np.testing.assert_array_equal(b.x[i, : r.t.size], r.x)
        assert_metrics_equal(b.metrics[i], r)
    with pytest.raises(ConfigError, match="sensors must be one sensors or a sequence of 3"):
        simulate_batch([P] * 3, AdaptiveController(), NOMINAL.reference, duration=1.0,
                       sensors=sensors[:2])  # fmt: skip


def test_batch_with_per_run_plant_extensions():
    from heli3dof.model.extensions import PlantExtensions

    extensions = [
        PlantExtensions(),
        PlantExtensions(viscous=(0.05, 0.05, 0.005), rotor_lag=0.03),
        PlantExtensions(thrust_constant=0.1188, voltage_limits=(-30.0, 30.0), gyroscopic=True,
                        pitch_stops=(-0.4, 0.4)),
    ]  # fmt: skip
    b = simulate_batch([P] * 3, AdaptiveController(), NOMINAL.reference, duration=2.0,
                       extensions=extensions, keep_series=True)  # fmt: skip
    for i, ext in enumerate(extensions):
        r = simulate(P, AdaptiveController(), NOMINAL.reference, duration=2.0, extensions=ext)
        assert b.samples[i] == r.t.size and b.messages()[i] == r.message
        np.testing.assert_array_equal(b.x[i, : r.t.size], r.x)
        assert_metrics_equal(b.metrics[i], r)
    assert not np.array_equal(b.x[0], b.x[1]) and not np.array_equal(b.x[1], b.x[2])


def test_integral_float_substeps_and_bad_seeds():
    r = simulate(P, AdaptiveController(), NOMINAL.reference, duration=0.5, substeps=10.0)
    assert np.array_equal(r.x, simulate(P, AdaptiveController(), NOMINAL.reference,
                                        duration=0.5, substeps=10).x)  # fmt: skip
    with pytest.raises(ConfigError, match=r"seeds must be a sequence of 2 integers, got 5"):
        simulate_batch([P] * 2, AdaptiveController(), NOMINAL.reference, duration=0.1, seeds=5)
    with pytest.raises(ConfigError, match=r"seeds\[1\] must be an integer >= 0, got -3"):
        simulate_batch([P] * 2, AdaptiveController(), NOMINAL.reference, duration=0.1,
                       seeds=[0, -3])  # fmt: skip


def test_batch_rejects_mismatched_controllers():
    with pytest.raises(ConfigError, match="one configuration per plant"):
        simulate_batch(PLANTS, None, Reference(), duration=1.0, controllers=[AdaptiveController()])
    with pytest.raises(ConfigError, match="at least one plant"):
        simulate_batch([], AdaptiveController(), Reference(), duration=1.0)


def test_serial_batch_equals_the_parallel_batch():
    s = scenarios.PRESETS["nominal"]
    plants = [HeliParams().with_mass_factor(f) for f in (0.5, 1.0, 1.7)]
    runs = [
        simulate_batch(
            plants, s.controller, s.reference, duration=3.0, keep_series=True, parallel=p
        )
        for p in (True, False)
    ]
    for field in ("status", "samples", "metrics", "x", "u", "signals"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field))


def test_reference_tables_are_sampled_once_within_their_memory_bound(monkeypatch):
    # A tuner's trials run the same draws: each table is sampled once, read-only, and the
    # least recently used is dropped once the tables exceed their bound.
    from heli3dof.sim.engine import _ReferenceTables

    calls = []
    sample = Reference.sample
    monkeypatch.setattr(Reference, "sample", lambda self, t: calls.append(self) or sample(self, t))
    refs = [Reference(psi=(Steps(times=(0.0,), levels=(0.1 * k,)),)) for k in range(4)]
    n, dt = 100, 0.01
    tables = _ReferenceTables(max_bytes=3 * n * 6 * 8)  # room for three tables
    first = tables.get(refs[0], n, dt)
    assert not first.flags.writeable
    np.testing.assert_array_equal(first, sample(refs[0], np.arange(n) * dt))
    assert tables.get(dataclasses.replace(refs[0]), n, dt) is first and len(calls) == 1
    for r in refs[1:]:  # the fourth drops the least recently used, refs[0]
        tables.get(r, n, dt)
    assert tables.bytes <= tables.max_bytes and len(calls) == 4
    tables.get(refs[3], n, dt)
    assert len(calls) == 4
    tables.get(refs[0], n, dt)
    assert calls[-1] == refs[0] and len(calls) == 5
    tables.get(refs[0], n + 1, dt)  # another length is another table
    assert len(calls) == 6

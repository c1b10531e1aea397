"""The lane kernel (``sim.lanes``) against the scalar loop, bit for bit: every preset (the ideal
and the extended plants) and every built-in controller; masked lanes, per-run extensions,
joint stops, mixed ideal/extended batches, the range guards, and NUMBA_DISABLE_JIT."""

import dataclasses
import json
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from heli3dof import vmath
from heli3dof.controllers.base import has_kernel
from heli3dof.controllers.registry import CONTROLLERS, make_controller
from heli3dof.errors import ConfigError
from heli3dof.model.disturbances import Disturbances
from heli3dof.model.sensors import Sensors
from heli3dof.scenario.presets import PRESETS
from heli3dof.sim import lanes
from heli3dof.sim.engine import Limits, simulate, simulate_batch

FACTORS = (0.5, 0.8, 1.0, 1.3, 2.0, 3.5)  # 3.5: the adaptive controller loses some of these


def _batch(scenario, controller, method, factors=FACTORS, **kw):
    plants = [scenario.plant.with_mass_factor(f) for f in factors]
    args = dict(duration=scenario.duration, fs=scenario.fs, substeps=scenario.substeps,
                x0=scenario.x0, disturbances=scenario.disturbances, limits=scenario.limits,
                extensions=scenario.extensions, sensors=scenario.sensors,
                seeds=[scenario.seed + i for i in range(len(plants))], parallel=False)  # fmt: skip
    return simulate_batch(plants, controller, scenario.reference, **(args | kw), method=method)


def _assert_agree(a, b):
    """Bit for bit: status, samples, every metric (σ_e and σ_c are sums of them) and the
    series when kept."""
    for name in ("status", "samples", "metrics", "x", "u", "signals", "aux"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)


#: The registry's controllers with a compiled kernel (the plain-Python ones never batch).
COMPILED = sorted(n for n in CONTROLLERS if has_kernel(make_controller(n)))


@pytest.mark.parametrize("name", COMPILED)
@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_lanes_agree_with_the_scalar_loop(preset, name):
    scenario = PRESETS[preset]
    controller = make_controller(name)
    _assert_agree(_batch(scenario, controller, "scalar"), _batch(scenario, controller, "lanes"))


@pytest.mark.parametrize(
    "options",
    [
        {"theta_derivative": "filter", "filter_bandwidth": 30.0, "pitch_rate_limit": 4.0},
        {"theta_derivative": "zero"},
        {"saturation": "inputs", "limit": 8.0},
        {"saturation": "none"},
        {"normalized_gradient": True, "leakage": 0.2, "min_v1": 0.5},
        {"pause_when_saturated": True, "limit": 6.0, "pitch_limit": 0.3},
        {"feedforward_bandwidth": 5.0, "feedforward_rate_limit": 2.0},
    ],
)
def test_every_option_of_the_adaptive_lane_step_agrees(options):
    """``adaptive_step_lanes`` mirrors each branch of ``adaptive_step`` and the autopilot."""
    s = PRESETS["disturbances"]
    controller = dataclasses.replace(s.controller, **options)
    _assert_agree(_batch(s, controller, "scalar", keep_series=True),
                  _batch(s, controller, "lanes", keep_series=True))  # fmt: skip


@pytest.mark.parametrize("name", ["pid", "smc"])
def test_the_agreement_covers_lost_runs(name):
    """Runs that stop at different samples for different reasons (masked lanes) beside runs
    that complete, in one block."""
    factors = (0.3, 0.5, 1.0, 2.0, 4.0, 8.0) * 2
    scenario = PRESETS["nominal"]
    a = _batch(scenario, make_controller(name), "scalar", factors=factors)
    b = _batch(scenario, make_controller(name), "lanes", factors=factors)
    assert len(set(a.status.tolist())) >= 3 and a.success.any()
    _assert_agree(a, b)


def test_per_run_tables_and_partial_blocks():
    """Per-run plants, gains, x0, references, disturbances and seeds; N not a multiple of the
    block size, so the last block has masked lanes from the start."""
    s = PRESETS["disturbances"]
    N = 2 * lanes.LANES + 3
    rng = np.random.default_rng(7)
    gains = rng.uniform(0.8, 1.2, (N, 3)) * s.controller.K
    controllers = [dataclasses.replace(s.controller, K=tuple(g)) for g in gains]
    refs = [PRESETS["sine"].reference if i % 3 else s.reference for i in range(N)]
    dist = [s.disturbances if i % 2 else Disturbances() for i in range(N)]
    x0 = rng.uniform(-0.3, 0.3, (N, 6))
    kw = dict(x0=x0, reference=refs, disturbances=dist, controllers=controllers,
              keep_series=True)  # fmt: skip
    plants = [s.plant.with_mass_factor(f) for f in rng.uniform(0.5, 2.0, N)]
    a, b = (simulate_batch(plants, None, refs, duration=6.0, method=m, parallel=False,
                           **{k: v for k, v in kw.items() if k != "reference"})
            for m in ("scalar", "lanes"))  # fmt: skip
    _assert_agree(a, b)


@pytest.mark.parametrize("method", ["lanes", "scalar"])
def test_the_threaded_batch_gives_the_serial_results(method, monkeypatch):
    from heli3dof.sim import kernels

    module = lanes if method == "lanes" else kernels
    real, seen = module.batch_for, []

    def spy(kind, extended):
        def batch(chunk, chunks, *args):
            seen.append((chunk, chunks))
            return real(kind, extended)(chunk, chunks, *args)

        return batch

    s, factors = PRESETS["nominal"], np.linspace(0.5, 2.0, 3 * lanes.LANES + 5)
    a = _batch(s, s.controller, method, factors=factors, duration=1.0)
    monkeypatch.setattr(module, "batch_for", spy)
    b = _batch(s, s.controller, method, factors=factors, duration=1.0, parallel=True)
    for name in ("status", "samples", "metrics"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    threads = numba.get_num_threads()
    chunks = min(-(-len(factors) // (lanes.LANES if method == "lanes" else 1)), 4 * threads)
    expected = [(0, 1)] if threads == 1 else [(c, chunks) for c in range(chunks)]
    assert sorted(seen) == expected  # every chunk once, on the pool's threads


def _varied_extensions(n):
    """Per-run extended plants: friction, rotor lag (0 in some), stops, tight motor limits,
    the gyroscopic terms on and off."""
    base = PRESETS["quanser-nominal"].extensions
    rng = np.random.default_rng(11)
    out = []
    for i in range(n):
        out.append(dataclasses.replace(
            base,
            viscous=tuple(rng.uniform(0.0, 0.1, 3)), coulomb=tuple(rng.uniform(0.0, 0.02, 3)),
            coulomb_velocity=float(rng.uniform(0.005, 0.05)),
            rotor_lag=0.0 if i % 4 == 0 else float(rng.uniform(0.01, 0.06)),
            voltage_limits=(-float(rng.uniform(6.0, 24.0)), float(rng.uniform(6.0, 24.0))),
            roll_stops=None if i % 5 == 1 else (-0.4, float(rng.uniform(0.3, 0.55))),
            pitch_stops=(-0.5585, 0.5585), restitution=float(rng.uniform(0.0, 0.5)),
            gyroscopic=i % 3 != 2,
        ))  # fmt: skip
    return out


@pytest.mark.parametrize("name", ["adaptive", "lqr", "adaptive-lab-quanser"])
def test_per_run_extensions_hit_stops_clip_and_lose_control_on_lanes(name):
    """Per-run extension parameters in one batch (a block and a partial one): runs that end
    on a joint stop, lose control mid-block or complete; the motor limits clip (metric 13)."""
    s = PRESETS["quanser-nominal"]
    N = lanes.LANES + 5
    factors = np.random.default_rng(3).uniform(0.5, 2.0, N)
    kw = dict(extensions=_varied_extensions(N), keep_series=True,
              seeds=list(range(N)), duration=8.0)  # fmt: skip
    a = _batch(s, make_controller(name), "scalar", factors=factors, **kw)
    b = _batch(s, make_controller(name), "lanes", factors=factors, **kw)
    _assert_agree(a, b)
    if name == "adaptive":
        assert len(set(a.status.tolist())) >= 2 and (a.samples < a.samples.max()).any()
    assert (a.metrics[:, 13] > 0).any()


def test_runs_that_end_on_a_joint_stop_agree():
    """ROLL_STOP / PITCH_STOP (the time-on-stop rule, per lane) beside completed runs."""
    s = PRESETS["quanser-nominal"]
    factors = (0.5, 0.8, 1.0, 1.3, 2.0, 3.5) * 3
    a = _batch(s, s.controller, "scalar", factors=factors, keep_series=True, duration=6.0)
    b = _batch(s, s.controller, "lanes", factors=factors, keep_series=True, duration=6.0)
    assert {9, 10} & set(a.status.tolist())  # ROLL_STOP, PITCH_STOP
    _assert_agree(a, b)


def test_mixed_ideal_and_extended_runs_are_laned_in_run_order():
    """Runs with and without active extensions in one batch: two lane batches, merged in the
    order of the plants, bit-identical to method="scalar"."""
    s, lab = PRESETS["nominal"], PRESETS["realistic"]
    ext = [lab.extensions if i % 3 == 1 else s.extensions for i in range(7)]
    sens = [lab.sensors if i % 2 else s.sensors for i in range(7)]
    kw = dict(extensions=ext, sensors=sens, duration=4.0, keep_series=True)
    factors = (0.6, 0.9, 1.0, 1.1, 1.4, 1.8, 2.2)
    a = _batch(s, s.controller, "scalar", factors=factors, **kw)
    b = _batch(s, s.controller, "lanes", factors=factors, **kw)
    _assert_agree(a, b)


def test_every_run_goes_to_the_lane_kernel(monkeypatch):
    from heli3dof.sim import kernels

    calls = []
    for module in (kernels, lanes):
        real = module.batch_for

        def spy(kind, extended, _real=real, _name=module.__name__):
            def run(chunk, chunks, tables, *args):
                calls.append((_name.rsplit(".", 1)[1], tables.plants.shape[0]))
                return _real(kind, extended)(chunk, chunks, tables, *args)

            return run

        monkeypatch.setattr(module, "batch_for", spy)
    s, lab = PRESETS["nominal"], PRESETS["realistic"]
    ext = [lab.extensions if i in (1, 4) else s.extensions for i in range(6)]
    _batch(s, s.controller, "lanes", factors=FACTORS, extensions=ext, duration=0.5)
    assert sorted(calls) == [("lanes", 2), ("lanes", 4)]
    calls.clear()
    _batch(s, s.controller, "lanes", factors=FACTORS, extensions=lab.extensions, duration=0.5)
    assert calls == [("lanes", 6)]
    calls.clear()
    _batch(s, s.controller, "lanes", factors=FACTORS, duration=0.5)
    assert calls == [("lanes", 6)]


@pytest.mark.parametrize("preset", ["realistic", "quanser-nominal"])
def test_single_runs_equal_the_lane_batch_rows_on_the_extended_plant(preset):
    s = PRESETS[preset]
    factors = (0.7, 1.0, 1.6)
    b = _batch(s, s.controller, "lanes", factors=factors, keep_series=True)
    for i, f in enumerate(factors):
        r = simulate(s.plant.with_mass_factor(f), s.controller, s.reference,
                     duration=s.duration, fs=s.fs, substeps=s.substeps, x0=s.x0,
                     disturbances=s.disturbances, limits=s.limits, extensions=s.extensions,
                     sensors=s.sensors, seed=s.seed + i)  # fmt: skip
        k = b.samples[i]
        assert r.success == (b.status[i] == 0) and len(r.t) == k
        np.testing.assert_array_equal(r.x, b.x[i, :k])
        np.testing.assert_array_equal(r.u, b.u[i, :k])


def test_the_range_guard_of_the_extended_lanes():
    """An extended plant (friction, lag, no stops) with the limits off and a roll far beyond
    vmath.SINCOS_MAX: that sample is redone lane by lane with rk4_step_extended."""
    s = PRESETS["nominal"]
    ext = dataclasses.replace(PRESETS["realistic"].extensions, roll_stops=None,
                              pitch_stops=None)  # fmt: skip
    off = Limits(max_roll=np.inf, max_pitch=np.inf, max_rate=np.inf, max_error=np.inf)
    x0 = [[3e6, 0.0, 0.1, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.0, 0.0, 0.0]]
    kw = dict(x0=x0, limits=off, duration=2.0, extensions=ext, keep_series=True)
    a = _batch(s, make_controller("pid"), "scalar", factors=(1.0, 1.0), **kw)
    b = _batch(s, make_controller("pid"), "lanes", factors=(1.0, 1.0), **kw)
    assert abs(a.x[0, 0, 0]) > 1e6
    _assert_agree(a, b)


def test_the_range_guard_redoes_a_step_whose_angles_leave_the_core_range():
    """With the limits off, a roll far beyond vmath.SINCOS_MAX takes the guarded trig."""
    s = PRESETS["nominal"]
    off = Limits(max_roll=np.inf, max_pitch=np.inf, max_rate=np.inf, max_error=np.inf)
    x0 = [[3e6, 0.0, 0.1, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.0, 0.0, 0.0]]
    kw = dict(x0=x0, limits=off, duration=2.0)
    a = _batch(s, make_controller("pid"), "scalar", factors=(1.0, 1.0), **kw)
    b = _batch(s, make_controller("pid"), "lanes", factors=(1.0, 1.0), **kw)
    _assert_agree(a, b)


def test_the_adaptive_lanes_take_the_guarded_cos_beyond_the_core_range():
    """A measured roll beyond vmath.SINCOS_MAX: the vectorised adaptive law takes that lane's
    cos ε from the guarded vmath.cos, as the scalar step does (the other lane: the core)."""
    s = PRESETS["nominal"]
    off = Limits(max_roll=np.inf, max_pitch=np.inf, max_rate=np.inf, max_error=np.inf)
    x0 = [[3e6, 0.0, 0.1, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.0, 0.0, 0.0]]
    kw = dict(x0=x0, limits=off, duration=0.5, keep_series=True)
    a = _batch(s, make_controller("adaptive"), "scalar", factors=(1.0, 1.0), **kw)
    b = _batch(s, make_controller("adaptive"), "lanes", factors=(1.0, 1.0), **kw)
    assert abs(a.x[0, 0, 0]) > vmath.SINCOS_MAX and a.samples[0] > 1
    _assert_agree(a, b)


def test_sensors_are_laned():
    s = PRESETS["nominal"]
    sens = dataclasses.replace(PRESETS["realistic"].sensors, rates="kalman")
    for sensors in (PRESETS["realistic"].sensors, sens, Sensors(delay=3, rates="levant")):
        _assert_agree(_batch(s, s.controller, "scalar", sensors=sensors),
                      _batch(s, s.controller, "lanes", sensors=sensors))  # fmt: skip


def test_unknown_method_is_a_config_error():
    with pytest.raises(ConfigError, match="method"):
        _batch(PRESETS["nominal"], make_controller("pid"), "simd")


_SCRIPT = """
import json, sys
from heli3dof.scenario.presets import PRESETS
from heli3dof.sim.engine import simulate_batch
out = []
for name in ("disturbances", "quanser-nominal"):
    s = PRESETS[name]
    plants = [s.plant.with_mass_factor(f) for f in (0.7, 1.0, 1.6)]
    b = simulate_batch(plants, s.controller, s.reference, duration=1.5, x0=s.x0,
                       disturbances=s.disturbances, extensions=s.extensions,
                       sensors=s.sensors, method="lanes", parallel=False)
    out.append([b.metrics.tolist(), b.status.tolist(), b.samples.tolist()])
print(json.dumps(out))
"""


@pytest.mark.slow
def test_numba_disable_jit_is_bit_identical_on_lanes():
    outs = []
    for flag in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=flag)
        run = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
        outs.append(json.loads(run.stdout))
    assert outs[0] == outs[1]

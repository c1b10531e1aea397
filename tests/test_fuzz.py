"""Property-based: any scenario or sweep document either runs or is a ConfigError.

Scenario and sweep documents are drawn from the file schemas: three in four of valid values
(they must run: a ConfigError there fails the test), one in four hostile, one value replaced
by anything at all (wrong types, NaN and infinities, huge and negative numbers) or an unknown
key added. The tests count the outcomes: at least half the documents run, and the ConfigErrors
are the hostile ones. A tight work budget keeps every example short (a bomb is refused, not
run).
"""

from __future__ import annotations

import contextlib
import copy
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from heli3dof.errors import ConfigError
from heli3dof.scenario import from_dict
from heli3dof.sim import checks
from heli3dof.sim.result import SimResult
from heli3dof.sweep.chunk import run_chunk
from heli3dof.sweep.spec import from_dict as sweep_from_dict

BUDGET = checks.Budget(max_samples=1e5, max_steps=3e5, max_memory=64 * 2**20)

hostile_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**40), max_value=10**40),
    st.sampled_from([0, -1, 1e-300, 1e300, 10**9, 0.5]),
)
anything = st.recursive(
    st.one_of(hostile_number, st.text(max_size=8), st.booleans()),
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),  # fmt: skip
    max_leaves=6,
)
small = st.floats(min_value=0.01, max_value=3.0)


#: Controllers and the gains of SECTIONS["controller"] each takes.
CONTROLLER_GAINS = {"adaptive": ("limit", "K"), "adaptive-robust": ("limit", "K"),
                    "pid": ("limit",), "smc": ("limit", "K"), "lqr": ("limit",),
                    "adaptive-lab": ("limit", "K"), "lqr-kalman": ("limit",)}  # fmt: skip
SECTIONS = {
    # plants within a factor of a few of Table 1 (a far lighter one is refused as too stiff
    # for the realistic plant's friction at these step sizes: a ConfigError, rightly)
    "plant": {"M_h": st.floats(0.3, 3.0), "J_theta": st.floats(0.02, 0.2),
              "L_a": st.floats(0.3, 3.0), "mass_factor": st.floats(0.5, 2.0),
              "preset": st.sampled_from(["paper", "quanser"])},
    "controller": {"limit": st.floats(1.0, 40.0),
                   "K": st.lists(st.floats(0.1, 100.0), min_size=3, max_size=3)},
    "extensions": {"rotor_lag": st.one_of(st.just(0.0), st.floats(0.05, 0.1)),  # ≥ RK4 step
                   "gyroscopic": st.booleans(),
                   "viscous": st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3),
                   "thrust_constant": st.floats(0.05, 0.5)},
    "sensors": {"delay": st.integers(0, 5), "rates": st.sampled_from(["exact", "difference",
                                                                      "kalman", "levant"]),
                "noise_std": st.lists(st.floats(0.0, 1e-2), min_size=3, max_size=3)},
    "limits": {"max_error": st.floats(0.1, 10.0), "max_stop_time": st.floats(0.01, 10.0)},
}  # fmt: skip
TOP = {
    "base": st.sampled_from(["nominal", "disturbances", "sine", "realistic", "quanser-nominal"]),
    "duration": st.floats(0.1, 2.0), "fs": st.floats(50.0, 400.0),  # RK4 step < any rotor lag
    "substeps": st.integers(1, 20), "seed": st.integers(0, 2**31),
    "x0": st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6), "name": st.text(max_size=12),
}  # fmt: skip
#: Every HOSTILE-th document is hostile: one value replaced by anything, or an unknown key.
HOSTILE = 4


@st.composite
def scenario_documents(draw):
    """(document of valid values, the same made hostile: one value replaced by anything at
    all or an unknown key added)."""
    doc = {"base": draw(TOP["base"]), "duration": draw(TOP["duration"])}
    for key in draw(st.lists(st.sampled_from(sorted(TOP)), max_size=4, unique=True)):
        doc[key] = draw(TOP[key])
    for section in draw(st.lists(st.sampled_from(sorted(SECTIONS)), max_size=3, unique=True)):
        keys = SECTIONS[section]
        if section == "controller":
            name = draw(st.sampled_from(sorted(CONTROLLER_GAINS)))
            keys = {k: keys[k] for k in CONTROLLER_GAINS[name]}
        chosen = draw(st.lists(st.sampled_from(sorted(keys)), min_size=1, max_size=2, unique=True))
        doc[section] = {k: draw(keys[k]) for k in chosen}
        if section == "controller":
            doc[section]["name"] = name
    if draw(st.integers(0, 5)) == 0:
        doc["disturbances"] = {"jumps": [{"time": draw(st.floats(0.0, 5.0)),
                                          "axis": draw(st.sampled_from(["eps", "psi"])),
                                          "value": draw(st.floats(-1.0, 1.0))}]}  # fmt: skip
    if draw(st.integers(0, 5)) == 0:
        sine = {"amplitude": draw(small), "frequency": draw(st.floats(0.1, 60.0))}  # < π·20 Hz
        doc["reference"] = {"psi": {"sine": sine}}
    valid, doc = doc, copy.deepcopy(doc)
    tables = [doc, *(t for t in doc.values() if isinstance(t, dict))]
    table = draw(st.sampled_from(tables))
    if draw(st.integers(0, 4)) == 0 or not table:
        table[draw(st.text(min_size=1, max_size=6))] = draw(anything)  # an unknown key
    else:
        table[draw(st.sampled_from(sorted(table)))] = draw(anything)
    return valid, doc


def _outcomes(strategy, check, n: int) -> list:
    """``check(example, hostile)`` on ``n`` examples of ``strategy`` (hypothesis without an
    example database: every call is a fresh draw), every HOSTILE-th one hostile (the
    example's second document), the returned outcomes in a list."""
    outcomes = []

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow])  # fmt: skip
    @given(strategy)
    def run(example):
        hostile = len(outcomes) % HOSTILE == HOSTILE - 1
        outcomes.append(check(example[hostile], hostile))

    run()
    return outcomes


def _run_scenario(doc, hostile: bool) -> str:
    with checks.budget_of(BUDGET):
        try:
            result = from_dict(doc).run()
        except ConfigError as exc:
            assert hostile, f"a document of valid values was refused ({exc}): {doc}"
            return "ConfigError"
    assert isinstance(result, SimResult)
    assert result.success or (result.t_fail is not None and "at t =" in result.message
                              or result.message.startswith("held at"))  # fmt: skip
    m = result.metrics()
    assert result.t.size < 2 or math.isfinite(m["sigma_e"])
    return "hostile run" if hostile else "run"


@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
def test_a_scenario_document_runs_or_is_a_config_error():
    # A document of valid values runs (never a ConfigError: _run_scenario fails on one); a
    # hostile one (every HOSTILE-th) runs or is a ConfigError. So at least half the documents
    # run (the loop is exercised, not only the validation) and the ConfigErrors are the
    # hostile documents: at most 1/HOSTILE of all, and most of those (anything at all may
    # happen to be a valid value, e.g. 0.5 for a mass).
    _assert_shares(_outcomes(scenario_documents(), _run_scenario, 250), 200)


def _assert_shares(outcomes: list, at_least: int) -> None:
    n = len(outcomes)
    ran = sum(o != "ConfigError" for o in outcomes) / n
    refused = outcomes.count("ConfigError") / n
    assert n >= at_least
    assert ran >= 0.5, f"{ran:.0%} of {n} documents ran"
    assert 0.6 / HOSTILE <= refused <= 1 / HOSTILE, f"{refused:.0%} of {n} refused"


#: Sweep variables that every controller set below has, and ones that are not (hostile).
SWEEP_PATHS = ["plant.mass_factor", "plant.M_h", "x0[0]", "extensions.rotor_lag",
               "reference.psi[0].levels[0]"]  # fmt: skip
BAD_SWEEP_PATHS = ["controller.K[0]", "sensors.delay", "plant.nope", "x0[9]"]


@st.composite
def sweep_documents(draw):
    """(valid, hostile) as ``scenario_documents``: the hostile one has one value or path
    replaced."""
    doc = {"scenario": {"base": "nominal", "duration": draw(st.floats(0.05, 0.5))},
           "seed": draw(st.integers(0, 100)), "runs": draw(st.integers(1, 3)),
           "controllers": draw(st.sampled_from([["pid"], ["adaptive", "lqr"]]))}  # fmt: skip
    low, high = sorted(draw(st.lists(small, min_size=2, max_size=2, unique=True)))
    kinds = {"uniform": [low, high], "log-uniform": [low, high],
             "percent": draw(st.floats(1.0, 90.0))}  # fmt: skip
    paths = draw(st.lists(st.sampled_from(SWEEP_PATHS), min_size=1, max_size=2, unique=True))
    doc["vary"] = {p: {(k := draw(st.sampled_from(sorted(kinds)))): kinds[k]} for p in paths}
    if draw(st.booleans()):
        doc["grid"] = {"plant.J_theta": {"linspace": [0.03, 0.06, draw(st.integers(2, 3))]}}
    valid, doc = doc, copy.deepcopy(doc)
    where = draw(st.sampled_from(["seed", "runs", "controllers", "value", "path"]))
    if where == "path":
        doc["vary"][draw(st.sampled_from(BAD_SWEEP_PATHS))] = {"uniform": [low, high]}
    elif where == "value":
        variable = doc["vary"][draw(st.sampled_from(sorted(doc["vary"])))]
        variable[next(iter(variable))] = draw(anything)
    else:
        doc[where] = draw(anything)
    return valid, doc


def _run_sweep(doc, hostile: bool) -> str:
    with checks.budget_of(BUDGET):
        try:
            spec = sweep_from_dict(doc)
        except ConfigError as exc:
            assert hostile, f"a sweep of valid values was refused ({exc}): {doc}"
            return "ConfigError"
        rows = run_chunk(spec, 0, min(2, spec.total_runs), parallel=False)
    n = min(2, spec.total_runs) * len(spec.controllers)
    assert len(rows["run"]) == n and len(rows["message"]) == n
    for ok, message in zip(rows["success"], rows["message"], strict=True):
        assert isinstance(message, str) and (ok == (message == "completed"))
    return "hostile run" if hostile else "run"


@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
def test_a_sweep_document_runs_or_is_a_config_error():
    # as for scenario documents: valid ones run, the refused are the hostile ones
    _assert_shares(_outcomes(sweep_documents(), _run_sweep, 80), 60)


# ---------------------------------------------------------------- the newer surfaces (issue 25)

SET_PATHS = [
    "plant.M_h", "plant.J_eps", "plant.mass_factor", "x0.psi", "x0", "controller.K[0]",
    "controller.K", "controller.limit", "reference.psi[0].levels[0]", "reference.psi[0].omega_n",
    "reference.psi", "reference", "disturbances.jumps", "disturbances.torques",
    "disturbances.offsets", "sensors.delay", "sensors.rates", "limits.max_error", "duration",
    "fs", "substeps", "seed", "name", "plant", "nope.x", "x0[7]",
]  # fmt: skip
toml_text = st.one_of(
    st.sampled_from(["1e308", "-1e308", "nan", "inf", "-inf", "0", "-1", "[1, 2]", "[[1]]",
                     "{a = 1}", "[]", "true", '"pid"', "1.5", "5", "[0.1, 0.2, 0.3]"]),
    st.text(max_size=10),
)  # fmt: skip
SHORT = {"duration": 0.2}


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(SET_PATHS), toml_text), min_size=1, max_size=3))
@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_set_overrides_run_or_are_a_config_error(items):
    from heli3dof.scenario import PRESETS
    from heli3dof.scenario.paths import override

    with checks.budget_of(BUDGET):
        try:
            s = override(PRESETS["nominal"], ["duration=0.2", *(f"{p}={v}" for p, v in items)])
            result = s.run()
        except ConfigError:
            return
    assert isinstance(result, SimResult)
    assert result.success or "at t =" in result.message or result.message.startswith("held")


API_KEYS = ["plant", "reference", "sensors", "limits", "controller", "x0", "seed", "duration",
            "disturbances", "extensions", "mass_factor", "plant.M_h", "nope"]  # fmt: skip


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(API_KEYS), anything, max_size=2))
@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_the_python_api_runs_or_is_a_config_error(overrides):
    import heli3dof

    with checks.budget_of(BUDGET):
        try:
            result = heli3dof.run("nominal", **{**overrides, **SHORT})
        except ConfigError:
            return
    assert isinstance(result, SimResult)


@settings(max_examples=80, deadline=None)
@given(st.one_of(anything, st.tuples(anything, anything)),
       st.one_of(st.sampled_from(["forces", "u", "virtual"]), anything))  # fmt: skip
@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
def test_linearize_gives_a_finite_model_or_a_config_error(at, inputs):
    import numpy as np

    interop = pytest.importorskip("heli3dof.interop")
    pytest.importorskip("control")
    try:
        sys = interop.linearize(None, at=at, inputs=inputs)
    except ConfigError:
        return
    assert np.isfinite(sys.A).all() and np.isfinite(sys.B).all()


@settings(max_examples=60, deadline=None)
@given(st.one_of(st.text(max_size=30), anything),
       st.dictionaries(st.text(max_size=6), anything, max_size=2))  # fmt: skip
def test_a_controller_name_makes_a_controller_or_is_a_config_error(name, gains):
    from heli3dof.controllers import make_controller
    from heli3dof.controllers.base import check_controller

    try:
        controller = make_controller(name, **gains)
    except ConfigError:
        return
    check_controller(controller)


@settings(max_examples=150, deadline=None)
@given(st.floats(min_value=0.0, max_value=1e9),  # a track's span (its times are checked)
       st.one_of(hostile_number, anything), st.one_of(hostile_number, anything),
       st.one_of(st.integers(-10, 10**6), anything))  # fmt: skip
def test_animation_options_give_a_bounded_frame_count_or_a_config_error(duration, fps, speed,
                                                                        dpi):  # fmt: skip
    from heli3dof.animation import MAX_FRAMES, check_options

    try:
        frames = check_options(duration, fps, speed, dpi)
    except ConfigError:
        return
    assert isinstance(frames, int) and 1 <= frames <= MAX_FRAMES


GYM_OPTIONS = ["scenario", "controller", "reward_weights", "loss_penalty", "randomize",
               "action_mode", "normalize_actions", "bogus"]  # fmt: skip


@pytest.fixture(scope="module")
def gym_env():
    pytest.importorskip("gymnasium")
    import dataclasses

    from heli3dof.gym import TrackingEnv
    from heli3dof.scenario import preset

    return TrackingEnv(scenario=dataclasses.replace(preset("nominal"), duration=0.2))


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    st.one_of(anything, st.dictionaries(st.sampled_from(GYM_OPTIONS), anything, max_size=2)),
    st.one_of(hostile_number, anything, st.lists(hostile_number, min_size=3, max_size=3)),
)
@pytest.mark.filterwarnings("ignore::heli3dof.errors.Heli3dofWarning")
def test_a_gym_reset_or_step_works_or_is_refused_and_the_env_stays_usable(gym_env, options,
                                                                          action):  # fmt: skip
    import numpy as np

    env = gym_env
    with contextlib.suppress(ConfigError):
        env.reset(seed=0, options=options)
    obs, _ = env.reset(seed=0)  # a refused reset changed nothing
    assert obs in env.observation_space
    try:
        obs, reward, terminated, truncated, info = env.step(action)
    except (ConfigError, ValueError, TypeError):
        obs, reward, *_ = env.step(np.zeros(env.action_space.shape))
    assert np.isfinite(obs).all() and np.isfinite(reward), (options, action)

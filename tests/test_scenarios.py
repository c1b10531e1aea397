"""Paper presets (Sec. 4) and TOML scenario files."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from heli3dof import scenario as scenarios
from heli3dof.controllers import AdaptiveController
from heli3dof.errors import ConfigError
from heli3dof.model.disturbances import Disturbances, InputTorque, MeasurementOffset, StateJump
from heli3dof.model.params import REGRESSOR_NAMES, HeliParams
from heli3dof.model.references import Reference, Sine, Steps
from heli3dof.scenario import PRESETS, from_dict, load, resolve
from heli3dof.sim.engine import Limits

# ---------------------------------------------------------------- presets


@pytest.fixture(scope="module")
def nominal():
    return PRESETS["nominal"].run()


def test_nominal_preset_tracks(nominal):
    # Table 2 gives σ_e = 0.05 for the proposed method over the nominal experiment, 0.40 for
    # PID; this reproduction measures σ_e = 0.0127 over 20 s of our Fig. 3 steps. The paper's
    # value is the bound (4x margin). It does not by itself prove the adaptation works: with
    # the estimates frozen at P̂ = 0 the feedback alone reaches 0.0213, see the next test.
    assert nominal.success and nominal.message == "completed"
    m = nominal.metrics(PRESETS["nominal"].events())
    assert m["sigma_e"] < 0.05
    assert m["max_abs_e_eps"] < 0.1 and m["max_abs_e_psi"] < 0.1
    # Errors converge after each step (Fig. 4a): small at the end of the run.
    assert np.abs(nominal.errors[-100:]).max() < 5e-3
    assert m["saturation_fraction"] < 0.05


def test_adaptation_improves_on_frozen_estimates(nominal):
    # Same preset with γ → 0 (P̂ stays 0). Measured: σ_e 0.0213 vs 0.0127, all of it in the
    # pitch axis (σ_e,θ 0.0116 vs 0.0024: P̂_θ supplies the θ̈_r feedforward); the roll and yaw
    # estimates move too slowly in 20 s to matter (final P̂ = 0.0024, −0.93, 0.020 against
    # Eq. 10's 1.568, −4.41, 1.568), so their σ_e parts are within 10 %.
    frozen = dataclasses.replace(
        PRESETS["nominal"], controller=AdaptiveController(gamma=(1e-12,) * 4)
    ).run()
    assert frozen.success
    m, f = nominal.metrics(), frozen.metrics()
    assert f["sigma_e"] > 1.3 * m["sigma_e"]
    assert f["sigma_e_theta"] > 3.0 * m["sigma_e_theta"]
    # The estimates move toward Eq. 10 from 0 (P̂_θ overshoots: 0.70 against 0.265).
    true = nominal.info.true_params
    for name, value in zip(REGRESSOR_NAMES, true, strict=True):
        assert nominal.signals[name][-1] * value > 0, name


def test_nominal_run_records_metadata_for_the_estimate_errors(nominal):
    meta = nominal.info.as_dict()
    assert meta["scenario"] == "nominal" and meta["controller"] == "adaptive"
    assert meta["true_params"] == HeliParams().regressor_params().tolist()
    assert meta["param_names"] == list(REGRESSOR_NAMES)
    m = nominal.metrics()
    for i, name in enumerate(REGRESSOR_NAMES):
        true = meta["true_params"][i]
        expected = abs(nominal.signals[name][-1] - true) / abs(true)
        assert m[f"{name}_rel_error"] == pytest.approx(expected, rel=1e-15)
    # Not asserted, measured: after 20 s the estimates are still far from Eq. 10
    # (relative errors 0.998, 0.789, 0.987, 1.654), unlike the convergence of Fig. 5.


def test_preset_definitions_follow_section_4():
    assert PRESETS["mass-x2"].plant == HeliParams().with_mass_factor(2.0)
    assert PRESETS["mass-half"].plant == HeliParams().with_mass_factor(0.5)
    assert PRESETS["initial-conditions"].x0 == (0.25, 0.25, 0.25, 0.0, 0.0, 0.0)
    assert PRESETS["initial-conditions"].duration == 3.0
    jumps = PRESETS["disturbances"].disturbances.jumps
    assert [(j.time, j.axis, j.value) for j in jumps] == [
        (4.0, "psi", 1.0), (9.0, "theta", 1.0), (14.0, "eps", 1.0)
    ]  # fmt: skip
    # Roll settles after its own steps and the jumps, yaw likewise, pitch after every step.
    assert PRESETS["disturbances"].events() == {
        "eps": [2.5, 4.0, 8.5, 9.0, 14.0, 16.0],
        "psi": [1.0, 4.0, 7.0, 9.0, 13.0, 14.0],
        "theta": [1.0, 2.5, 4.0, 7.0, 8.5, 9.0, 13.0, 14.0, 16.0],
    }
    c = PRESETS["nominal"].controller
    assert (c.eta, c.K, c.gamma, c.limit) == (
        (40.0, 12.0, 16.0), (25.0, 2.5, 3.0), (4.5e-2, 0.3, 8e-3, 5e-2), 20.0
    )  # fmt: skip
    assert c.p_hat0 == (0.0,) * 4 and PRESETS["nominal"].fs == 100.0


@pytest.mark.parametrize("name", ["mass-half", "sine"])
def test_other_presets_track(name):
    # Measured σ_e: mass-half 0.0154, sine 0.0105. (mass-x2 completes but with σ_e = 0.228,
    # 18x the nominal value, not asserted.)
    r = PRESETS[name].run()
    assert r.success
    assert r.metrics()["sigma_e"] < 0.05


def test_initial_conditions_preset_loses_control_unlike_fig8():
    # Reproduction gap: Sec. 4.2.4 / Fig. 8 says all angles converge quickly from
    # ε = ψ = θ = 0.25 rad. As printed, v1 crosses zero, θ* swings towards ±π/2 and the pitch
    # error passes the engine's π/2 bound: the run loses control at 1.01 s (the report's
    # claim on Fig. 8 "does not hold" and its diagnosis say so).
    r = PRESETS["initial-conditions"].run()
    assert not r.success
    assert r.message == "pitch tracking error exceeded 1.57 rad at t = 1.01 s"


# ---------------------------------------------------------------- scenario files

VALID = """
base = "nominal"
name = "heavier-and-slower"
description = "doubled mass, softer roll gain"
duration = 5.0
fs = 200
substeps = 4
x0 = [0.1, 0, 0, 0, 0, 0]

[plant]
mass_factor = 2.0
L_h = 0.2

[controller]
K = [20.0, 2.0, 3.0]
saturation = "inputs"
theta_derivative = "filter"

[reference.psi.steps]
times = [1.0, 3.0]
levels = [0.3, 0.0]
omega_n = 3.0

[[reference.eps.sine]]
amplitude = 0.1
frequency = 0.5

[[disturbances.jumps]]
time = 2.0
axis = "psi"
value = 0.5

[[disturbances.torques]]
axis = "theta"
value = 0.01
start = 1.0
end = 1.5

[[disturbances.offsets]]
axis = "eps"
value = 0.02

[limits]
max_rate = 30.0
"""


def expected_valid():
    return dataclasses.replace(
        PRESETS["nominal"],
        name="heavier-and-slower",
        description="doubled mass, softer roll gain",
        duration=5.0,
        fs=200.0,
        substeps=4,
        x0=(0.1, 0.0, 0.0, 0.0, 0.0, 0.0),
        plant=HeliParams(L_h=0.2).with_mass_factor(2.0),
        controller=AdaptiveController(
            K=(20.0, 2.0, 3.0), saturation="inputs", theta_derivative="filter"
        ),
        reference=Reference(
            eps=(Sine(amplitude=0.1, frequency=0.5),),
            psi=(Steps(times=(1.0, 3.0), levels=(0.3, 0.0), omega_n=3.0),),
        ),
        disturbances=Disturbances(
            jumps=(StateJump(2.0, "psi", 0.5),),
            torques=(InputTorque("theta", 0.01, start=1.0, end=1.5),),
            offsets=(MeasurementOffset("eps", 0.02),),
        ),
        limits=Limits(max_rate=30.0),
    )


def write(tmp_path, text, name="case.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_valid_file_builds_the_expected_scenario(tmp_path):
    s = load(write(tmp_path, VALID))
    assert s == expected_valid()
    assert resolve(str(tmp_path / "case.toml")) == s
    # Untouched controller gains come from the base preset's controller.
    assert s.controller.eta == PRESETS["nominal"].controller.eta
    assert s.events() == {"eps": [2.0], "psi": [1.0, 2.0, 3.0], "theta": [1.0, 2.0, 3.0]}


def test_sections_override_the_base_as_documented():
    base = PRESETS["mass-x2"]
    s = from_dict({"base": "mass-x2", "controller": {"limit": 30.0}, "reference": {"eps": {}}})
    # [controller] overrides one field of the base controller; [reference] replaces the base's.
    assert s.controller == dataclasses.replace(base.controller, limit=30.0)
    assert s.reference == Reference()
    assert s.plant == base.plant and s.name == "mass-x2" and s.description == base.description


def test_file_without_base_starts_from_defaults_and_takes_its_name_from_the_file(tmp_path):
    s = load(write(tmp_path, "duration = 1.5\n", name="short-hover.toml"))
    assert s == scenarios.Scenario("short-hover", duration=1.5)


def test_resolve_preset_names():
    assert resolve("nominal") is PRESETS["nominal"]
    with pytest.raises(ConfigError, match=r"'nominl'.*valid: \['disturbances'"):
        resolve("nominl")


@pytest.mark.parametrize(
    "data, match",
    [
        ({"durration": 1.0}, r"unknown key\(s\) \['durration'\] in the scenario file"),
        ({"plant": {"mass": 2.0}}, r"unknown key\(s\) \['mass'\] in \[plant\]"),
        ({"plant": {"M_h": "heavy"}}, r"\[plant\]\.M_h must be a number, got 'heavy'"),
        ({"plant": {"J_eps": -1.0}}, r"\[plant\].*'J_eps' must be > 0"),
        ({"plant": {"preset": "no-such"}}, r"\[plant\]\.preset 'no-such' is unknown"),
        ({"duration": "long"}, r"duration must be a number, got 'long'"),
        ({"duration": 0}, r"duration must be > 0"),
        ({"fs": math.inf}, r"fs must be a finite number"),
        ({"substeps": 2.5}, r"substeps must be an integer >= 1, got 2.5"),
        ({"seed": -1}, r"seed must be an integer >= 0, got -1"),
        ({"seed": True}, r"seed must be an integer >= 0, got True"),
        (
            {"controller": {"name": "no-such"}},
            r"\[controller\]: unknown controller name 'no-such'.*adaptive",
        ),
        ({"controller": {"Kp": 1.0}}, r"\[controller\]: unknown gain\(s\) \['Kp'\]"),
        ({"controller": {"limit": "20"}}, r"limit must be a number, got '20'"),
        ({"controller": {"saturation": "hard"}}, r"saturation 'hard' is not valid.*virtual"),
        ({"controller": {"gamma": [1.0, 2.0]}}, r"gamma needs 4 numbers"),
        ({"x0": [0, 0, 0]}, r"x0 needs 6 numbers, got 3"),
        ({"x0": [0, 0, 0, 0, 0, "a"]}, r"x0\[5\] must be a number"),
        ({"reference": {"roll": {}}}, r"unknown key\(s\) \['roll'\] in \[reference\]"),
        ({"reference": {"eps": {"ramp": {}}}}, r"\['ramp'\] in \[reference\.eps\]"),
        (
            {"reference": {"eps": {"steps": {"times": [1.0], "levels": [1, 2]}}}},
            r"\[reference\.eps\]\.steps.*equal lengths",
        ),
        (
            {"disturbances": {"jumps": [{"time": 1.0, "axis": "yaw", "value": 1.0}]}},
            r"#1.*'yaw' is not valid; valid: \['eps'",
        ),
        ({"disturbances": {"jumps": {"time": 1.0}}}, r"\[\[disturbances\.jumps\]\]"),
        ({"disturbances": {"noise": []}}, r"\['noise'\] in \[disturbances\]"),
        ({"limits": {"max_pitch": 0}}, r"\[limits\].*max_pitch"),
        ({"base": "nominl"}, r"unknown scenario preset 'nominl'"),
    ],
)
def test_invalid_scenarios_are_config_errors_naming_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(data)


def test_invalid_toml_and_missing_file(tmp_path):
    bad = write(tmp_path, "duration = = 3\n", name="broken.toml")
    with pytest.raises(ConfigError, match=r"broken\.toml: invalid TOML"):
        load(bad)
    missing = tmp_path / "nowhere.toml"
    with pytest.raises(ConfigError, match=r"nowhere\.toml' does not exist"):
        load(missing)
    with pytest.raises(ConfigError, match="does not exist"):
        resolve(str(missing))


@pytest.mark.parametrize("value", [5.0, "abc", "123"])
def test_scalar_or_string_gain_is_config_error(value):
    with pytest.raises(ConfigError, match=r"\[controller\].*K"):
        from_dict({"controller": {"K": value}})


@pytest.mark.parametrize(
    "data, match",
    [
        ({"reference": {"eps": {"sine": [{"amplitude": 0.1}]}}}, "frequency"),
        ({"reference": {"eps": {"steps": {"times": [1.0]}}}}, "levels"),
        ({"reference": {"eps": {"steps": {"times": 1.0, "levels": 0.1}}}}, "times"),
        ({"disturbances": {"jumps": [{"time": 1.0, "axis": "psi"}]}}, "value"),
    ],
)
def test_missing_or_scalar_table_entries_are_config_errors(data, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(data)

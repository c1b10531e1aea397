"""One name per option: the old spellings are refused wherever a user gives controller
options (make_controller, scenario files, --set, sweep variables), naming the new one."""

import pytest

from heli3dof.controllers import make_controller
from heli3dof.controllers.registry import RENAMED, renamed
from heli3dof.errors import ConfigError
from heli3dof.scenario import from_dict
from heli3dof.scenario.paths import override
from heli3dof.scenario.presets import preset
from heli3dof.sweep.spec import from_dict as sweep_from_dict

# (controller, old name, new name, a valid value)
CASES = [
    ("adaptive-lab", "min_thrust", "min_v1_fraction", 0.1),
    ("adaptive", "v1_min", "min_v1", 0.5),
    ("adaptive-robust", "ff_rate", "feedforward_rate_limit", 2.0),
    ("adaptive-lab", "ff_rate", "feedforward_rate_limit", 2.0),
    ("rbf-adaptive", "ff_rate", "feedforward_rate_limit", 2.0),
    ("adaptive", "p_lo", "p_min", [0.0] * 4),
    ("backstepping", "p_hi", "p_max", [9.0] * 4),
]


def _message(old, new):
    return f"option '{old}' was renamed to '{new}'"


@pytest.mark.parametrize(("name", "old", "new", "value"), CASES)
def test_make_controller_refuses_an_old_name_and_accepts_the_new(name, old, new, value):
    with pytest.raises(ConfigError, match=_message(old, new)):
        make_controller(name, **{old: value})
    value = tuple(value) if isinstance(value, list) else value
    assert getattr(make_controller(name, **{new: value}), new) == value


@pytest.mark.parametrize(("name", "old", "new", "value"), CASES)
def test_a_scenario_file_refuses_an_old_name(name, old, new, value):
    with pytest.raises(ConfigError, match=_message(old, new)):
        from_dict({"base": "nominal", "controller": {"name": name, old: value}})
    doc = from_dict({"base": "nominal", "controller": {"name": name, new: value}})
    assert getattr(doc.controller, new) == (tuple(value) if isinstance(value, list) else value)


@pytest.mark.parametrize(("name", "old", "new", "value"), CASES)
def test_set_and_sweep_variables_refuse_an_old_name(name, old, new, value):
    base = from_dict({"base": "nominal", "controller": {"name": name}})
    message = rf"^--set 'controller\.{old}': " + _message(old, new)
    with pytest.raises(ConfigError, match=message):
        override(base, {f"controller.{old}": value})
    path = f"controller.{old}" + ("[0]" if isinstance(value, list) else "")
    sweep = {"base": "nominal", "controllers": [name], "runs": 2, "seed": 1,
             "vary": {path: {"uniform": [0.1, 0.2]}}}  # fmt: skip
    with pytest.raises(ConfigError, match=_message(old, new)):
        sweep_from_dict(sweep)


def test_an_old_name_the_controller_never_had_is_an_unknown_gain():
    # adaptive has no min_v1_fraction (its floor is min_v1, in N): no "renamed" promise
    with pytest.raises(ConfigError, match=r"unknown gain\(s\) \['min_thrust'\]"):
        make_controller("adaptive", min_thrust=0.1)
    assert renamed(preset("nominal").controller, "min_thrust") is None
    # every new name is an option of some registered controller
    from heli3dof.controllers.registry import CONTROLLERS

    for old, new in RENAMED.items():
        assert any(renamed(cls, old) == new for cls, _ in CONTROLLERS.values()), old


def test_the_cli_refuses_an_old_name_in_one_line(capsys):
    from heli3dof.cli import main

    argv = ["run", "nominal", "--controller", "adaptive-lab", "--set", "controller.min_thrust=0.1"]
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        "heli3dof: error: --set 'controller.min_thrust': option 'min_thrust' was renamed to "
        "'min_v1_fraction'\n"
    )

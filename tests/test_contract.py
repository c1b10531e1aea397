"""The own-controller contract: check_controller's warning when θ* looks inconsistent with
the pitch (σ_e and the loss rule read e_θ = θ − θ*)."""

import warnings
from dataclasses import dataclass

import numpy as np
import pytest

from examples.my_controller import PD
from heli3dof.controllers import check_controller, make_controller
from heli3dof.errors import Heli3dofWarning


@dataclass(frozen=True)
class StateFeedback:
    """A full-state law that commands no pitch; records θ* as ``record`` says."""

    record: str = "zero"  # "zero": θ* = 0; "theta": θ* = θ (the contract)
    declare: bool = True  # pitch_command = False
    name: str = "state-feedback"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    @property
    def pitch_command(self):
        return not self.declare

    def init(self, dt):
        return None

    def step(self, t, y, ref, state):
        u1 = 4.4 - 30.0 * (y[0] - ref[0]) - 10.0 * y[3]
        u2 = 2.0 * (y[1] - ref[1]) - 8.0 * y[2] - 2.0 * y[5]
        theta_star = y[2] if self.record == "theta" else 0.0
        return (u1, u2), state, (u1, 0.0, theta_star, 0.0)


def _warnings(obj):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_controller(obj, step=True)
    return [str(w.message) for w in caught if issubclass(w.category, Heli3dofWarning)]


def test_autopilot_and_builtin_controllers_pass_silently():
    assert _warnings(PD()) == []
    assert not [w for w in _warnings(make_controller("lqr")) if "θ*" in w]
    assert not [w for w in _warnings(make_controller("adaptive")) if "θ*" in w]


def test_theta_star_zero_without_a_pitch_command_is_flagged():
    found = _warnings(StateFeedback(record="zero", declare=False))
    assert any("records θ* = 0" in w and "pitch_command = False" in w for w in found), found


def test_pitch_command_false_needs_theta_star_equal_to_theta():
    found = _warnings(StateFeedback(record="zero", declare=True))
    assert any("sets pitch_command = False but records θ* = 0" in w for w in found), found
    assert not [w for w in _warnings(StateFeedback(record="theta")) if "θ*" in w]


def test_the_flagged_controller_really_inflates_sigma_e():
    # Why the warning matters: the same law, θ* recorded as 0 instead of θ, differs in σ_e by
    # exactly its pitch part.
    import heli3dof

    zero = heli3dof.run("nominal", controller=StateFeedback(record="zero"))
    theta = heli3dof.run("nominal", controller=StateFeedback(record="theta"))
    assert np.array_equal(zero.x, theta.x)
    mz, mt = zero.metrics(), theta.metrics()
    assert mt["sigma_e_theta"] == 0.0
    assert mz["sigma_e"] == pytest.approx(mt["sigma_e"] + mz["sigma_e_theta"], rel=1e-12)
    assert mz["sigma_e_theta"] > 0

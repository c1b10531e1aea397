"""The robust variant (adaptive-robust) on the paper's own experiments (targets T1–T5).

Every target is asserted with the measured figure beside it; the ±2 % gain perturbation
checks where the tuned point is robust (T4) and pins where it is not (the disturbances run).
"""

import dataclasses

import numpy as np
import pytest

from heli3dof.analysis.events import recovery_after
from heli3dof.controllers import make_controller
from heli3dof.model.params import REGRESSOR_NAMES
from heli3dof.scenario import PAPER_PRESETS, PRESETS

TOL = 0.02  # rad, the band


def run(name, controller="adaptive-robust"):
    scenario = dataclasses.replace(PRESETS[name], controller=make_controller(controller))
    return scenario, scenario.run()


@pytest.fixture(scope="module")
def robust():
    return {name: run(name) for name in PAPER_PRESETS}


def settle(result, start, stop):
    """Seconds after ``start`` from which every |error| stays below TOL until ``stop``."""
    return recovery_after(result.t, np.max(np.abs(result.errors), axis=1), start, stop, TOL)


def test_every_paper_experiment_completes(robust):
    assert all(result.success for _, result in robust.values())
    assert not run("disturbances", "adaptive")[1].success  # the faithful preset does not


def test_errors_recover_within_5_s_after_each_1_rad_jump(robust):
    scenario, result = robust["disturbances"]
    jumps = [j.time for j in scenario.disturbances.jumps]
    times = [settle(result, a, b) for a, b in zip(jumps, [*jumps[1:], np.inf], strict=True)]
    assert max(times) <= 5.0, times  # measured: 4.56, 4.26, 2.00 s
    assert min(times) > 0  # each jump did throw an error out of the band


def test_initial_errors_vanish_within_3_s(robust):
    _, result = robust["initial-conditions"]
    assert np.max(np.abs(result.errors[0])) >= 0.25 - 1e-12
    assert settle(result, 0.0, np.inf) <= 3.0  # measured 1.61 s; the paper preset never


def sigma_e(controller, names=("mass-x2", "mass-half", "sine")):
    return {
        n: dataclasses.replace(PRESETS[n], controller=controller).run().metrics()["sigma_e"]
        for n in names
    }


def test_tracking_bar_of_the_paper_nominal_run(robust):
    bar = run("nominal", "adaptive")[1].metrics()["sigma_e"]  # 0.0127
    sigma = {n: robust[n][1].metrics()["sigma_e"] for n in ("mass-x2", "mass-half", "sine")}
    # Measured: mass-x2 0.0116, mass-half 0.0080, sine 0.0022 (before the yaw-feedforward
    # jerk limit and the plausible projection box: 0.0202, 0.0125, 0.0102).
    assert all(v <= bar for v in sigma.values()), sigma
    assert sigma["mass-x2"] == pytest.approx(0.0116, rel=0.02)


def test_no_pitch_chattering_on_the_mass_presets(robust):
    # The earlier preset (K_θ = 35) drove mass-half into a ±20 N u2 limit cycle (|Δu2| > 20 N
    # on 93 % of the samples); K_θ dt < 2 p_min,θ keeps the sampled pitch loop stable.
    for name in ("mass-x2", "mass-half", "nominal", "sine"):
        u2 = robust[name][1].u[:, 1]
        assert np.mean(np.abs(np.diff(u2)) > 20.0) < 0.01, name  # measured ≤ 0.4 %


def _perturbed(controller, rel=0.02):
    for key in ("eta", "K", "gamma", "pitch_limit", "min_v1", "feedforward_rate_limit"):
        value = getattr(controller, key)
        for i in range(len(value) if isinstance(value, tuple) else 1):
            for factor in (1 - rel, 1 + rel):
                if isinstance(value, tuple):
                    new = tuple(v * factor if j == i else v for j, v in enumerate(value))
                else:
                    new = value * factor
                yield f"{key}[{i}]x{factor}", dataclasses.replace(controller, **{key: new})


def test_t4_holds_with_each_gain_moved_2_percent():
    bar = run("nominal", "adaptive")[1].metrics()["sigma_e"]
    worst = max(max(sigma_e(c).values()) for _, c in _perturbed(make_controller("adaptive-robust")))
    assert worst <= bar  # measured worst 0.0120 (mass-x2, η_ψ −2 %)


def test_disturbance_run_is_sensitive_to_2_percent_gain_changes():
    # Not robust (measured): η_θ +2 % or θ_max +2 % lose control after the 1 rad jumps (the
    # pitch leaves ±π/2), η_ψ −2 % or θ_max −2 % too (the pitch error passes π/2 at ≈ 7 s).
    # Pinned so a fix shows.
    scenario = PRESETS["disturbances"]
    lost = [
        label for label, c in _perturbed(make_controller("adaptive-robust"))
        if not dataclasses.replace(scenario, controller=c).run().success
    ]  # fmt: skip
    assert lost == ["eta[1]x0.98", "eta[2]x1.02", "pitch_limit[0]x0.98", "pitch_limit[0]x1.02"]


def converged_from(result):
    """Time from which every estimate stays within 10 % of its true value (inf: never)."""
    true = result.info.true_params
    p_hat = np.column_stack([result.signals[n] for n in REGRESSOR_NAMES])
    bad = np.flatnonzero(np.any(np.abs(p_hat - true) > 0.1 * np.abs(true), axis=1))
    if bad.size == 0:
        return 0.0
    return np.inf if bad[-1] + 1 >= result.t.size else result.t[bad[-1] + 1]


def test_t5_is_sensitive_to_2_percent_gain_changes():
    # Measured: only K_ψ +2 % keeps an estimate outside 10 % to the end of the 120 s run.
    # Pinned so a change shows either way.
    scenario = PRESETS["excitation"]
    never = [
        label for label, c in _perturbed(make_controller("adaptive-robust"))
        if converged_from(dataclasses.replace(scenario, controller=c).run()) == np.inf
    ]  # fmt: skip
    assert never == ["K[1]x1.02"]


def test_estimates_converge_under_persistent_excitation_where_the_paper_s_do_not():
    assert converged_from(run("excitation")[1]) <= 70.0  # measured 63.2 s (before: 77.3 s)
    assert converged_from(run("excitation", "adaptive")[1]) == np.inf

"""The robust variant (adaptive-robust) on the paper's own experiments (issue 4 targets).

Each target is asserted where our measurements say it holds; where it does not (σ_e on the
doubled mass), the test pins the measured gap so a change that closes or widens it shows.
"""

import dataclasses

import numpy as np
import pytest

from heli3dof.controllers import make_controller
from heli3dof.scenarios import PAPER_PRESETS, PRESETS

TOL = 0.02  # rad, the band


def run(name, controller="adaptive-robust"):
    scenario = dataclasses.replace(PRESETS[name], controller=make_controller(controller))
    return scenario, scenario.run()


@pytest.fixture(scope="module")
def robust():
    return {name: run(name) for name in PAPER_PRESETS}


def settle(result, start, stop):
    """Seconds after ``start`` from which every |error| stays below TOL until ``stop``."""
    t, e = result.t, np.max(np.abs(result.errors), axis=1)
    inside = (t >= start) & (t < stop)
    big = np.flatnonzero(inside & (e >= TOL))
    if big.size == 0:
        return 0.0
    nxt = big[-1] + 1
    return np.inf if nxt >= t.size or t[nxt] >= stop else t[nxt] - start


def test_every_paper_experiment_completes(robust):
    assert all(result.success for _, result in robust.values())
    assert not run("disturbances", "adaptive")[1].success  # the faithful preset does not


def test_errors_recover_within_5_s_after_each_1_rad_jump(robust):
    scenario, result = robust["disturbances"]
    jumps = [j.time for j in scenario.disturbances.jumps]
    times = [settle(result, a, b) for a, b in zip(jumps, [*jumps[1:], np.inf], strict=True)]
    assert max(times) <= 5.0, times  # measured: 4.56, 4.34, 1.88 s
    assert min(times) > 0  # each jump did throw an error out of the band


def test_initial_errors_vanish_within_3_s(robust):
    _, result = robust["initial-conditions"]
    assert np.max(np.abs(result.errors[0])) >= 0.25 - 1e-12
    assert settle(result, 0.0, np.inf) <= 3.0  # measured 2.47 s; the paper preset never


def test_tracking_bar_of_the_paper_nominal_run(robust):
    bar = run("nominal", "adaptive")[1].metrics()["sigma_e"]  # 0.0127
    sigma = {n: robust[n][1].metrics()["sigma_e"] for n in ("mass-x2", "mass-half", "sine")}
    assert sigma["sine"] <= bar and sigma["mass-half"] <= bar
    # Not met on the doubled mass (see the report): pinned so a change shows either way.
    assert sigma["mass-x2"] == pytest.approx(0.0202, rel=0.05)
    assert sigma["mass-x2"] > bar


def test_estimates_converge_under_persistent_excitation_where_the_paper_s_do_not():
    def converged_from(result):
        true = np.array(result.meta["true_params"])
        names = result.meta["param_names"]
        p_hat = np.column_stack([result.signals[n] for n in names])
        bad = np.flatnonzero(np.any(np.abs(p_hat - true) > 0.1 * np.abs(true), axis=1))
        return (
            0.0
            if bad.size == 0
            else (np.inf if bad[-1] + 1 >= result.t.size else result.t[bad[-1] + 1])
        )

    assert converged_from(run("excitation")[1]) <= 80.0  # measured 77.3 s
    assert converged_from(run("excitation", "adaptive")[1]) == np.inf

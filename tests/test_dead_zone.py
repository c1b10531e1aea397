"""The adaptive controller's dead zone (``dead_zone``): no adaptation of an axis's estimates
while |s| < s_0 on that axis. It is written once, in ``adaptive.adaptive_law``, which the
single-run loop and the lane batch both run."""

import dataclasses

import numpy as np
import pytest

from heli3dof.errors import ConfigError
from heli3dof.scenario.presets import PRESETS
from heli3dof.sim.engine import simulate, simulate_batch

AXES = {"P_eps_J": "s_eps", "P_eps_G": "s_eps", "P_psi": "s_psi", "P_theta": "s_theta"}


def _run(controller, duration=4.0):
    s = PRESETS["nominal"]
    return simulate(s.plant, controller, s.reference, duration=duration, x0=s.x0)


def test_the_estimates_move_only_at_samples_outside_the_dead_zone():
    base = PRESETS["nominal"].controller
    dead = 0.05
    r = _run(dataclasses.replace(base, dead_zone=dead))
    for estimate, s in AXES.items():
        p, slide = r.signals[estimate], r.signals[s]
        inside = np.abs(slide[:-1]) < dead
        assert inside.any() and (~inside).any(), estimate
        np.testing.assert_array_equal(p[1:][inside], p[:-1][inside], err_msg=estimate)
        assert (p[1:][~inside] != p[:-1][~inside]).any(), estimate


def test_a_dead_zone_wider_than_every_sliding_variable_freezes_the_estimates():
    base = PRESETS["nominal"].controller
    off = _run(base)
    r = _run(dataclasses.replace(base, dead_zone=1e9))
    for estimate, s in AXES.items():
        assert np.abs(off.signals[s]).max() < 1e9
        p0 = base.p_hat0[list(AXES).index(estimate)]
        np.testing.assert_array_equal(r.signals[estimate], p0)
        assert (off.signals[estimate] != p0).any()


def test_zero_is_the_paper_law_bit_for_bit():
    base = PRESETS["nominal"].controller
    a, b = _run(base, 2.0), _run(dataclasses.replace(base, dead_zone=0.0), 2.0)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)


def test_the_lane_batch_runs_the_same_dead_zone():
    s = PRESETS["disturbances"]
    controller = dataclasses.replace(s.controller, dead_zone=0.02)
    plants = [s.plant.with_mass_factor(f) for f in (0.6, 1.0, 2.5)]
    a, b = (
        simulate_batch(plants, controller, s.reference, duration=5.0, x0=s.x0,
                       disturbances=s.disturbances, keep_series=True, parallel=False,
                       method=m)
        for m in ("scalar", "lanes")
    )  # fmt: skip
    for name in ("status", "samples", "metrics", "x", "u", "signals"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("value", [-0.1, float("nan"), "wide"])
def test_a_bad_dead_zone_is_a_config_error(value):
    with pytest.raises(ConfigError, match="dead_zone"):
        dataclasses.replace(PRESETS["nominal"].controller, dead_zone=value)

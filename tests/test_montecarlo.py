"""Monte Carlo robustness on the sweep machinery: draws, determinism, agreement with single
runs."""

import dataclasses

import numpy as np
import pytest

from heli3dof.errors import ConfigError
from heli3dof.model.params import HeliParams
from heli3dof.scenario import PRESETS
from heli3dof.studies.montecarlo import UNCERTAIN, monte_carlo
from heli3dof.sweep.sampling import run_scenario

SHORT = dataclasses.replace(PRESETS["nominal"], duration=2.0)


def test_plants_stay_within_the_spread_use_it_and_keep_g():
    mc = monte_carlo(SHORT, ["pid"], runs=200, seed=3)
    base = HeliParams()
    for name in UNCERTAIN:
        ratio = mc.column(f"plant.{name}", "pid") / getattr(base, name)
        assert ratio.min() >= 0.5 and ratio.max() <= 1.5
        assert ratio.max() - ratio.min() > 0.8  # the draws use the whole range
    assert all(run_scenario(mc.spec, i, "pid").plant.g == base.g for i in (0, 7))
    x0 = np.column_stack([mc.column(f"x0[{i}]", "pid") for i in range(3)])
    assert np.abs(x0).max() <= 0.25 and np.abs(x0).max() > 0.2


def test_same_seed_same_runs_shared_draws_and_a_summary_of_the_rows():
    a = monte_carlo(SHORT, ["adaptive", "pid"], runs=16, seed=7)
    b = monte_carlo(SHORT, ["adaptive", "pid"], runs=16, seed=7)
    c = monte_carlo(SHORT, ["adaptive"], runs=16, seed=8)
    for key in ("plant.M_h", "x0[0]", "sigma_e", "success"):
        np.testing.assert_array_equal(a.rows[key], b.rows[key])
    # Both controllers meet the same plants; another seed draws others.
    np.testing.assert_array_equal(
        a.column("plant.J_psi", "adaptive"), a.column("plant.J_psi", "pid")
    )
    assert not np.array_equal(a.column("x0[0]", "adaptive"), c.column("x0[0]", "adaptive"))
    rows = a.summary()
    assert [r["controller"] for r in rows] == ["adaptive", "pid"]
    for r in rows:
        ok = a.column("success", r["controller"]).astype(bool)
        assert r["runs"] == 16 and r["success_rate"] == ok.mean()
        assert r["sigma_e_q50"] == np.quantile(a.column("sigma_e", r["controller"])[ok], 0.5)
    # Measured: ±50 % plants with 0.25 rad initial errors lose the paper preset often.
    assert rows[0]["success_rate"] < rows[1]["success_rate"]


def test_a_monte_carlo_run_equals_its_single_run():
    mc = monte_carlo(SHORT, ["pid"], runs=6, seed=2)
    for i in range(6):
        single = run_scenario(mc.spec, i, "pid").run()
        assert bool(mc.rows["success"][i]) == single.success
        assert mc.rows["sigma_e"][i] == single.metrics()["sigma_e"] or not single.success


def test_an_unknown_controller_is_refused_before_anything_runs():
    with pytest.raises(ConfigError, match="unknown controller name 'pdi'"):
        monte_carlo(SHORT, ["pdi"], runs=4, seed=1)

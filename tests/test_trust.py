"""Trustworthy results: inputs that would crash, hang or exhaust memory are ConfigErrors naming
the value; what the tool prints (file names, messages) is what happened."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.controllers.base import check_controller
from heli3dof.errors import ConfigError, Heli3dofWarning
from heli3dof.io import file_stem
from heli3dof.model.disturbances import Disturbances, StateJump
from heli3dof.model.extensions import PlantExtensions
from heli3dof.model.params import HeliParams
from heli3dof.model.references import Reference, Sine
from heli3dof.model.sensors import Sensors
from heli3dof.plots import response_figure
from heli3dof.scenario import PRESETS, from_dict
from heli3dof.sim import checks
from heli3dof.sim.engine import simulate, simulate_batch

P = HeliParams()
SHORT = dataclasses.replace(PRESETS["nominal"], duration=1.0)


class Hover:
    """A plain-Python controller (not a dataclass) holding the hover thrust."""

    name = "hover"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def __init__(self, returns=None):
        self.returns = returns

    def init(self, dt):
        return 0

    def step(self, t, y, ref, state):
        if self.returns is not None:
            return self.returns
        return (P.hover_thrust, 0.0), state, np.array([P.hover_thrust, 0.0, 0.0, 0.0])

    def __repr__(self):
        return "Hover()"


# ---------------------------------------------------------------- timing and budget


@pytest.mark.parametrize("duration, fs", [(1e-9, 100.0), (20.0, 0.01)])
def test_a_run_of_fewer_than_two_samples_is_refused(duration, fs):
    with pytest.raises(ConfigError, match="a run needs at least two samples"):
        dataclasses.replace(SHORT, duration=duration, fs=fs).run()


@pytest.mark.parametrize(
    "change, match",
    [
        ({"duration": 1e9}, r"samples per run, beyond the budget of 1e\+08"),
        ({"fs": 1e300}, "beyond the budget"),
        ({"substeps": 10**9}, "substeps 1000000000 is beyond the budget of 10000"),
        ({"duration": 1.2e5, "substeps": 9000}, r"RK4 steps, beyond the budget"),
    ],
)
def test_resource_bombs_are_refused_before_anything_is_allocated(change, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(SHORT, **change).run()


def test_the_memory_budget_covers_kept_batch_series_and_can_be_raised():
    plants = [P] * 200
    kw = dict(duration=100.0, keep_series=True)
    with checks.budget_of(checks.Budget(max_memory=2**20)):
        with pytest.raises(ConfigError, match=r"GiB of series and tables, beyond the budget"):
            simulate_batch(plants, make_controller("pid"), SHORT.reference, **kw)
        simulate_batch(plants[:1], make_controller("pid"), SHORT.reference, duration=1.0)
    assert checks.budget() == checks.DEFAULT  # restored


def test_a_delay_as_long_as_the_run_is_refused():
    with pytest.raises(ConfigError, match="sensors.delay 1000000000 samples is as long as the run"):
        dataclasses.replace(SHORT, sensors=Sensors(delay=10**9)).run()


def test_a_sine_above_nyquist_is_refused():
    fast = Reference(eps=(Sine(0.1, 400.0),))
    with pytest.raises(ConfigError, match=r"frequency 400 rad/s is at or above the Nyquist"):
        dataclasses.replace(SHORT, reference=fast).run()


def test_a_disturbance_after_the_end_is_a_warning_not_silence():
    late = Disturbances(jumps=(StateJump(5.0, "psi", 1.0),))
    with pytest.warns(Heli3dofWarning, match=r"jumps\[0\].time 5 s is after the end.*never acts"):
        r = dataclasses.replace(SHORT, disturbances=late).run()
    assert r.success


def test_a_plant_time_constant_the_integrator_cannot_resolve_is_refused_with_the_fix():
    fast = dataclasses.replace(SHORT, extensions=PlantExtensions(rotor_lag=3e-4))
    with pytest.raises(ConfigError, match=r"rotor_lag gives a time constant of 0.0003 s.*"
                                          r"use substeps >= 34"):  # fmt: skip
        fast.run()
    assert dataclasses.replace(fast, substeps=34).run().success  # the fix works
    sticky = PlantExtensions(viscous=(0.0, 0.0, 100.0))  # J_θ/b = 4.5e-4 s
    with pytest.raises(ConfigError, match=r"viscous\[2\] \(J_theta/b\).*substeps >= 23"):
        dataclasses.replace(SHORT, extensions=sticky).run()


# ---------------------------------------------------------------- degenerate designs, names


def test_a_failing_riccati_solve_is_a_config_error_naming_the_weights():
    with pytest.raises(ConfigError, match=r"lqr weights q=.*r=\(1e-30, 1e-30\)"):
        make_controller("lqr", r=(1e-30, 1e-30))
    with pytest.raises(ConfigError, match="sensors.kalman_accel_psd 1e\\+300"):
        dataclasses.replace(SHORT, sensors=Sensors(rates="kalman", kalman_accel_psd=1e300)).run()


@pytest.mark.parametrize(
    "doc, match",
    [
        ({"base": ["nominal"]}, "unknown scenario preset"),
        ({"base": "nominal", "plant": {"preset": ["paper"]}}, r"\[plant\].preset"),
        ({"base": "nominal", "controller": {"name": {"a": 1}}}, "unknown controller name"),
        ({"base": "nominal", "sensors": {"rates": ["kalman"]}}, "sensors.rates"),
    ],
)
def test_a_list_or_table_where_a_name_is_expected_is_a_config_error(doc, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(doc)


# ---------------------------------------------------------------- files


@pytest.mark.parametrize(
    "name, stem",
    [("/abs/path", "abs-path"), ("../../x", "x"), ("", "run"), ("a\x00b", "a-b"),
     (".hidden", "hidden"), ("nominal", "nominal")],
)  # fmt: skip
def test_file_names_are_safe_and_stay_inside_the_folder(name, stem):
    assert file_stem(name) == stem
    assert "/" not in file_stem(name, "pid") and not file_stem(name).startswith(".")


def test_run_out_writes_inside_out_whatever_the_scenario_name(tmp_path, capsys):
    spec = tmp_path / "evil.toml"
    spec.write_text('base = "nominal"\nname = "../../escape"\nduration = 0.5\n')
    out = tmp_path / "out"
    assert main(["run", str(spec), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["escape-adaptive.csv", "escape-adaptive.json"]
    assert not (tmp_path.parent / "escape-adaptive.csv").exists()


def test_two_controllers_into_one_out_do_not_overwrite_each_other(tmp_path):
    spec = tmp_path / "pid.toml"
    spec.write_text('base = "nominal"\nduration = 0.5\n[controller]\nname = "pid"\n')
    assert main(["run", "nominal", "--out", str(tmp_path)]) == 0
    assert main(["run", str(spec), "--out", str(tmp_path)]) == 0
    assert {"nominal-adaptive.csv", "nominal-pid.csv"} <= {p.name for p in tmp_path.iterdir()}


@pytest.mark.slow
def test_hostile_files_are_one_line_errors_with_exit_2(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    (tmp_path / "folder.toml").mkdir()
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))
    (tmp_path / "bomb.toml").write_text('base = "nominal"\nduration = 1e12\n')
    (tmp_path / "list.toml").write_text('base = ["nominal"]\n')
    (tmp_path / "lag.toml").write_text('base = "nominal"\n[extensions]\nrotor_lag = 1e-5\n')
    (tmp_path / "lqr.toml").write_text(
        'base = "nominal"\n[controller]\nname = "lqr"\nr = [1e-30, 1e-30]\n'
    )
    (tmp_path / "syntax.toml").write_text("base = \n")
    names = ["fifo", "folder", "binary", "bomb", "list", "lag", "lqr", "syntax"]
    for name in names:
        proc = subprocess.run(
            [sys.executable, "-m", "heli3dof.cli", "run", str(tmp_path / f"{name}.toml"),
             "--out", str(tmp_path / "out")],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert proc.returncode == 2, (name, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("heli3dof: error: "), (name, lines)
    assert not (tmp_path / "out").exists()  # nothing written


# ---------------------------------------------------------------- user controllers


def test_check_controller_says_what_an_object_lacks():
    class Nothing:
        pass

    with pytest.raises(ConfigError) as info:
        check_controller(Nothing())
    text = str(info.value)
    assert "a `name`" in text and "`signal_names`" in text and "init(dt)" in text
    assert "step(t, y, ref, state)" in text

    class WrongSignals(Hover):
        signal_names = ("a", "b")

    with pytest.raises(ConfigError, match="starting with .'v1', 'v2', 'theta_star', 'saturated'"):
        simulate(P, WrongSignals(), Reference(), duration=0.5)


@pytest.mark.parametrize(
    "returns, match",
    [
        (((1.0, 2.0), 0), r"must return \(u, state, signals\)"),
        (((1.0, 2.0, 3.0), 0, np.zeros(4)), "returned u with 3 values"),
        (((1.0, 2.0), 0, np.zeros(3)), r"returned 3 signals for 4 signal_names"),
        ((("a", 2.0), 0, np.zeros(4)), "must be numbers"),
    ],
)
def test_a_user_controller_with_wrong_outputs_gets_a_clear_error(returns, match):
    with pytest.raises(ConfigError, match=match):
        simulate(P, Hover(returns), Reference(), duration=0.5)


def test_a_controller_that_is_not_a_dataclass_runs_summarises_and_plots():
    r = simulate(P, Hover(), Reference(), duration=0.5, name="hover")
    assert r.success and r.info.controller_config == "Hover()"
    assert r.summary()["controller_config"] == "Hover()"
    assert response_figure(r) is not None
    assert math.isfinite(r.metrics()["sigma_e"])


def test_a_batch_run_that_did_not_finish_is_a_failed_row_with_its_cause():
    # Every run of a compiled batch starts as NOT_RUN and is overwritten when it ends, so a
    # run whose worker raised can never read as a success with zero samples.
    from heli3dof.analysis.rows import batch_columns
    from heli3dof.sim import kernels
    from heli3dof.sim.engine import Limits
    from heli3dof.sim.result import BatchResult
    from heli3dof.sim.status import Status

    status, samples, metrics = kernels._batch_results(3)
    assert list(status) == [Status.NOT_RUN] * 3 and np.isnan(metrics).all()
    status[1] = Status.COMPLETED
    metrics[1] = 0.0  # a completed run's metrics (a NaN σ_e is never a success)
    batch = BatchResult(status, samples, metrics, 0.01, Limits())
    columns = batch_columns(batch)
    assert list(columns["success"]) == [False, True, False]
    assert columns["message"][0].startswith("not run: the batch engine stopped")

"""The interfaces of issue 14: --controller/--set/--plot/--dump-toml, user controllers
(``module:Class``) everywhere, the Python facade, to_pandas and the JSON summary."""

import dataclasses
import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from cases import same_run

import heli3dof
from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.controllers.base import check_controller
from heli3dof.errors import ConfigError, Heli3dofWarning
from heli3dof.scenario import load, preset, scenario_toml
from heli3dof.scenario.paths import override, parse_value

ROOT = Path(__file__).resolve().parents[1]
PD = "examples.my_controller:PD"


@pytest.fixture
def at_root(monkeypatch):
    """Run from the repository root, where ``examples.my_controller`` is importable."""
    monkeypatch.chdir(ROOT)


def short(name="nominal", **changes):
    return dataclasses.replace(preset(name), **{"duration": 2.0, **changes})


# ---------------------------------------------------------------- user controllers


def test_a_user_controller_by_module_and_class_runs_and_keeps_its_name(at_root):
    ctl = make_controller(PD, kp=(60.0, 25.0, 100.0))
    assert ctl.name == "pd" and ctl.kp == (60.0, 25.0, 100.0)
    check_controller(ctl, step=True)
    result = short(controller=ctl).run()
    assert result.success and result.info.controller_name == "pd"
    assert result.metrics()["sigma_e"] > 0


def test_a_scenario_file_names_a_class_found_in_its_own_folder(tmp_path):
    (tmp_path / "my_ctl_mod.py").write_text((ROOT / "examples" / "my_controller.py").read_text())
    (tmp_path / "run.toml").write_text(
        'base = "nominal"\nduration = 1.0\n[controller]\nclass = "my_ctl_mod:PD"\nhover = 4.3\n'
    )
    scenario = load(tmp_path / "run.toml")
    assert type(scenario.controller).__name__ == "PD" and scenario.controller.hover == 4.3
    # written back as class + fields, and read back to the same scenario
    text = scenario_toml(scenario)
    assert 'class = "my_ctl_mod:PD"' in text
    (tmp_path / "back.toml").write_text(text)
    assert load(tmp_path / "back.toml") == dataclasses.replace(scenario, figure="")


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("no_such_module_xyz:PD", "cannot import 'no_such_module_xyz'"),
        ("examples.my_controller:Nope", "has no 'Nope'"),
        ("examples.my_controller:PD extra", "a user controller is 'module:Class'"),
    ],
)
def test_a_bad_class_spec_says_what_is_wrong(at_root, spec, needle):
    with pytest.raises(ConfigError, match=needle):
        make_controller(spec)


def test_unknown_keyword_arguments_of_a_user_class_are_config_errors(at_root):
    with pytest.raises(ConfigError, match="unexpected keyword argument 'kq'"):
        make_controller(PD, kq=1.0)


def test_check_controller_runs_one_step_and_names_what_is_wrong():
    class Bad:
        name = "bad"
        signal_names = ("v1", "v2", "theta_star", "saturated")

        def init(self, dt):
            return 0

        def step(self, t, y, ref, state):
            return (1.0,), state, (0.0, 0.0, 0.0, 0.0)  # one input instead of two

    check_controller(Bad())  # structurally fine
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ConfigError, match="returned u with 1 values"):
            check_controller(Bad(), step=True)
    assert any(issubclass(w.category, Heli3dofWarning) and "not a dataclass" in str(w.message)
               for w in caught)  # fmt: skip


def test_compare_reports_a_user_controller_by_its_own_name(at_root):
    from heli3dof.studies.compare import run_comparison

    comparison = run_comparison([short()], ["pid", PD])
    assert [r["controller"] for r in comparison.rows] == ["pid", "pd"]
    assert ("nominal", "pd") in comparison.results


# ---------------------------------------------------------------- --set


@pytest.mark.parametrize(
    ("item", "check"),
    [
        ("plant.M_h=1.6", lambda s: s.plant.M_h == 1.6),
        ("plant.mass_factor=2", lambda s: s.plant.M_w == pytest.approx(3.74)),
        ("controller.K[0]=30", lambda s: s.controller.K[0] == 30.0),
        ("x0.eps=0.1", lambda s: s.x0[0] == 0.1),
        ("reference.psi[0].levels[1]=-0.2", lambda s: s.reference.psi[0].levels[1] == -0.2),
        ("extensions.rotor_lag=0.02", lambda s: s.extensions.rotor_lag == 0.02),
        ("sensors.rates=levant", lambda s: s.sensors.rates == "levant"),
        (
            "sensors.counts_per_rev=[4096, 8192, 4096]",
            lambda s: s.sensors.counts_per_rev[1] == 8192,
        ),
        ("duration=5", lambda s: s.duration == 5.0),
        ("limits.max_error=inf", lambda s: math.isinf(s.limits.max_error)),
    ],
)
def test_set_changes_exactly_one_value(item, check):
    s = override(preset("nominal"), [item])
    assert check(s)
    path = item.split("=")[0]
    untouched = {"plant", "controller", "x0", "reference", "extensions", "sensors", "duration",
                 "limits"} - {path.split(".")[0].split("[")[0]}  # fmt: skip
    assert all(getattr(s, k) == getattr(preset("nominal"), k) for k in untouched)


@pytest.mark.parametrize(
    ("item", "needle"),
    [
        ("plant.M_h=-1", "must be > 0"),
        ("plant.foo=1", "unknown field 'foo' of plant"),
        ("duration=-1", "duration must be > 0"),
        ("x0[7]=1", "index 7 out of range"),
        ("plant=1", "names a whole table"),
        ("sensors.rates=fast", "sensors.rates 'fast' is not valid"),
        ("controller.K=[1, 2]", "needs 3 numbers"),
        ("seed=1.5", "seed must be an integer"),
        ("extensions.gyroscopic=1", "must be true or false"),
        ("timing=3", "unknown root 'timing'"),
        ("plant.M_h", "PATH=VALUE"),
        ('x0[0]="a"', "must be a number"),
    ],
)
def test_set_is_validated_like_a_scenario_file(item, needle):
    with pytest.raises(ConfigError, match=needle):
        override(preset("nominal"), [item])


def test_set_values_are_toml():
    assert parse_value("1.6") == 1.6 and parse_value("[1, 2]") == [1, 2]
    assert parse_value("true") is True and parse_value('"pid"') == "pid"
    assert math.isinf(parse_value("inf")) and parse_value("levant") == "levant"


# ---------------------------------------------------------------- --dump-toml


@pytest.mark.parametrize(
    "args",
    [
        ["disturbances", "--controller", "adaptive-robust"],
        ["realistic", "--controller", "pid", "--set", "controller.kp[1]=25", "--set", "seed=3"],
        ["nominal", "--controller", PD, "--set", "plant.mass_factor=1.5", "--set", "x0.psi=0.1"],
        ["sine", "--set", "reference.eps[0].amplitude=0.1", "--set", "limits.max_rate=inf"],
    ],
)
def test_dumped_toml_reproduces_the_run_exactly(args, tmp_path, capsys, at_root):
    assert main(["run", *args, "--set", "duration=2.5", "--dump-toml"]) == 0
    path = tmp_path / "dumped.toml"
    path.write_text(capsys.readouterr().out)
    from heli3dof.api import build_scenario

    overrides = {a.split("=")[0]: parse_value(a.split("=", 1)[1])
                 for a in [*args[1:], "--set", "duration=2.5"][1::2] if "=" in a}  # fmt: skip
    name = args[args.index("--controller") + 1] if "--controller" in args else None
    direct = build_scenario(args[0], name, **overrides)
    back = load(path)
    assert back == dataclasses.replace(direct, figure=back.figure)
    assert same_run(back.run(), direct.run())


# ---------------------------------------------------------------- results


def test_to_pandas_has_every_signal_with_units_and_the_metadata():
    result = short("realistic", controller=make_controller("adaptive-robust")).run()
    df = result.to_pandas()
    cols, data = result.table()
    assert df.index.name == "t" and list(df.columns) == cols[1:]
    assert np.array_equal(df.to_numpy(), data[:, 1:]) and np.array_equal(df.index, result.t)
    units = df.attrs["units"]
    assert set(units) == set(cols) and all(units.values())  # every built-in column has a unit
    assert units["t"] == "s" and units["u1"] == "N" and units["P_eps_G"] == "N"
    assert units["deps"] == "rad/s" and units["y_theta"] == "rad" and units["V"] == "-"
    assert df.attrs["controller"] == "adaptive-robust" and df.attrs["scenario"] == "realistic"
    assert df.attrs["info"]["sensors"]["rates"] == "difference"
    json.dumps(df.attrs)  # JSON-ready


def test_batch_to_pandas_is_one_row_per_run():
    from heli3dof.model.params import HeliParams
    from heli3dof.sim.engine import simulate_batch

    s = short("disturbances", duration=5.0)
    plants = [HeliParams(), HeliParams().with_mass_factor(2.0)]
    batch = simulate_batch(plants, s.controller, s.reference, duration=s.duration,
                           disturbances=s.disturbances, parallel=False)  # fmt: skip
    df = batch.to_pandas()
    assert len(df) == 2 and df.index.name == "run"
    assert list(df["success"]) == list(batch.success)
    assert df.attrs["units"]["sigma_e"] == "rad^2 s" and df.attrs["units"]["t_fail"] == "s"
    single = [dataclasses.replace(s, plant=p).run().metrics()["sigma_e"] for p in plants]
    assert df["sigma_e"].tolist() == pytest.approx(single, rel=1e-12)


def test_plot_returns_the_figure_and_writes_it(tmp_path):
    result = short().run()
    fig = result.plot(path=tmp_path / "r.png")
    assert fig.axes and (tmp_path / "r.png").stat().st_size > 10_000
    assert result.plot("estimates").axes
    with pytest.raises(ConfigError, match="plot kind"):
        result.plot("bode")


def test_json_summary_rebuilds_the_run(tmp_path, capsys):
    args = ["run", "disturbances", "--controller", "adaptive-robust", "--set", "duration=5"]
    assert main([*args, "--out", str(tmp_path), "--plot"]) == 0
    out = capsys.readouterr().out
    for name in ("disturbances-adaptive-robust.csv", "disturbances-adaptive-robust.json",
                 "disturbances-adaptive-robust.png"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 0 and name in out
    summary = json.loads((tmp_path / "disturbances-adaptive-robust.json").read_text())
    assert summary["controller_config"]["pitch_rate_limit"] == "inf"  # not null
    assert set(summary["versions"]) >= {"heli3dof", "python", "numpy", "numba"}
    assert summary["reference"]["psi"][0]["steps"]["levels"] == [0.5, -0.3, 0.0]
    assert summary["disturbances"]["jumps"][0] == {"time": 4.0, "axis": "psi", "value": 1.0}
    assert summary["units"]["e_eps"] == "rad"
    from_checkout = Path(heli3dof.__file__).resolve().parent == ROOT / "src" / "heli3dof"
    if from_checkout and (ROOT / ".git").exists():
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"],
                              capture_output=True, text=True).stdout.strip()  # fmt: skip
        assert summary["git"]["commit"] == head
    elif not from_checkout:  # an installed copy (CI's `pip install .`): the working folder's
        git = summary["git"]  # checkout, when the run starts inside one
        assert git is None or (git["source"] == "working folder" and len(git["commit"]) == 40)
    rebuilt = heli3dof.load_scenario(tmp_path / "disturbances-adaptive-robust.json")
    direct = heli3dof.build_scenario("disturbances", "adaptive-robust", duration=5.0)
    assert rebuilt == dataclasses.replace(direct, figure="")
    table = np.loadtxt(tmp_path / "disturbances-adaptive-robust.csv", delimiter=",", skiprows=1)
    assert np.allclose(table[:, 1:7], rebuilt.run().x, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------- facade


def test_importing_heli3dof_is_light():
    code = ("import sys, heli3dof; print([m for m in ('numpy', 'numba', 'matplotlib', "
            "'heli3dof.sim') if m in sys.modules])")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip() == "[]", done.stderr


def test_facade_exports_and_lazy_names():
    assert set(heli3dof.__all__) == {"__version__", *heli3dof._LAZY}
    assert heli3dof.HeliParams().M_h == 1.42 and "nominal" in heli3dof.presets()
    assert set(heli3dof.list_controllers()) == set(
        heli3dof.make_controller.__globals__["CONTROLLERS"]
    )
    with pytest.raises(AttributeError):
        heli3dof.no_such_name  # noqa: B018


def test_facade_functions_have_real_signatures_and_the_old_calls_warn():
    import inspect

    assert "spec" in inspect.signature(heli3dof.sweep_rows).parameters
    assert inspect.signature(heli3dof.list_controllers).parameters == {}
    assert inspect.ismodule(heli3dof.controllers) and inspect.ismodule(heli3dof.sweep)
    with pytest.warns(DeprecationWarning, match="heli3dof.list_controllers"):
        assert heli3dof.controllers() == heli3dof.list_controllers()
    assert heli3dof.presets() == heli3dof.list_presets()
    sweep_file = ROOT / "examples" / "sweep-montecarlo.toml"
    with pytest.warns(DeprecationWarning, match="heli3dof.sweep_rows"):
        old = heli3dof.sweep(sweep_file, runs=2)
    new = heli3dof.sweep_rows(sweep_file, runs=2)
    assert len(old) == 6  # 2 draws x 3 controllers
    cols = ["run", "controller", "success", "sigma_e"]
    assert old[cols].equals(new[cols])


def test_facade_run_takes_dotted_paths_and_shortcuts(at_root):
    from heli3dof.model.disturbances import Disturbances, StateJump

    r = heli3dof.run("nominal", "pid", duration=2.0, **{"plant.M_h": 1.6, "x0.eps": 0.05})
    assert r.info.plant.M_h == 1.6 and r.info.x0[0] == 0.05 and r.info.controller_name == "pid"
    jumps = Disturbances(jumps=(StateJump(1.0, "psi", 0.2),))
    r = heli3dof.run("nominal", PD, duration=2.0, disturbances=jumps, mass_factor=1.2)
    assert r.info.disturbances == jumps and r.info.plant.M_h == pytest.approx(1.42 * 1.2)
    assert r.info.controller_name == "pd"
    with pytest.raises(ConfigError, match="unknown override 'M_h'"):
        heli3dof.run("nominal", M_h=1.6)


def test_facade_compare_and_sweep(at_root, tmp_path):
    cmp = heli3dof.compare("nominal", "pid," + PD, duration=2.0, **{"controller.limit": 15.0})
    df = cmp.to_pandas()
    assert list(df["controller"]) == ["pid", "pd"]
    assert all(r.info.controller.limit == 15.0 for r in cmp.results.values())
    spec = tmp_path / "sweep.toml"
    spec.write_text(
        'name = "tiny"\nbase = "nominal"\ncontrollers = ["pid", "examples.my_controller:PD"]\n'
        'runs = 2\nseed = 1\n[vary]\n"plant.mass_factor" = { uniform = [0.9, 1.1] }\n'
    )
    rows = heli3dof.sweep_rows(spec, duration=1.0)
    assert len(rows) == 4 and set(rows["controller"]) == {"pid", PD}
    assert rows["success"].all()
    # a user-controller row is exactly what its exported scenario gives
    from heli3dof.api import sweep_spec
    from heli3dof.sweep.sampling import run_scenario

    spec_obj, text = sweep_spec(spec, {"duration": 1.0})
    assert "[scenario]" in text and "duration = 1.0" in text
    again = heli3dof.sweep_rows(spec_obj)
    assert again["sigma_e"].tolist() == rows["sigma_e"].tolist()
    row = rows[(rows["controller"] == PD) & (rows["run"] == 1)].iloc[0]
    alone = run_scenario(spec_obj, 1, PD).run()
    assert alone.metrics()["sigma_e"] == row["sigma_e"]


def test_list_controllers_gives_one_line_each(capsys):
    assert main(["list", "--controllers"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = list(heli3dof.list_controllers())
    assert [line.split()[0] for line in lines] == names
    assert all(len(line.split()) > 3 for line in lines)


@pytest.mark.slow
def test_cli_run_with_a_user_controller_plot_and_out(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "heli3dof.cli", "run", "nominal", "--controller", PD,
         "--set", "duration=2", "--set", "controller.kd[1]=8", "--plot", "--out", str(tmp_path),
         "--json"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["controller"] == "pd" and summary["success"] is True
    assert {Path(f).name for f in summary["files"]} == {"nominal-pd.csv", "nominal-pd.json",
                                                        "nominal-pd.png"}  # fmt: skip
    config = json.loads((tmp_path / "nominal-pd.json").read_text())["controller_config"]
    assert config["kd"] == [15.0, 8.0, 7.0]


def test_cli_compare_takes_set_and_user_controllers(at_root, capsys):
    args = ["compare", "nominal", "--controllers", f"pid,{PD}", "--set", "duration=1.5",
            "--set", "controller.limit=15", "--json"]  # fmt: skip
    assert main(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["controller"] for r in rows] == ["pid", "pd"]
    assert all(r["gains"] == "scenario" for r in rows)  # the --set changed them

"""Trust, second round (issue 25): the newer surfaces (``--set``, user controllers, the Python
API, gym, interop, sweeps) under hostile input. Each class of bad input is refused in one line
naming the value and what is valid (CLI exit 2, Python ``ConfigError``) or handled right."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import heli3dof
from heli3dof import interop
from heli3dof.analysis.rows import result_row
from heli3dof.cli import main
from heli3dof.controllers import AdaptiveController, PIDController, make_controller
from heli3dof.controllers.base import has_kernel
from heli3dof.errors import ConfigError, Heli3dofWarning
from heli3dof.io import out_file
from heli3dof.model.params import HeliParams
from heli3dof.model.references import Reference, Steps
from heli3dof.scenario import PRESETS
from heli3dof.scenario.paths import override
from heli3dof.sim import checks
from heli3dof.sim.engine import simulate, simulate_batch
from heli3dof.studies.compare import run_comparison, write_comparison

ROOT = Path(__file__).resolve().parents[1]
P = HeliParams()
NOMINAL = PRESETS["nominal"]

# ---------------------------------------------------------------- the kernel cache

_BATCHES = """
import dataclasses, json, sys
from heli3dof.controllers import make_controller
from heli3dof.model.params import HeliParams
from heli3dof.scenario import PRESETS
from heli3dof.sim.engine import simulate_batch
P = HeliParams()
plants = [dataclasses.replace(P, M_h=P.M_h * f) for f in (1.0, 1.1, 0.9)]
rows = {}
for kind in sys.argv[1:]:
    b = simulate_batch(plants, make_controller(kind), PRESETS["nominal"].reference, duration=0.5)
    rows[kind] = [b.status.tolist(), b.metrics.tolist()]
print(json.dumps(rows))
"""


@pytest.mark.slow
def test_every_order_of_controller_kinds_across_three_processes_on_one_cache(tmp_path):
    # numba names a compiled symbol by qualified name, argument types and a per-process
    # counter. Before ``jit.specialised`` the per-kind closures ``_make_batch.<locals>.batch``
    # compiled in two processes could get one symbol; a third process loading both from the
    # disk cache linked one to the other's code ('descr' is NULL). So the bug needs two
    # same-named closures compiled in *different* processes and loaded in a third: process 1
    # compiles adaptive; process 2 compiles pid (its first closure, the counter adaptive had
    # in process 1) and loads adaptive; process 3 compiles lqr, then loads pid and adaptive,
    # each compiled in another process. Three cold compiles (about 30-40 s each) cover the
    # orders the bug needed; every batch must equal the one computed here.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_DISABLE_JIT", None)
    got = {}
    for kinds in (["adaptive"], ["pid", "adaptive"], ["lqr", "pid", "adaptive"]):
        proc = subprocess.run([sys.executable, "-c", _BATCHES, *kinds], capture_output=True,
                              text=True, env=env, timeout=300)  # fmt: skip
        assert proc.returncode == 0, (kinds, proc.stderr[-2000:])
        for kind, row in json.loads(proc.stdout.splitlines()[-1]).items():
            got.setdefault(kind, []).append(row)
    assert any((tmp_path / "cache").rglob("*.nbi"))  # the processes shared this cache
    plants = [dataclasses.replace(P, M_h=P.M_h * f) for f in (1.0, 1.1, 0.9)]
    for kind, rows in got.items():
        b = simulate_batch(plants, make_controller(kind), NOMINAL.reference, duration=0.5)
        assert b.success.all(), kind
        for status, metrics in rows:  # bit for bit (NaN where the reference has NaN)
            np.testing.assert_array_equal(status, b.status, err_msg=kind)
            np.testing.assert_array_equal(metrics, b.metrics, err_msg=kind)


# ---------------------------------------------------------------- files inside --out

HOSTILE = ["/../../escaped", "../..", "a\u0000b/../../c", ".hidden"]


@pytest.mark.parametrize("name", HOSTILE)
def test_a_derived_file_name_lies_directly_inside_its_folder(tmp_path, name):
    for names in ((name,), (name, name), ("compare_" + name,)):
        path = out_file(tmp_path, *names, suffix=".png")
        assert path.parent == tmp_path and path.name.endswith(".png")
        assert not path.name.startswith(".") and "/" not in path.name and "\0" not in path.name
    with pytest.raises(ValueError, match="plain extension"):
        out_file(tmp_path, "x", suffix="/../.png")


def _files(root):
    return {p for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
def test_every_command_writes_inside_out_whatever_the_names(tmp_path, command, capsys):
    name = "/../../escaped"
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    scenario = work / "evil.toml"
    scenario.write_text(f'base = "nominal"\nname = "{name}"\nduration = 0.3\n')
    out = work / "out"
    if command == "run":
        argv = ["run", str(scenario), "--out", str(out), "--plot"]
    elif command == "compare":
        argv = ["compare", str(scenario), "--controllers", "pid", "--out", str(out)]
    else:
        spec = work / "evil-sweep.toml"
        spec.write_text(
            f'name = "{name}"\ncontrollers = ["pid"]\nruns = 2\nseed = 1\n'
            f'[scenario]\nbase = "nominal"\nname = "{name}"\nduration = 0.3\n'
            '[vary]\n"x0.eps" = {uniform = [-0.05, 0.05]}\n'
        )
        argv = ["sweep", str(spec), "--out", str(out), "--quiet"]
    before = _files(tmp_path)
    assert main(argv) == 0
    written = _files(tmp_path) - before
    assert written and all(out in p.parents for p in written), sorted(map(str, written))


@pytest.mark.parametrize(
    "argv",
    [["run", "nominal", "--out", ""], ["compare", "nominal", "--out", " "],
     ["sweep", "examples/sweep-montecarlo.toml", "--out", ""], ["reproduce", "--out", ""]],
)  # fmt: skip
def test_an_empty_out_is_refused_not_ignored(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "is empty" in err[0]


# ---------------------------------------------------------------- sweeps of gains only


@pytest.mark.parametrize(
    "table",
    ['runs = 2\n[vary]\n"controller.K[0]" = {uniform = [20, 30]}\n',
     'runs = 1\n[grid]\n"controller.K[0]" = {values = [20.0, 30.0]}\n'],
)  # fmt: skip
def test_a_sweep_of_controller_gains_only_runs_each_gain(tmp_path, table):
    spec = tmp_path / "gains.toml"
    spec.write_text(f'name = "gains"\nbase = "nominal"\ncontrollers = ["adaptive"]\n'
                    f"seed = 3\n{table}")  # fmt: skip
    df = heli3dof.sweep_rows(spec, duration=0.5)
    gains = df["controller.K[0]"].to_numpy()
    assert len(df) == 2 and gains[0] != gains[1] and df["success"].all()
    for gain, sigma in zip(gains, df["sigma_e"], strict=True):  # each row is that gain's run
        K = (gain, *AdaptiveController().K[1:])
        direct = heli3dof.run("nominal", AdaptiveController(K=K), duration=0.5)
        assert sigma == pytest.approx(direct.metrics()["sigma_e"], rel=1e-12)


def test_a_gain_sweep_of_a_user_controller_runs(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    spec = tmp_path / "pd.toml"
    spec.write_text(
        'name = "pd"\nbase = "nominal"\ncontrollers = ["examples.my_controller:PD"]\nruns = 2\n'
        'seed = 3\n[vary]\n"controller.kp[0]" = {uniform = [40, 80]}\n'
    )
    df = heli3dof.sweep_rows(spec, duration=0.3)
    assert len(df) == 2 and df["success"].all() and df["controller.kp[0]"].nunique() == 2


@pytest.mark.slow
def test_a_sweep_of_a_plain_python_controller_has_one_digest_in_every_process(tmp_path):
    # the digest decides whether --resume may complete a folder: it must not hold the
    # controller's memory address (a non-dataclass object's repr)
    from heli3dof.sweep.spec import from_dict

    (tmp_path / "plainctl.py").write_text(PLAIN)
    doc = {"name": "p", "controllers": ["plainctl:Plain"], "runs": 1, "seed": 1,
           "scenario": {"base": "nominal", "duration": 0.3,
                        "controller": {"class": "plainctl:Plain"}},
           "vary": {"x0.eps": {"uniform": [-0.05, 0.05]}}}  # fmt: skip
    digests = [from_dict(doc, search=(tmp_path,)).digest()]
    code = (
        "import sys, json; from heli3dof.sweep.spec import from_dict; "
        f"print(from_dict(json.loads(sys.argv[1]), search=({str(tmp_path)!r},)).digest())"
    )
    proc = subprocess.run([sys.executable, "-c", code, json.dumps(doc)], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)  # fmt: skip
    digests.append(proc.stdout.strip())
    assert digests[0] == digests[1], proc.stderr[-500:]


# ---------------------------------------------------------------- success and tracking

PLAIN = '''
import numpy as np
class Plain:
    """Holds the hover thrust (no feedback)."""
    name = "plain"
    signal_names = ("v1", "v2", "theta_star", "saturated")
    def init(self, dt):
        return 0
    def step(self, t, y, ref, state):
        return (4.41, 0.0), state, np.array([4.41, 0.0, 0.0, 0.0])
'''


class Hover:
    """Open loop: the hover thrust only; ``theta_star`` what it records as θ*."""

    name = "hover"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def __init__(self, theta_star=0.0):
        self.theta_star = theta_star

    def init(self, dt):
        return 0

    def step(self, t, y, ref, state):
        return (P.hover_thrust, 0.0), state, np.array([P.hover_thrust, 0.0, self.theta_star, 0])


def test_non_finite_recorded_signals_are_refused_naming_the_signal():
    with pytest.raises(ConfigError, match=r"'hover' step\(\) at sample 0 recorded non-finite "
                                          r"theta_star"):  # fmt: skip
        simulate(P, Hover(math.nan), NOMINAL.reference, duration=0.5)


def test_a_nan_sigma_e_is_never_a_success():
    from heli3dof.analysis.rows import batch_columns
    from heli3dof.sim.engine import Limits
    from heli3dof.sim.metric_kernels import METRIC_NAMES
    from heli3dof.sim.result import BatchResult

    metrics = np.ones((2, len(METRIC_NAMES)))
    metrics[1, METRIC_NAMES.index("sigma_e_theta")] = math.nan
    batch = BatchResult(np.zeros(2, np.int64), np.array([51, 51]), metrics, 0.01, Limits())
    cols = batch_columns(batch)
    assert list(cols["success"]) == [True, False]
    assert cols["message"][1] == "completed, but sigma_e or sigma_c is not finite"


@pytest.mark.parametrize(
    "scenario, controller, tracked",
    [(NOMINAL, None, True),
     (dataclasses.replace(NOMINAL, x0=(0.0, -1e-6, 0.0, 0.0, 0.0, 0.0)), None, False),
     (NOMINAL, Hover(), False)],
)  # fmt: skip
def test_tracking_means_every_error_settles_after_each_step(scenario, controller, tracked):
    if controller is not None:
        scenario = dataclasses.replace(scenario, controller=controller)
    row = result_row(scenario.run(), scenario.events())
    assert row["success"]  # each kept within the bounds...
    assert row["tracked"] is tracked  # ...but only some tracked
    settled = all(math.isfinite(row[f"settling_{a}"]) for a in ("eps", "psi", "theta"))
    assert settled is tracked and row["tracking"].startswith("tracked" if tracked else "did not")


def test_the_run_summary_says_whether_the_run_tracked(capsys):
    assert main(["run", "nominal", "--set", "x0.psi=-1e-6"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert " ok: completed; did not track: the psi" in line
    assert main(["run", "nominal", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["tracked"] is True and summary["tracking"].startswith("tracked")


# ---------------------------------------------------------------- user-controller errors

BAD_MODULES = {
    "init_raises": ("class C:\n    name = 'c'\n"
                    "    signal_names = ('v1','v2','theta_star','saturated')\n"
                    "    def __init__(self):\n        raise ValueError('bad gain')\n",
                    r"'bad_\w+:C' raised ValueError in C\(\.\.\.\): bad gain"),
    "import_raises": ("raise RuntimeError('no hardware')\n",
                      r"importing '\w+' raised RuntimeError: no hardware"),
    "syntax": ("def f(:\n", r"importing '\w+' raised SyntaxError: .*line 1"),
    "exits": ("import sys\nsys.exit(0)\n", r"raised SystemExit \(it called sys.exit\(0\)\)"),
    "function": ("def C():\n    return 1\n", r"'C' is a function, not a class"),
    "step_raises": ("import numpy as np\nclass C:\n    name = 'c'\n"
                    "    signal_names = ('v1','v2','theta_star','saturated')\n"
                    "    def init(self, dt):\n        return 0\n"
                    "    def step(self, t, y, ref, s):\n        raise KeyError('x')\n",
                    r"controller 'c' raised KeyError in step at t = 0 s: 'x'"),
    "step_exits": ("import sys\nclass C:\n    name = 'c'\n"
                   "    signal_names = ('v1','v2','theta_star','saturated')\n"
                   "    def init(self, dt):\n        return 0\n"
                   "    def step(self, t, y, ref, s):\n        sys.exit(3)\n",
                   r"controller 'c' raised SystemExit in step at t = 0 s: 3"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD_MODULES))
@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_failing_user_controller_is_one_line_naming_it_and_the_call(
    tmp_path, monkeypatch, capsys, case, command
):
    source, match = BAD_MODULES[case]
    module = f"bad_{case}_{command}"
    (tmp_path / f"{module}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    flag = "--controller" if command == "run" else "--controllers"
    code = main([command, "nominal", flag, f"{module}:C", "--out", str(out), "--set",
                 "duration=0.3"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("heli3dof: error: ") and re.search(match, err[0]), err[0]
    assert f"{module}:C" in err[0] or "'c'" in err[0]
    assert (out / "keep.txt").read_text() == "mine"  # nothing already written removed


def test_a_user_controller_failing_at_run_time_names_the_sample_time(tmp_path, monkeypatch):
    class Late(Hover):
        def step(self, t, y, ref, state):
            if t > 0.2:
                raise ZeroDivisionError("boom")
            return super().step(t, y, ref, state)

    with pytest.raises(ConfigError, match=r"'hover' raised ZeroDivisionError in step at "
                                          r"t = 0.21 s: boom"):  # fmt: skip
        simulate(P, Late(), NOMINAL.reference, duration=0.5)


def test_a_sweep_whose_user_controller_fails_keeps_what_was_there(tmp_path, monkeypatch, capsys):
    (tmp_path / "sweepbad.py").write_text(BAD_MODULES["init_raises"][0])
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = tmp_path / "s.toml"
    spec.write_text('name = "s"\nbase = "nominal"\ncontrollers = ["sweepbad:C"]\nruns = 1\n'
                    'seed = 1\n[vary]\n"x0.eps" = {uniform = [-0.05, 0.05]}\n')  # fmt: skip
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sweepbad:C" in err[0] and "ValueError" in err[0]
    assert (out / "notes.txt").read_text() == "mine"


@dataclasses.dataclass(frozen=True)
class WithKernelField:
    """A user dataclass whose ordinary field is named ``kernel`` (a smoothing width)."""

    kernel: float = 0.5
    name: str = "kernel-field"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def init(self, dt):
        return 0

    def step(self, t, y, ref, state):
        return (P.hover_thrust, 0.0), state, np.array([P.hover_thrust, 0.0, 0.0, 0.0])


def test_a_field_named_kernel_does_not_make_a_built_in_controller():
    assert not has_kernel(WithKernelField()) and has_kernel(AdaptiveController())
    r = simulate(P, WithKernelField(), NOMINAL.reference, duration=0.3)
    assert r.success and r.info.controller.kernel == 0.5
    with pytest.raises(ConfigError, match="simulate_batch runs compiled controllers"):
        simulate_batch([P, P], WithKernelField(), NOMINAL.reference, duration=0.3)


# ---------------------------------------------------------------- --set and representable values


@pytest.mark.parametrize(
    "item",
    ["disturbances.jumps=[1, 2]", "disturbances.torques=[[1]]", "disturbances.offsets=5",
     "reference.psi=[1]", "reference={a = 1}", "disturbances.jumps={a = 1}"],
)  # fmt: skip
def test_a_list_or_table_where_tables_are_expected_is_one_line(item):
    with pytest.raises(ConfigError, match=r"names a whole table or a list of tables"):
        override(NOMINAL, [item])


@pytest.mark.parametrize(
    "item, match",
    [("plant.M_h=1e308", r"cannot be represented: G = inf"),
     ("plant.J_eps=1e-308", r"cannot be represented: G/J_eps = -inf"),
     ("reference.psi[0].omega_n=1e200", r"omega_n 1e\+200 rad/s is at or above the Nyquist"),
     ("reference.psi[0].levels[0]=1e308", r"gives non-finite")],
)  # fmt: skip
def test_values_the_plant_or_reference_cannot_represent_are_refused(item, match):
    with pytest.raises(ConfigError, match=match):
        override(NOMINAL, [item]).run()  # refused before it runs


def test_compare_keeps_every_scenario_and_its_set_name(tmp_path):
    c = heli3dof.compare(["nominal", "nominal"], "pid", duration=0.3)
    assert [r["scenario"] for r in c.rows] == ["nominal", "nominal (2)"]
    assert len(c.results) == 2
    files = {p.name for p in write_comparison(c, tmp_path)}
    assert {
        "compare_nominal.png",
        out_file(".", "compare_nominal (2)", suffix=".png").name,
    } <= files
    c = run_comparison([NOMINAL], ["pid"], overrides=["name=renamed", "duration=0.3"])
    assert c.rows[0]["scenario"] == "renamed"


# ---------------------------------------------------------------- budgets


def test_memory_beyond_what_the_machine_can_give_is_refused_before_allocating():
    long = dataclasses.replace(NOMINAL, duration=9.9e5)  # 1e8 samples: ~50 GB of series
    budget = checks.budget_of(checks.Budget(max_memory=math.inf))
    with budget, pytest.raises(ConfigError, match="more than this machine can give"):
        long.run()


def test_a_raised_memory_budget_at_the_cli_still_fails_in_one_line(capsys):
    code = main(["run", "nominal", "--max-memory", "1e308", "--set", "duration=9.9e5"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "more than this machine can give" in err[0]


def test_a_reference_too_costly_to_sample_is_refused_at_once():
    times = (np.arange(300_000) * 1e-4).tolist()
    steps = Steps(times=times, levels=[0.0] * len(times))
    s = dataclasses.replace(NOMINAL, reference=Reference(psi=(steps,)))
    with pytest.raises(ConfigError, match=r"300000 steps, beyond the budget of 100000"):
        s.run()


# ---------------------------------------------------------------- the Python API


@pytest.mark.parametrize(
    "kw, match",
    [({"plant": "paper"}, r"plant must be a HeliParams, got str 'paper'"),
     ({"plant": HeliParams}, r"got the class HeliParams; give an instance"),
     ({"reference": 5}, r"reference must be a Reference"),
     ({"sensors": {"delay": 1}}, r"sensors must be a Sensors"),
     ({"limits": 1}, r"limits must be a Limits"),
     ({"controller": PIDController}, r"'PIDController' is a class; give an instance")],
)  # fmt: skip
def test_the_api_refuses_a_wrong_type_naming_what_is_valid(kw, match):
    with pytest.raises(ConfigError, match=match):
        heli3dof.run("nominal", duration=0.3, **kw)


def test_the_api_refuses_a_class_or_unknown_gain_of_a_user_controller(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT))
    with pytest.raises(ConfigError, match=r"'PIDController' is a class"):
        heli3dof.run("nominal", PIDController, duration=0.3)
    with pytest.raises(ConfigError, match=r"my_controller:PD'.*unexpected keyword.*nope"):
        make_controller("examples.my_controller:PD", nope=1)


def test_load_scenario_on_a_fifo_or_broken_toml_is_a_config_error(tmp_path):
    (tmp_path / "broken.toml").write_text("base = \n")
    with pytest.raises(ConfigError, match="invalid TOML"):
        heli3dof.load_scenario(tmp_path / "broken.toml")
    os.mkfifo(tmp_path / "fifo.toml")
    with pytest.raises(ConfigError, match="not a regular file"):
        heli3dof.load_scenario(tmp_path / "fifo.toml")


# ---------------------------------------------------------------- interop


@pytest.mark.parametrize(
    "at, match",
    [(math.nan, r"roll angle in \(-pi/2, pi/2\)"), (math.inf, r"roll angle"),
     (None, r"at must be 'hover', a roll angle"), ((0.0,), "at must be"),
     ((0.1,) * 6, "at must be"), (((0.0,) * 6, (1.0,)), r"u of 2 values"),
     (((math.nan,) * 6, (1.0, 1.0)), "must be finite"), ("level", "at must be")],
)  # fmt: skip
def test_linearize_refuses_operating_points_it_cannot_use(at, match):
    pytest.importorskip("control")
    with pytest.raises(ConfigError, match=match):
        interop.linearize(P, at=at)


def test_linearize_warns_off_equilibrium_and_refuses_what_is_not_a_plant():
    pytest.importorskip("control")
    x0, u0 = interop.hover_point(P)
    interop.linearize(P, at=(x0, u0))  # an equilibrium: no warning
    with pytest.warns(Heli3dofWarning, match="not an equilibrium"):
        interop.linearize(P, at=(x0, u0 + 1.0))
    for plant in ("quanser", HeliParams):
        with pytest.raises(ConfigError, match="plant must be a HeliParams"):
            interop.linearize(plant)
        with pytest.raises(ConfigError, match="plant must be a HeliParams"):
            interop.to_nlsys(plant=plant)
    with pytest.raises(ConfigError, match="inputs .* is not valid"):
        interop.linearize(P, inputs=["u"])


# ---------------------------------------------------------------- gym


@pytest.fixture(scope="module")
def gym_envs():
    pytest.importorskip("gymnasium")
    from heli3dof.gym import TrackingEnv, TrackingVectorEnv

    return TrackingEnv, TrackingVectorEnv


@pytest.mark.parametrize(
    "kw, match",
    [({"options": 5}, r"options must be None or a dict"),
     ({"seed": 1.5}, r"seed must be None or an integer >= 0"),
     ({"seed": -1}, r"seed must be None or an integer >= 0"),
     ({"options": {"scenario": "no-such-preset"}}, r"no-such-preset")],
)  # fmt: skip
def test_a_refused_reset_says_why_and_changes_nothing(gym_envs, kw, match):
    TrackingEnv, TrackingVectorEnv = gym_envs
    short = dataclasses.replace(NOMINAL, duration=0.5)
    for env in (TrackingEnv(scenario=short), TrackingVectorEnv(2, scenario=short)):
        env.reset(seed=1)
        action = np.zeros(env.action_space.shape)
        before = env.step(action)[0]
        with pytest.raises(ConfigError, match=match):
            env.reset(**kw)
        # the episode goes on where it was, then resets as before
        assert env.step(action)[0].shape == before.shape
        assert env._core.base is not None and env._core.options.scenario is short
        env.reset(seed=1)


def test_a_vector_reset_seed_list_is_checked(gym_envs):
    _, TrackingVectorEnv = gym_envs
    env = TrackingVectorEnv(2, scenario=dataclasses.replace(NOMINAL, duration=0.5))
    with pytest.raises(ConfigError, match=r"or 2 of them, got \[1, 2, 3\]"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ConfigError, match=r"or 2 of them, got \[1, 1.5\]"):
        env.reset(seed=[1, 1.5])


def test_gym_bounds_are_refused_before_allocating(gym_envs):
    TrackingEnv, TrackingVectorEnv = gym_envs
    with pytest.raises(ConfigError, match=r"sensors.delay reaches 1000000000000000 samples"):
        TrackingEnv(scenario="realistic", randomize={"sensors.delay": {"integers": [0, 1e15]}})
    with pytest.raises(ConfigError, match=r"GiB of series and tables, beyond the budget"):
        TrackingVectorEnv(200_000, scenario="realistic")


# ---------------------------------------------------------------- sweeps and --dump-toml


def _sweep_file(tmp_path, vary='"x0.eps" = {uniform = [-0.05, 0.05]}', runs=2):
    spec = tmp_path / "s.toml"
    spec.write_text(f'name = "s"\nbase = "nominal"\ncontrollers = ["pid"]\nruns = {runs}\n'
                    f"seed = 1\n[vary]\n{vary}\n")  # fmt: skip
    return spec


@pytest.mark.parametrize(
    "extra, match",
    [(["-e", "99999999999999999999"], r"run index must be an integer in \[0, 2\), got 9{20}"),
     (["-e", "-1"], r"run index must be an integer in \[0, 2\), got -1"),
     (["-e", "0", "--workers", "99"], r"--workers go\(es\) with a sweep run, not --export-run"),
     (["-e", "0", "--resume"], r"--resume go\(es\) with a sweep run"),
     (["--workers", "0"], r"--workers must be an integer >= 1, got 0"),
     (["--workers", "99"], r"--workers must be in 1\.\.")],
)  # fmt: skip
def test_sweep_options_out_of_range_are_one_line(tmp_path, capsys, extra, match):
    spec = _sweep_file(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(match, err[0]), err
    assert not (tmp_path / "out").exists()


def test_a_sweep_manifest_with_chunk_size_0_is_refused_on_resume(tmp_path, capsys):
    spec, out = _sweep_file(tmp_path), tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--quiet", "--set", "duration=0.3",
            "--no-figures"]  # fmt: skip
    assert main(argv) == 0
    manifest = out / "sweep.json"
    doc = json.loads(manifest.read_text())
    manifest.write_text(json.dumps(doc | {"chunk_size": 0}))
    assert main([*argv, "--resume"]) == 2
    assert "chunk_size 0 is not an integer in 1.." in capsys.readouterr().err


def test_a_normal_with_a_huge_std_gives_invalid_rows_figures_and_a_resume(tmp_path, capsys):
    spec = _sweep_file(tmp_path, '"plant.M_h" = {normal = [1.42, 1e308]}', runs=6)
    out = tmp_path / "out"
    argv = ["sweep", str(spec), "--out", str(out), "--quiet", "--set", "duration=0.3"]
    assert main(argv) == 0 and main([*argv, "--resume"]) == 0
    rows = heli3dof.sweep_rows(spec, duration=0.3)
    assert (~rows["success"]).any()
    bad = rows.loc[~rows["success"], "message"]
    assert bad.str.startswith("invalid sample: the plant").any()  # refused by name, not run
    assert (out / "hist_sigma.png").is_file() and (out / "success_by_value.png").is_file()


def test_a_dumped_scenario_with_a_user_class_runs_once_moved(tmp_path, capsys):
    here, there = tmp_path / "here", tmp_path / "there"
    here.mkdir()
    there.mkdir()
    (here / "dumpctl_mod.py").write_text(PLAIN)
    (here / "s.toml").write_text('base = "nominal"\nduration = 0.3\n[controller]\n'
                                 'class = "dumpctl_mod:Plain"\n')  # fmt: skip
    assert main(["run", str(here / "s.toml"), "--dump-toml"]) == 2  # not a dataclass
    assert "not a dataclass" in capsys.readouterr().err
    (here / "dumpctl_mod.py").write_text(
        "from dataclasses import dataclass\nimport numpy as np\n@dataclass(frozen=True)\n"
        "class Plain:\n    table: tuple = ((1.0, 2.0), (3.0,))\n    name: str = 'plain'\n"
        "    signal_names = ('v1', 'v2', 'theta_star', 'saturated')\n"
        "    def init(self, dt):\n        return 0\n"
        "    def step(self, t, y, ref, s):\n"
        "        return (4.41, 0.0), s, np.array([4.41, 0, 0, 0])\n"
    )
    sys.modules.pop("dumpctl_mod", None)
    capsys.readouterr()
    assert main(["run", str(here / "s.toml"), "--dump-toml"]) == 0
    dump = capsys.readouterr().out
    assert f'path = "{here}"' in dump
    (there / "d.toml").write_text(dump)
    sys.modules.pop("dumpctl_mod", None)
    moved = heli3dof.load_scenario(there / "d.toml")
    original = heli3dof.load_scenario(here / "s.toml")
    assert moved.controller == original.controller and moved.controller.table[1] == (3.0,)
    assert moved.run().success


def test_a_nested_list_set_on_a_user_field_reads_back_the_same(tmp_path, monkeypatch, capsys):
    (tmp_path / "nestctl_mod.py").write_text(
        "from dataclasses import dataclass\nimport numpy as np\n@dataclass(frozen=True)\n"
        "class N:\n    table: tuple = ((1.0, 2.0),)\n    name: str = 'nest'\n"
        "    signal_names = ('v1', 'v2', 'theta_star', 'saturated')\n"
        "    def init(self, dt):\n        return 0\n"
        "    def step(self, t, y, ref, s):\n"
        "        return (4.41, 0.0), s, np.array([4.41, 0, 0, 0])\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    argv = ["run", "nominal", "--controller", "nestctl_mod:N", "--set",
            "controller.table=[[5.0, 6.0], [7.0]]", "--set", "duration=0.3"]  # fmt: skip
    assert main([*argv, "--dump-toml"]) == 0
    (tmp_path / "d.toml").write_text(capsys.readouterr().out)
    back = heli3dof.load_scenario(tmp_path / "d.toml")
    assert back.controller.table == ((5.0, 6.0), (7.0,))

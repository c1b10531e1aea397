"""Own controllers at compiled speed (``controllers.own``): an own controller's ``compiled(dt)``
step runs in the engine's compiled loops with its Python step's results, a compiled step that
disagrees with its Python step is refused, and a bad protocol is a one-line ConfigError."""

import dataclasses
from pathlib import Path

import numba
import numpy as np
import pytest
from cases import same_run

import heli3dof
from examples.my_controller import PD, pd_step
from heli3dof import CompiledStep
from heli3dof.cli import main
from heli3dof.controllers import own
from heli3dof.errors import ConfigError
from heli3dof.model.references import Reference, Steps
from heli3dof.scenario import PRESETS
from heli3dof.sim import kernels
from heli3dof.sweep import chunk
from heli3dof.sweep.spec import from_dict

ROOT = Path(__file__).resolve().parents[1]


def test_compiled_pd_runs_the_python_pd_bit_for_bit_on_nominal():
    # The same arithmetic in the same order (no fastmath; cos from libm in both; the autopilot
    # is one compiled function), so equality is exact, not approximate.
    compiled = heli3dof.run("nominal", controller=PD())
    python = heli3dof.run("nominal", controller=PD(), python=True)
    assert compiled.success and same_run(compiled, python)
    assert compiled.metrics()["sigma_e"] == python.metrics()["sigma_e"]


def test_a_sweep_of_the_compiled_pd_gives_the_python_rows(monkeypatch):
    # plants and gains drawn per run: the lane batch with per-run controller parameters
    spec = from_dict({
        "name": "own", "scenario": {"base": "nominal", "duration": 3.0},
        "controllers": ["examples.my_controller:PD"], "runs": 20, "seed": 3,
        "vary": {"plant.mass_factor": {"log-uniform": [0.5, 2.0]},
                 "controller.kp[1]": {"uniform": [10.0, 30.0]}},
    })  # fmt: skip
    compiled = chunk.run_chunk(spec, 0, spec.total_runs)
    assert "python" not in {k for _, kw in chunk.prepare_chunk(spec, 0, 2).batches for k in kw}
    monkeypatch.setattr(chunk, "runs_compiled", lambda controller: False)
    python = chunk.run_chunk(spec, 0, spec.total_runs)
    assert compiled["success"].any() and list(compiled["message"]) == list(python["message"])
    # σ_e of the lane batch's in-loop metrics and of the Python runs' results: bit for bit
    for name in ("sigma_e", "sigma_c", "t_fail"):
        assert np.array_equal(compiled[name], python[name], equal_nan=True), name


def test_simulate_batch_runs_the_compiled_pd_as_single_runs():
    scenario = PRESETS["nominal"]
    plants = [scenario.plant.with_mass_factor(f) for f in (0.6, 1.0, 1.7)]
    batch = heli3dof.simulate_batch(plants, PD(), scenario.reference, duration=2.0,
                                    x0=scenario.x0, keep_series=True)  # fmt: skip
    for i, plant in enumerate(plants):
        alone = heli3dof.simulate(plant, PD(), scenario.reference, duration=2.0, x0=scenario.x0)
        assert np.array_equal(batch.x[i], alone.x) and np.array_equal(batch.u[i], alone.u)


def test_the_cli_runs_the_example_pd_compiled(monkeypatch, tmp_path):
    def python_loop(*args):
        raise AssertionError("the Python loop ran")

    monkeypatch.chdir(ROOT)
    monkeypatch.setattr(kernels, "python_loop", python_loop)
    args = ["run", "nominal", "--controller", "examples.my_controller:PD", "--out", str(tmp_path)]
    assert main(args) == 0


# ---------------------------------------------------------------- checked against Python


@dataclasses.dataclass(frozen=True)
class Offset(PD):
    """PD whose compiled step is given another hover thrust than its Python step uses."""

    name: str = "offset"

    def compiled(self, dt):
        params = np.array([*self.kp, *self.kd, self.hover + 0.01, self.limit])
        return CompiledStep(pd_step, params)


@numba.njit
def pd_no_rate_reference(params, state, y, r, signals):
    """pd_step with the roll rate reference left out."""
    return pd_step(params, state, y, np.array([r[0], r[1], 0.0, r[3], r[4], r[5]]), signals)


@dataclasses.dataclass(frozen=True)
class NoRateReference(PD):
    name: str = "no-rate-reference"

    def compiled(self, dt):
        return dataclasses.replace(super().compiled(dt), step=pd_no_rate_reference)


def test_a_compiled_step_that_disagrees_with_its_python_step_is_refused():
    with pytest.raises(ConfigError) as err:
        heli3dof.run("nominal", controller=Offset())
    message = str(err.value)
    assert "'offset' compiled step at sample 0" in message and "in u1" in message
    assert "tolerance 1e-09" in message and "\n" not in message


def test_the_refusal_names_the_first_sample_that_differs():
    # the two steps differ once the roll reference moves (ε̇* ≠ 0), from the check's first
    # reference step on: the sample the check names is that one
    dt = 0.01
    times, levels = zip(*own.CHECK_STEPS, strict=True)
    table = Reference(eps=(Steps(times, levels),)).sample(np.arange(150) * dt)
    first = int(np.flatnonzero(table[:, 2])[0])
    with pytest.raises(ConfigError, match=rf"at sample {first} \(t = {first * dt:.4g} s\)"):
        own.kernel_of(NoRateReference(), dt)
    # the Python step still runs it
    assert heli3dof.run("nominal", controller=NoRateReference(), python=True, duration=1.0).success


# ---------------------------------------------------------------- a bad protocol


@numba.njit
def returns_int(params, state, y, r, signals):
    signals[:] = 0.0
    return int(y[0]), 0.0


@numba.njit
def returns_three(params, state, y, r, signals):
    signals[:] = 0.0
    return 1.0, 0.0, 0.0


@numba.njit
def writes_past_signals(params, state, y, r, signals):
    for i in range(5):
        signals[i] = 0.0
    return 0.0, 0.0


@numba.njit
def skips_a_signal(params, state, y, r, signals):
    signals[0] = signals[1] = signals[2] = 0.0
    return 0.0, 0.0


@numba.njit
def four_arguments(params, state, y, r):
    return 0.0, 0.0


@numba.njit
def does_not_type(params, state, y, r, signals):
    signals[0] = float(y > 0.0)
    return 0.0, 0.0


def plain_python(params, state, y, r, signals):
    return 0.0, 0.0


@dataclasses.dataclass(frozen=True)
class Given(PD):
    """PD whose ``compiled`` returns what the test gives."""

    given: object = None

    def compiled(self, dt):
        return self.given() if callable(self.given) else self.given


PARAMS = np.zeros(8)


@pytest.mark.parametrize(
    ("given", "needle"),
    [
        ((pd_step, PARAMS), "compiled(dt) must return a heli3dof.CompiledStep, got tuple"),
        (lambda: CompiledStep(pd_step, np.arange(8)), "params must be a 1-D float64 numpy array, "
         "got a int64 array of shape (8,)"),
        (lambda: CompiledStep(pd_step, np.zeros((2, 4))), "got a float64 array of shape (2, 4)"),
        (lambda: CompiledStep(pd_step, PARAMS, [0.0]), "state must be a 1-D float64 numpy array, "
         "got list"),
        (lambda: CompiledStep(plain_python, PARAMS), "must be a numba.njit function"),
        (lambda: CompiledStep(returns_int, PARAMS), "must return (u1, u2) as two floats [N], it "
         "returns Tuple(int64, float64)"),
        (lambda: CompiledStep(returns_three, PARAMS), "it returns UniTuple(float64 x 3)"),
        (lambda: CompiledStep(writes_past_signals, PARAMS), "writes past the end of signals"),
        (lambda: CompiledStep(skips_a_signal, PARAMS), "did not write the signal 'saturated'"),
        (lambda: CompiledStep(four_arguments, PARAMS), "raised TypeError"),
        (lambda: CompiledStep(does_not_type, PARAMS), "does not compile for step(params, state, "
         "y, r, signals), all 1-D float64 arrays: No implementation of function"),
    ],
)  # fmt: skip
def test_a_bad_compiled_protocol_is_a_one_line_config_error(given, needle):
    with pytest.raises(ConfigError) as err:
        own.kernel_of(Given(given=given), 0.01)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_cli_reports_a_refused_compiled_step_in_one_line(monkeypatch, tmp_path, capsys):
    module = tmp_path / "bad_ctl.py"
    module.write_text(
        "import dataclasses\nimport numpy as np\nfrom examples.my_controller import PD, pd_step\n"
        "from heli3dof import CompiledStep\n\n@dataclasses.dataclass(frozen=True)\n"
        "class Off(PD):\n    def compiled(self, dt):\n"
        "        return CompiledStep(pd_step, np.array([*self.kp, *self.kd, 4.0, self.limit]))\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["run", "nominal", "--controller", "bad_ctl:Off", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("heli3dof: error: controller 'pd' compiled step at sample 0")


def test_the_benchmark_times_what_it_says(capsys):
    import importlib.util
    import json

    path = ROOT / "benchmarks" / "bench_own_controller.py"
    spec = importlib.util.spec_from_file_location("bench_own_controller", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--runs", "4", "--python-runs", "2", "--repeat", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sigma_e_identical"] is True and d["max_sigma_e_difference"] == 0.0
    rates = d["runs_per_s"]
    assert rates["compiled"] == 4 / d["best_s"]["compiled"]
    assert rates["python"] == 2 / d["best_s"]["python"]
    assert d["compiled_over_pid"] == rates["compiled"] / rates["pid"]

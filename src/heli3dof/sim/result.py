"""Simulation results as data: ``RunInfo`` (what was run) and ``SimResult`` (what happened)."""

from __future__ import annotations

import dataclasses
import functools
import json
import platform
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__
from ..io import atomic_write, jsonable
from ..model.disturbances import Disturbances
from ..model.extensions import PlantExtensions
from ..model.params import REGRESSOR_NAMES, HeliParams, forces_from_inputs
from ..model.references import Reference
from ..model.sensors import Sensors
from .status import Status

if TYPE_CHECKING:
    from ..controllers.base import Controller
    from .engine import Limits

STATE_COLUMNS = ("eps", "psi", "theta", "deps", "dpsi", "dtheta")
REF_COLUMNS = ("eps_ref", "psi_ref", "deps_ref", "dpsi_ref", "ddeps_ref", "ddpsi_ref")

#: Units of the columns of ``SimResult.table`` (CSV, ``to_pandas``) and of the signals the
#: built-in controllers, the engine and the Lyapunov diagnostics record. "-": dimensionless
#: (0/1 flags, Lyapunov functions). A user controller may add ``signal_units`` (a dict).
UNITS: dict[str, str] = {
    "t": "s",
    **dict(zip(STATE_COLUMNS, ("rad",) * 3 + ("rad/s",) * 3, strict=True)),
    **dict(zip(REF_COLUMNS, ("rad",) * 2 + ("rad/s",) * 2 + ("rad/s^2",) * 2, strict=True)),
    "e_eps": "rad", "e_psi": "rad", "e_theta": "rad", "u1": "N", "u2": "N",
    "F_front": "N", "F_back": "N",
    # every controller
    "v1": "N", "v2": "N", "theta_star": "rad", "saturated": "-",
    # autopilot controllers
    "theta_cmd": "rad", "dtheta_cmd": "rad/s", "ddtheta_cmd": "rad/s^2",
    "s_eps": "rad/s", "s_psi": "rad/s", "s_theta": "rad/s",
    "P_eps_J": "kg m", "P_eps_G": "N", "P_psi": "kg m", "P_theta": "kg m",
    "int_eps": "rad s", "int_psi": "rad s", "int_theta": "rad s",
    "k_eps": "N", "k_psi": "N", "k_theta": "N",
    # adaptive-lab
    "eps_hat": "rad", "psi_hat": "rad", "theta_hat": "rad",
    "deps_hat": "rad/s", "dpsi_hat": "rad/s", "dtheta_hat": "rad/s",
    "rotor_front_hat": "N", "rotor_back_hat": "N", "u1_demand": "N", "u2_demand": "N",
    "pitch_limited": "-", "d_eps": "rad/s^2", "d_psi": "rad/s^2", "d_theta": "rad/s^2",
    "adapting": "-", "theta_star_eq6": "rad",
    # the engine, on a realistic plant or with sensors: what the controller measured
    "y_eps": "rad", "y_psi": "rad", "y_theta": "rad",
    "y_deps": "rad/s", "y_dpsi": "rad/s", "y_dtheta": "rad/s",
    "rotor_front": "N", "rotor_back": "N", "actuator_saturated": "-",
    # Lyapunov functions of Theorem 1 (analysis.report_numbers)
    "V": "-", "V_weighted": "-",
}  # fmt: skip


@functools.cache
def versions() -> dict[str, str]:
    """Versions of heli3dof, Python, numpy, numba, scipy and matplotlib."""
    import matplotlib
    import numba
    import scipy

    return {"heli3dof": __version__, "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__}  # fmt: skip


@functools.cache
def git_commit() -> dict | None:
    """The commit heli3dof runs from: {"commit", "dirty", "source"}, else None.

    ``source`` "package": the package's own folder is a checkout (an editable install).
    ``source`` "working folder": an installed copy (``pip install .``), run from inside a
    heli3dof checkout: that checkout's commit, which the copy was most likely built from
    (not verified: the copy may be older)."""
    here = Path(__file__).resolve().parents[1]  # the package folder
    for folder, source in ((here, "package"), (Path.cwd(), "working folder")):
        found = _checkout_commit(folder, here if source == "package" else None)
        if found:
            return {**found, "source": source}
    return None


def _checkout_commit(folder: Path, package: Path | None) -> dict | None:
    """{"commit", "dirty"} of the heli3dof checkout holding ``folder`` (whose package folder
    must be ``package`` when given), else None."""
    try:

        def git(*args):
            return subprocess.run(["git", "-C", str(folder), *args], capture_output=True,
                                  text=True, timeout=5, check=True).stdout.strip()  # fmt: skip

        top = Path(git("rev-parse", "--show-toplevel")).resolve()
        mine = top / "src" / "heli3dof"
        if (package is not None and mine != package) or not (mine / "__init__.py").is_file():
            return None  # an installed copy inside some other repository
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty} if commit else None


def _components(parts) -> list[dict]:
    """Reference components as [{"steps": {...}} | {"sine": {...}}] (JSON-ready)."""
    return [{type(p).__name__.lower(): dataclasses.asdict(p)} for p in parts]


@dataclass(frozen=True)
class RunInfo:
    """What a run was: its scenario name, the controller configuration, the true plant and
    every setting the engine ran with (timing [s, Hz], x0, disturbances, extensions,
    sensors, seed) and the package version. Metrics, plots and the report read it; the
    controller never does."""

    controller: Controller
    duration: float
    scenario: str = ""
    plant: HeliParams = HeliParams()
    reference: Reference = Reference()
    fs: float = 100.0
    substeps: int = 10
    x0: tuple[float, ...] = (0.0,) * 6
    disturbances: Disturbances = Disturbances()
    extensions: PlantExtensions = PlantExtensions()
    sensors: Sensors = Sensors()
    seed: int = 0
    version: str = __version__

    @property
    def controller_name(self) -> str:
        return self.controller.name

    @property
    def controller_config(self):
        """The controller's fields as a dict (its ``repr`` if it is not a dataclass)."""
        if dataclasses.is_dataclass(self.controller):
            return dataclasses.asdict(self.controller)
        return repr(self.controller)

    @property
    def true_params(self) -> np.ndarray:
        """The plant's values of the adapted parameters (Eq. 10, ``REGRESSOR_NAMES`` order)."""
        return self.plant.regressor_params()

    def as_dict(self) -> dict:
        """JSON-ready description (the head of a run's JSON summary): everything the engine
        ran with, the versions of the packages and the git commit when run from a checkout."""
        reference = self.reference
        return {
            "scenario": self.scenario,
            "controller": self.controller_name,
            "controller_class": f"{type(self.controller).__module__}:"
            f"{type(self.controller).__qualname__}",
            "controller_config": self.controller_config,
            "plant": dataclasses.asdict(self.plant),
            "true_params": self.true_params.tolist(),
            "param_names": list(REGRESSOR_NAMES),
            "duration": self.duration,
            "fs": self.fs,
            "substeps": self.substeps,
            "x0": list(self.x0),
            "reference": (
                {a: _components(getattr(reference, a)) for a in ("eps", "psi")}
                if isinstance(reference, Reference)
                else repr(reference)
            ),
            "disturbances": dataclasses.asdict(self.disturbances),
            "extensions": dataclasses.asdict(self.extensions),
            "sensors": dataclasses.asdict(self.sensors),
            "seed": self.seed,
            "heli3dof": self.version,
            "versions": versions(),
            "git": git_commit(),
        }


@dataclass(frozen=True)
class SimResult:
    """One run: samples at t (n,), states x (n, 6), references ref (n, 6), inputs u (n, 2)
    [u1, u2] in N, the signals the controller (and, on a non-ideal run, the engine) recorded
    by name (n,), whether the run kept control, and what was run (``info``).

    The arrays end at the last sample before control was lost (``t_fail``).
    """

    t: np.ndarray
    x: np.ndarray
    ref: np.ndarray
    u: np.ndarray
    signals: dict[str, np.ndarray]
    success: bool
    message: str
    t_fail: float | None
    dt: float
    info: RunInfo

    def __repr__(self) -> str:
        """One line: what was run and how it ended (not the arrays)."""
        span = f"{self.t[-1]:g} s" if self.t.size else "0 s"
        state = "kept control" if self.success else f"lost control: {self.message}"
        return (f"SimResult(scenario={self.info.scenario!r}, controller="
                f"{self.info.controller_name!r}, {self.t.size} samples over {span}, {state}, "
                f"signals={list(self.signals)})")  # fmt: skip

    @property
    def errors(self) -> np.ndarray:
        """Tracking errors (n, 3): ε − ε*, ψ − ψ*, θ − θ*."""
        theta_star = self.signals.get("theta_star", np.zeros_like(self.t))
        return np.column_stack(
            [
                self.x[:, 0] - self.ref[:, 0],
                self.x[:, 1] - self.ref[:, 1],
                self.x[:, 2] - theta_star,
            ]
        )

    def metrics(self, events=(), tol: float = 0.02) -> dict[str, float]:
        """The metrics of ``analysis.run_metrics.run_metrics`` (σ_e, σ_c of Eq. 15 and more)."""
        from ..analysis.run_metrics import run_metrics

        return run_metrics(self, events, tol)

    def lyapunov(self) -> dict[str, np.ndarray]:
        """Theorem 1's Lyapunov functions along the run (empty if the controller has none);
        see ``analysis.report_numbers.lyapunov``."""
        from ..analysis.report_numbers import lyapunov

        return lyapunov(self)

    def table(self) -> tuple[list[str], np.ndarray]:
        """Column names and a (n, m) array, one row per sample: time, state, reference,
        errors, inputs, rotor forces, signals and the Lyapunov functions."""
        f_front, f_back = forces_from_inputs(self.u[:, 0], self.u[:, 1])
        signals = self.signals | self.lyapunov()
        cols = ["t", *STATE_COLUMNS, *REF_COLUMNS, "e_eps", "e_psi", "e_theta", "u1", "u2"]
        cols += ["F_front", "F_back", *signals]
        data = [self.t[:, None], self.x, self.ref, self.errors, self.u]
        data += [f_front[:, None], f_back[:, None], *(v[:, None] for v in signals.values())]
        return cols, np.hstack(data) if self.t.size else np.zeros((0, len(cols)))

    def units(self) -> dict[str, str]:
        """The unit of every column of ``table`` ("" where unknown: a user signal without
        ``signal_units``)."""
        own = getattr(self.info.controller, "signal_units", None) or {}
        return {c: own.get(c, UNITS.get(c, "")) for c in self.table()[0]}

    def to_csv(self, path) -> Path:
        cols, data = self.table()
        with atomic_write(path) as fh:
            np.savetxt(fh, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
        return Path(path)

    def to_pandas(self):
        """A ``pandas.DataFrame`` indexed by time ``t`` [s] with every column of ``table``
        (states, references, errors, inputs, rotor forces, signals, Lyapunov functions);
        ``df.attrs["units"]`` maps each column (and "t") to its unit, and ``df.attrs`` holds
        the run's scenario, controller, success, message, t_fail [s], dt [s] and ``info``
        (``RunInfo.as_dict``)."""
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - pandas is in the test extra
            from ..errors import Heli3dofError

            raise Heli3dofError("to_pandas needs pandas: pip install pandas") from None
        cols, data = self.table()
        df = pd.DataFrame(data[:, 1:], columns=cols[1:], index=pd.Index(data[:, 0], name="t"))
        df.attrs.update(
            units=self.units(), scenario=self.info.scenario,
            controller=self.info.controller_name, success=self.success, message=self.message,
            t_fail=self.t_fail, dt=self.dt, info=jsonable(self.info.as_dict()),
        )  # fmt: skip
        return df

    def plot(self, kind: str = "response", path=None, **kwargs):
        """The figure of ``kind`` for this run: "response" (Figs. 4/6/8/10), "estimates"
        (Fig. 5), "reference" (Fig. 3) or "lyapunov"; ``kwargs`` go to the ``plots`` function
        (e.g. ``title``, ``events``). With ``path``, also written as PNG. Returns the
        ``matplotlib.figure.Figure``."""
        from .. import plots

        figures = {
            "response": plots.response_figure,
            "estimates": plots.estimates_figure,
            "reference": plots.reference_figure,
            "lyapunov": plots.lyapunov_figure,
        }
        if kind not in figures:
            from ..errors import ConfigError

            raise ConfigError(f"plot kind {kind!r} is not valid; valid: {list(figures)}")
        fig = figures[kind](self, **kwargs)
        if path is not None:
            plots.save_png(fig, path)
        return fig

    def summary(self, events=(), *, scenario_toml: str | None = None) -> dict:
        """JSON-ready: what was run, success, message, metrics and the units of the CSV
        columns; ``scenario_toml``: the resolved scenario file (``scenario_toml``) that
        rebuilds the run (``heli3dof.load_scenario`` reads it back from the JSON)."""
        out = {
            **self.info.as_dict(),
            "success": self.success,
            "message": self.message,
            "t_fail": self.t_fail,
            "metrics": self.metrics(events),
            "units": self.units(),
        }
        if scenario_toml is not None:
            out["scenario_toml"] = scenario_toml
        return out

    def to_json(self, path, events=(), *, scenario_toml: str | None = None) -> Path:
        """The ``summary`` as JSON (±inf written as "inf"/"-inf", NaN as null)."""
        summary = self.summary(events, scenario_toml=scenario_toml)
        with atomic_write(path) as fh:
            json.dump(jsonable(summary, inf_as_string=True), fh, indent=2)
        return Path(path)


@dataclass(frozen=True)
class BatchResult:
    """N runs of one controller: ``metrics`` (N, len(METRIC_NAMES)), ``status`` (N,) codes
    of ``Status``, ``samples`` recorded per run, the ``Limits`` they ran under and the series
    (N, n, ·) if kept."""

    status: np.ndarray
    samples: np.ndarray
    metrics: np.ndarray
    dt: float
    limits: Limits
    x: np.ndarray | None = None
    u: np.ndarray | None = None
    signals: np.ndarray | None = None
    aux: np.ndarray | None = None

    @property
    def success(self) -> np.ndarray:
        return self.status == Status.COMPLETED

    def messages(self) -> list[str]:
        pairs = zip(self.status, self.samples, strict=True)
        return [self.limits.describe(s, k, self.dt) for s, k in pairs]

    def to_pandas(self):
        """One row per run (index ``run``): success, status (its ``Status`` name), message,
        samples recorded, t_fail [s] (NaN if kept), σ_e, σ_c and every in-loop metric
        (``sim.metric_kernels.METRIC_NAMES``); ``df.attrs["units"]`` gives each column's unit."""
        import pandas as pd

        from .metric_kernels import METRIC_NAMES

        m = np.asarray(self.metrics, float).reshape(len(self.status), -1)
        col = {name: m[:, i] for i, name in enumerate(METRIC_NAMES)}
        data = {
            "success": np.asarray(self.success, bool),
            "status": [Status(int(s)).name for s in self.status],
            "message": self.messages(),
            "samples": np.asarray(self.samples, int),
            "t_fail": np.where(self.success, np.nan, np.asarray(self.samples) * self.dt),
            "sigma_e": col["sigma_e_eps"] + col["sigma_e_psi"] + col["sigma_e_theta"],
            "sigma_c": col["sigma_c_v1"] + col["sigma_c_v2"] + col["sigma_c_u2"],
            **col,
        }
        df = pd.DataFrame(data, index=pd.RangeIndex(len(self.status), name="run"))
        df.attrs["units"] = {c: METRIC_UNITS.get(c, "") for c in df.columns}
        df.attrs["dt"] = self.dt
        return df


#: Units of the metrics (Eq. 15: σ_e = ∫ e² dt, σ_c = ∫ (v1² + v2² + u2²) dt).
METRIC_UNITS: dict[str, str] = {
    "success": "-", "status": "-", "message": "-", "samples": "-", "t_fail": "s",
    "sigma_e": "rad^2 s", "sigma_c": "N^2 s",
    **{f"sigma_e_{a}": "rad^2 s" for a in ("eps", "psi", "theta")},
    **{f"sigma_c_{a}": "N^2 s" for a in ("v1", "v2", "u2")},
    **{f"max_abs_e_{a}": "rad" for a in ("eps", "psi", "theta")},
    **{f"rms_e_{a}": "rad" for a in ("eps", "psi", "theta")},
    "saturation_fraction": "-", "actuator_saturation": "-",
}  # fmt: skip

"""A rig run against its simulation (``heli3dof replay RUN_DIR``): the sim-to-real gap.

The run's JSON summary rebuilds its scenario and controller (``scenario_toml``); that scenario
is simulated and overlaid on the rig's record (``figures.replay_figure``). The numbers:

- σ_e of the rig run (Eq. 15 on its record: the encoders' angles, a rig has no other) and of
  the simulation twice: on the true state (``heli3dof run``'s) and on what its controller
  measured (the same kind of signal as the rig's record);
- per axis, the trajectory NRMSE: the RMS of (rig − simulation) over their common samples,
  divided by the range of the simulated signal (its measured angle, when it has one).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..io import file_stem

AXES = ("eps", "psi", "theta")


def find_summary(run_dir: Path) -> Path:
    """The one ``heli3dof hil`` summary (a JSON with a ``rig`` entry) in ``run_dir``."""
    if not run_dir.is_dir():
        raise ConfigError(f"RUN_DIR {str(run_dir)!r} is not a folder (heli3dof hil --out DIR)")
    found = []
    for path in sorted(run_dir.glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and "rig" in data and "scenario_toml" in data:
            found.append(path)
    if len(found) != 1:
        what = f"{len(found)}: " + ", ".join(p.name for p in found) if found else "no"
        raise ConfigError(f"RUN_DIR {str(run_dir)!r} holds {what} heli3dof hil summaries "
                          "(JSON with rig and scenario_toml); give a folder with one")  # fmt: skip
    return found[0]


def rig_record(csv: Path, sim):
    """The rig's record from its CSV as a ``SimResult`` (t, x, ref, u) sharing ``sim``'s info."""
    from ..sim.result import SimResult

    with open(csv, encoding="utf-8") as fh:
        cols = fh.readline().strip().split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    need = ["t", "eps", "psi", "theta", "deps", "dpsi", "dtheta", "u1", "u2"]
    missing = [c for c in need if c not in cols]
    if missing:
        raise ConfigError(f"{csv}: not a heli3dof run record (no columns {missing})")
    at = {c: i for i, c in enumerate(cols)}
    ref_cols = [c for c in ("eps_ref", "psi_ref", "deps_ref", "dpsi_ref", "ddeps_ref",
                            "ddpsi_ref")]  # fmt: skip
    return SimResult(
        t=data[:, at["t"]], x=data[:, [at[c] for c in need[1:7]]],
        ref=data[:, [at[c] for c in ref_cols]], u=data[:, [at["u1"], at["u2"]]],
        signals={c: data[:, at[c]] for c in ("theta_star",) if c in at}, success=True,
        message="", t_fail=None, dt=sim.dt, info=sim.info,
    )  # fmt: skip


def nrmse(rig, sim) -> dict[str, float]:
    """Per axis: RMS(rig − sim) over the common samples / range of the simulated signal."""
    n = min(len(rig.t), len(sim.t))
    out = {}
    for i, axis in enumerate(AXES):
        simulated = sim.signals.get(f"y_{axis}", sim.x[:, i])[:n]
        span = float(np.ptp(simulated)) if n else 0.0
        error = float(np.sqrt(np.mean((rig.x[:n, i] - simulated) ** 2))) if n else float("nan")
        out[axis] = error / span if span > 0 else float("nan")
    return out


def replay(run_dir: Path, out: Path | None = None) -> dict:
    """Simulate the rig run in ``run_dir`` and overlay the two; returns the numbers and the
    figure's path (written into ``out``, default ``run_dir``)."""
    import tomllib

    from ..plots import save_png
    from ..scenario import from_dict
    from .figures import replay_figure

    summary_path = find_summary(run_dir)
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    scenario = from_dict(tomllib.loads(summary["scenario_toml"]), default_name=summary_path.stem,
                         search=(summary_path.parent,))  # fmt: skip
    csv = summary_path.with_suffix(".csv")
    if not csv.exists():
        raise ConfigError(f"{summary_path}: its record {csv.name} is missing")
    sim = scenario.run()
    rig = rig_record(csv, sim)
    measured = sim
    if "y_eps" in sim.signals:
        y = np.column_stack([sim.signals[f"y_{c}"] for c in ("eps", "psi", "theta", "deps",
                                                              "dpsi", "dtheta")])  # fmt: skip
        measured = dataclasses.replace(sim, x=y)
    gaps = nrmse(rig, sim)
    sigma_rig = float(summary["metrics"]["sigma_e"]) if summary.get("metrics") else float("nan")
    sigma_sim = sim.metrics()["sigma_e"]
    stem = file_stem(scenario.name, scenario.controller.name)
    sigma_measured = measured.metrics()["sigma_e"]
    title = (f"{scenario.name} [{scenario.controller.name}]: rig (solid) vs simulation "
             f"(dashed)\nσ_e rig {sigma_rig:.4g}, sim {sigma_sim:.4g} (on its measurements "
             f"{sigma_measured:.4g})")  # fmt: skip
    figure = save_png(replay_figure(rig, measured, gaps, title), (out or run_dir) /
                      f"{stem}-replay.png")  # fmt: skip
    return {
        "scenario": scenario.name, "controller": scenario.controller.name,
        "rig_success": summary.get("success"), "sim_success": sim.success,
        "sigma_e_rig": sigma_rig, "sigma_e_sim": sigma_sim,
        "sigma_e_sim_measured": sigma_measured,
        "sigma_e_ratio": sigma_rig / sigma_sim if sigma_sim else float("nan"),
        "nrmse": gaps, "samples": min(len(rig.t), len(sim.t)), "figure": str(figure),
    }  # fmt: skip

"""How the controllers fare on a realistic plant and sensors, against the ideal plant.

Two studies, data for the report (``heli3dof compare`` adds the same ideal-twin columns
on any non-ideal scenario):

- degradation: each controller on a realistic scenario and on its ideal twin (the same
  scenario with every plant extension and sensor effect off);
- one at a time: each extension or sensor effect of the ``realistic`` preset switched on
  alone on the nominal experiment, to show which one breaks which controller.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

from ..analysis.rows import result_row
from ..controllers import make_controller
from ..model.extensions import PlantExtensions
from ..model.params import QUANSER_THRUST_CONSTANT
from ..model.sensors import Sensors
from ..scenario import PRESETS, Scenario
from ..scenario.presets import LAB_EXTENSIONS

#: Realistic scenarios of the report, by preset name.
REALISTIC_PRESETS = ("realistic", "quanser-nominal")


def ideal_twin(scenario: Scenario) -> Scenario:
    """``scenario`` with every plant extension and sensor effect off (Eq. 1, full state)."""
    return dataclasses.replace(
        scenario, name=f"{scenario.name} (ideal)", extensions=PlantExtensions(), sensors=Sensors()
    )


def _with(scenario: Scenario, controller: str) -> Scenario:
    return dataclasses.replace(scenario, controller=make_controller(controller))


#: The columns of the realism tables.
COLUMNS = (
    "success", "message", "t_fail", "sigma_e", "saturation_fraction", "actuator_saturation",
    "stop_time", "control_variation",
)  # fmt: skip


def _row(run: Scenario) -> dict:
    row = result_row(run.run(), run.events())
    return {k: row[k] for k in COLUMNS}


def versus_ideal(run: Scenario, sigma_e: float) -> dict:
    """σ_e of ``run``'s ideal twin, whether it kept control, and σ_e / that (NaN when the
    twin lost control: its σ_e covers a cut-short run)."""
    twin = ideal_twin(run)
    result = twin.run()
    ideal = result.metrics(twin.events())["sigma_e"]
    ratio = sigma_e / ideal if result.success else float("nan")
    return {"ideal_success": result.success, "sigma_e_ideal": ideal, "degradation": ratio}


def degradation(scenario: Scenario, controllers) -> list[dict]:
    """Per controller: the realistic run's metrics, the ideal twin's σ_e and their ratio."""
    rows = []
    for name in controllers:
        run = _with(scenario, name)
        real = _row(run)
        rows.append({"scenario": scenario.name, "controller": name, **real,
                     **versus_ideal(run, real["sigma_e"])})  # fmt: skip
    return rows


def _effects() -> dict[str, dict]:
    """The ``realistic`` preset's effects, one at a time, as Scenario overrides."""
    lab, sensors = LAB_EXTENSIONS, PRESETS["realistic"].sensors
    none = PlantExtensions()
    return {
        "friction": {"extensions": dataclasses.replace(none, viscous=lab.viscous,
                                                       coulomb=lab.coulomb)},
        "rotor lag": {"extensions": dataclasses.replace(none, rotor_lag=lab.rotor_lag)},
        "joint stops": {"extensions": dataclasses.replace(none, roll_stops=lab.roll_stops,
                                                          pitch_stops=lab.pitch_stops)},
        "gyroscopic terms": {"extensions": dataclasses.replace(none, gyroscopic=True)},
        "encoders": {"sensors": Sensors(counts_per_rev=sensors.counts_per_rev)},
        "noise": {"sensors": Sensors(noise_std=sensors.noise_std)},
        "delay": {"sensors": Sensors(delay=sensors.delay)},
        "rates by difference": {"sensors": Sensors(rates="difference",
                                                   bandwidth=sensors.bandwidth)},
        "rates by Kalman filter": {"sensors": Sensors(rates="kalman")},
        "rates by Levant": {"sensors": Sensors(rates="levant")},
        "motor limits (±2.85 N per rotor)": {"extensions": dataclasses.replace(
            none, thrust_constant=QUANSER_THRUST_CONSTANT, voltage_limits=(-24.0, 24.0))},
    }  # fmt: skip


def one_at_a_time(controllers, base: str = "nominal") -> list[dict]:
    """Per effect and controller: the nominal experiment with that effect alone."""
    scenario = PRESETS[base]
    return [
        {"effect": effect, "controller": name,
         **_row(_with(dataclasses.replace(scenario, **change), name))}
        for effect, change in _effects().items()
        for name in controllers
    ]  # fmt: skip


def run_realistic(controllers=None, *, progress=None) -> dict:
    """The studies for the report: degradation on each of REALISTIC_PRESETS against its
    ideal twin for ``controllers`` (default: ``lab.LAB_CONTROLLERS``), each effect alone on
    the nominal experiment (the default comparison's controllers and adaptive-lab), and the
    lab controller's own study (``lab.run_lab``)."""
    from .compare import DEFAULT_CONTROLLERS
    from .lab import LAB_CONTROLLERS, run_lab

    say = progress or (lambda msg: None)
    controllers = LAB_CONTROLLERS if controllers is None else tuple(controllers)
    start = time.perf_counter()
    rows = [r for name in REALISTIC_PRESETS for r in degradation(PRESETS[name], controllers)]
    effect_controllers = (*DEFAULT_CONTROLLERS, "adaptive-lab")
    study: dict[str, Any] = {"controllers": effect_controllers, "degradation": rows,
             "effects": one_at_a_time(effect_controllers),
             "lab": run_lab(rows)}  # fmt: skip
    say(f"realistic plant: {len(rows)} + {len(study['effects'])} runs and the lab controller "
        f"({time.perf_counter() - start:.2f} s)")  # fmt: skip
    return study

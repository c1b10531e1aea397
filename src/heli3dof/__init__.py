"""heli3dof: simulation and adaptive control of the 3-DOF laboratory helicopter.

The user-facing API, imported lazily (``import heli3dof`` loads neither numpy nor numba and
touches nothing on disk)::

    import heli3dof
    result = heli3dof.run("nominal", "pid", **{"plant.M_h": 1.6})   # a SimResult
    df = result.to_pandas()                                          # units in df.attrs
    table = heli3dof.compare(["nominal", "sine"], ["adaptive", "pid"]).to_pandas()
    rows = heli3dof.sweep_rows("examples/sweep-grid.toml", runs=2)   # a DataFrame
    heli3dof.list_presets(), heli3dof.list_controllers()             # names → descriptions
    sys = heli3dof.linearize(heli3dof.HeliParams())                  # python-control

See ``heli3dof.api`` for the functions and ``heli3dof.interop`` for python-control.
``heli3dof.controllers`` and ``heli3dof.sweep`` are packages; calling them (the old
``heli3dof.controllers()`` / ``heli3dof.sweep(...)``) still works for one version, with a
``DeprecationWarning``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

#: Public name → (module, attribute), imported on first use.
_LAZY = {
    "run": ("api", "run"),
    "compare": ("api", "compare"),
    "sweep_rows": ("api", "sweep_rows"),
    "sweep": ("sweep", None),  # the package (calling it is deprecated: sweep_rows)
    "load_scenario": ("api", "load_scenario"),
    "build_scenario": ("api", "build_scenario"),
    "list_presets": ("api", "list_presets"),
    "presets": ("api", "list_presets"),  # the old name, kept
    "list_controllers": ("api", "list_controllers"),
    "controllers": ("controllers", None),  # the package (calling it is deprecated)
    "linearize": ("interop", "linearize"),
    "to_nlsys": ("interop", "to_nlsys"),
    "animate": ("animation", "animate"),
    "tune_gains": ("tune.tuner", "tune_gains"),
    "identify": ("identification", "identify"),
    "Scenario": ("scenario.scenario", "Scenario"),
    "HeliParams": ("model.params", "HeliParams"),
    "Reference": ("model.references", "Reference"),
    "Steps": ("model.references", "Steps"),
    "Sine": ("model.references", "Sine"),
    "Disturbances": ("model.disturbances", "Disturbances"),
    "StateJump": ("model.disturbances", "StateJump"),
    "InputTorque": ("model.disturbances", "InputTorque"),
    "MeasurementOffset": ("model.disturbances", "MeasurementOffset"),
    "PlantExtensions": ("model.extensions", "PlantExtensions"),
    "Sensors": ("model.sensors", "Sensors"),
    "Limits": ("sim.engine", "Limits"),
    "SimResult": ("sim.result", "SimResult"),
    "BatchResult": ("sim.result", "BatchResult"),
    "Controller": ("controllers.base", "Controller"),
    "check_controller": ("controllers.base", "check_controller"),
    "CompiledStep": ("controllers.own", "CompiledStep"),
    "make_controller": ("controllers.registry", "make_controller"),
    "simulate": ("sim.engine", "simulate"),
    "simulate_batch": ("sim.engine", "simulate_batch"),
    "ConfigError": ("errors", "ConfigError"),
    "Heli3dofError": ("errors", "Heli3dofError"),
    "Heli3dofWarning": ("errors", "Heli3dofWarning"),
}

__all__ = [
    "__version__",
    "run",
    "compare",
    "sweep_rows",
    "sweep",
    "load_scenario",
    "build_scenario",
    "list_presets",
    "presets",
    "list_controllers",
    "controllers",
    "linearize",
    "to_nlsys",
    "animate",
    "tune_gains",
    "identify",
    "Scenario",
    "HeliParams",
    "Reference",
    "Steps",
    "Sine",
    "Disturbances",
    "StateJump",
    "InputTorque",
    "MeasurementOffset",
    "PlantExtensions",
    "Sensors",
    "Limits",
    "SimResult",
    "BatchResult",
    "Controller",
    "check_controller",
    "CompiledStep",
    "make_controller",
    "simulate",
    "simulate_batch",
    "ConfigError",
    "Heli3dofError",
    "Heli3dofWarning",
]


def __getattr__(name: str):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'heli3dof' has no attribute {name!r}") from None
    value = importlib.import_module(f".{module}", __name__)
    if attr is not None:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from .animation import animate
    from .api import (
        build_scenario,
        compare,
        list_controllers,
        list_presets,
        load_scenario,
        run,
        sweep_rows,
    )
    from .api import list_presets as presets
    from .controllers.base import Controller, check_controller
    from .controllers.own import CompiledStep
    from .controllers.registry import make_controller
    from .errors import ConfigError, Heli3dofError, Heli3dofWarning
    from .identification import identify
    from .interop import linearize, to_nlsys
    from .model.disturbances import Disturbances, InputTorque, MeasurementOffset, StateJump
    from .model.extensions import PlantExtensions
    from .model.params import HeliParams
    from .model.references import Reference, Sine, Steps
    from .model.sensors import Sensors
    from .scenario.scenario import Scenario
    from .sim.engine import Limits, simulate, simulate_batch
    from .sim.result import BatchResult, SimResult
    from .tune.tuner import tune_gains

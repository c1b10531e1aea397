"""Controllers: the paper's adaptive controller and the baselines it is compared with."""

import dataclasses

from ..errors import ConfigError
from .adaptive import AdaptiveController
from .lqr import LQRController
from .pid import PIDController
from .smc import SMCController

#: Registry: name -> (class, defaults that make the named variant).
CONTROLLERS = {
    "adaptive": (AdaptiveController, {}),
    "pid": (PIDController, {}),
    "smc": (SMCController, {"switching": "sign"}),
    "smc-boundary": (SMCController, {"switching": "boundary"}),
    "lqr": (LQRController, {}),
}


def make_controller(name: str, base=None, **gains):
    """The controller ``name`` with ``gains`` set, starting from ``base`` when it is of that
    type (else from the named defaults); unknown names and gains are ``ConfigError``."""
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller name {name!r}; valid: {sorted(CONTROLLERS)}")
    cls, defaults = CONTROLLERS[name]
    valid = sorted(f.name for f in dataclasses.fields(cls) if f.init)
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise ConfigError(f"unknown gain(s) {unknown} for controller {name!r}; valid: {valid}")
    start = base if isinstance(base, cls) and base.name == name else cls(**defaults)
    return dataclasses.replace(start, **gains)


__all__ = [
    "CONTROLLERS", "AdaptiveController", "LQRController", "PIDController", "SMCController",
    "make_controller",
]  # fmt: skip

"""Controllers: the paper's adaptive controller (and later its variants and baselines)."""

import dataclasses

from ..errors import ConfigError
from .adaptive import AdaptiveController

CONTROLLERS = {"adaptive": AdaptiveController}


def make_controller(name: str, base=None, **gains):
    """The controller ``name`` with ``gains`` set, starting from ``base`` when it is of that
    type (else from the defaults); unknown names and gains are ``ConfigError``."""
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller name {name!r}; valid: {sorted(CONTROLLERS)}")
    cls = CONTROLLERS[name]
    valid = sorted(f.name for f in dataclasses.fields(cls) if f.init)
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise ConfigError(f"unknown gain(s) {unknown} for controller {name!r}; valid: {valid}")
    return dataclasses.replace(base if isinstance(base, cls) else cls(), **gains)


__all__ = ["AdaptiveController", "CONTROLLERS", "make_controller"]

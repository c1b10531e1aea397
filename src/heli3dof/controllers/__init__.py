"""Controllers: the paper's adaptive controller (and later its variants and baselines)."""

from ..errors import ConfigError
from .adaptive import AdaptiveController

CONTROLLERS = {"adaptive": AdaptiveController}


def make_controller(name: str, **gains):
    """A controller by registry name with keyword gains; unknown names are ``ConfigError``."""
    if name not in CONTROLLERS:
        raise ConfigError(f"unknown controller {name!r}; valid: {sorted(CONTROLLERS)}")
    return CONTROLLERS[name](**gains)


__all__ = ["AdaptiveController", "CONTROLLERS", "make_controller"]

"""Controllers: the paper's adaptive controller and the baselines it is compared with."""

import sys
import types
import warnings

from .adaptive import AdaptiveController
from .adaptive_lab import AdaptiveLabController
from .base import Controller, check_controller
from .lqr import LQRController
from .pid import PIDController
from .registry import CONTROLLERS, DESCRIPTIONS, ROBUST, is_user_controller, make_controller
from .smc import SMCController

__all__ = [
    "CONTROLLERS", "DESCRIPTIONS", "ROBUST", "AdaptiveController", "AdaptiveLabController",
    "Controller", "LQRController", "PIDController", "SMCController", "check_controller",
    "is_user_controller", "make_controller",
]  # fmt: skip


class _CallableModule(types.ModuleType):
    """Deprecated: this package was also callable as ``heli3dof.controllers(...)``; that form
    warns and calls ``heli3dof.list_controllers`` for one more version."""

    def __call__(self, *args, **kwargs):
        message = "heli3dof.controllers(...) is deprecated: call heli3dof.list_controllers(...)"
        warnings.warn(message, DeprecationWarning, stacklevel=2)
        from ..api import list_controllers

        return list_controllers(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule

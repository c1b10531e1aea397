"""Exception hierarchy: every user mistake is a ``ConfigError`` naming the key and what is valid."""


class Heli3dofError(Exception):
    """Base class of all heli3dof errors."""


class ConfigError(Heli3dofError, ValueError):
    """Invalid parameter, scenario key or value."""


class Heli3dofWarning(UserWarning):
    """Something a run does that its author probably did not mean (e.g. a disturbance after
    the end of the run, which never acts)."""


def warn(message: str, category: type[Warning] = Heli3dofWarning) -> None:
    """``warnings.warn`` attributed to the first caller outside heli3dof, so that a warning
    points at the user's line, not at the module of the package that noticed the problem."""
    import os
    import sys
    import types
    import warnings

    package = os.path.dirname(__file__) + os.sep
    frame: types.FrameType | None = sys._getframe(1)
    level = 2
    while frame is not None and frame.f_code.co_filename.startswith(package):
        frame, level = frame.f_back, level + 1
    warnings.warn(message, category, stacklevel=level)

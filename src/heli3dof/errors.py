"""Exception hierarchy: every user mistake is a ``ConfigError`` naming the key and what is valid."""


class Heli3dofError(Exception):
    """Base class of all heli3dof errors."""


class ConfigError(Heli3dofError, ValueError):
    """Invalid parameter, scenario key or value."""

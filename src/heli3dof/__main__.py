"""``python -m heli3dof``: the command line of ``heli3dof``."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())

"""Files written whole or not at all, and JSON-ready values.

``atomic_write`` is the one way heli3dof writes a file: into a temporary file in the same
folder (flushed and fsynced), then ``os.replace`` onto the target, so a reader never sees a
half-written file and an interrupted write leaves the old file (or none) and no debris.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path, *, binary: bool = False):
    """Open ``path`` for writing (text, or bytes if ``binary``) through a temporary file that
    replaces it on a clean exit and is removed on an error; creates the parent folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w", encoding=None if binary else "utf-8") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def file_stem(*names: str) -> str:
    """A file name stem from ``names`` joined by '-': every character other than a letter, a
    digit, '.', '_' or '-' becomes '-', leading dots and dashes are dropped, so the file
    always lands inside its folder (never empty: "run")."""
    text = "-".join(str(n) for n in names if str(n))
    safe = "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "-" for c in text)
    return safe.lstrip(".-")[:120] or "run"


def out_file(folder, *names: str, suffix: str = "") -> Path:
    """The path of a file a command writes into ``folder``, named from ``names`` by
    ``file_stem`` plus a fixed ``suffix`` (".csv"): always directly inside ``folder``,
    whatever the names hold (``/``, ``..``, NUL, a leading dot)."""
    if suffix and not (suffix[0] == "." and suffix[1:].isalnum() and suffix.isascii()):
        raise ValueError(f"suffix {suffix!r} is not a plain extension such as '.csv'")
    return Path(folder) / f"{file_stem(*names)}{suffix}"


def out_folder(value, flag: str = "--out"):
    """``value`` of an output option as a Path (None stays None); an empty or blank value is
    a ConfigError, not silently "no output"."""
    if value is None:
        return None
    if not str(value).strip():
        from .errors import ConfigError

        raise ConfigError(f"{flag} {str(value)!r} is empty; give a path or leave {flag} out")
    return Path(value)


def jsonable(obj, *, inf_as_string: bool = False):
    """``obj`` with numpy scalars as Python numbers and non-finite floats as None (JSON);
    with ``inf_as_string``, ±inf as the strings "inf" and "-inf" (NaN stays None)."""
    if isinstance(obj, dict):
        return {k: jsonable(v, inf_as_string=inf_as_string) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v, inf_as_string=inf_as_string) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), inf_as_string=inf_as_string)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        if inf_as_string and np.isinf(obj):
            return "inf" if obj > 0 else "-inf"
        return None
    return obj

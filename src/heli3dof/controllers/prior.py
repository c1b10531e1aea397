"""A controller's prior from a plant file: the ``[plant]`` table (``HeliParams`` fields) and,
if present, ``[extensions].rotor_lag`` [s] and ``[sensors].delay`` [samples] of a file such as
the ``plant.toml`` that ``heli3dof identify`` writes. The other keys of those tables (the
friction, for one) are checked but a prior has no use for them; any other table is an error.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..model.extensions import PlantExtensions
from ..model.params import HeliParams
from ..model.sensors import Sensors

#: Largest plant file read [bytes].
MAX_SIZE = 100_000


@dataclass(frozen=True)
class PlantPrior:
    """What a plant file tells a controller: the plant, and the rotor lag [s] and the
    measurement delay [samples] when the file gives them (else None)."""

    plant: HeliParams
    rotor_lag: float | None = None
    delay: int | None = None


def _table(doc: dict, key: str, cls, path: str):
    table = doc.get(key, {})
    if not isinstance(table, dict):
        raise ConfigError(f"prior {path!r}: [{key}] must be a table")
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(table) - fields)
    if unknown:
        raise ConfigError(f"prior {path!r}: unknown key(s) {unknown} in [{key}]; "
                          f"valid: {sorted(fields)}")  # fmt: skip
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})
    except (ConfigError, TypeError) as exc:
        raise ConfigError(f"prior {path!r} [{key}]: {exc}") from None


def read_prior(path) -> PlantPrior:
    """The ``PlantPrior`` of the plant file ``path`` (``ConfigError`` naming the file and key)."""
    where = str(path)
    p = Path(path)
    try:
        if not p.is_file():
            raise ConfigError(f"prior {where!r} does not exist or is not a file (a plant file "
                              f"such as heli3dof identify's plant.toml)")  # fmt: skip
        if p.stat().st_size > MAX_SIZE:
            raise ConfigError(f"prior {where!r} is over {MAX_SIZE} bytes")
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"prior {where!r}: not a TOML plant file ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"prior {where!r}: {exc.strerror or exc}") from None
    unknown = sorted(set(doc) - {"plant", "extensions", "sensors"})
    if unknown:
        raise ConfigError(f"prior {where!r}: unknown table(s) {unknown}; a plant file holds "
                          f"[plant], [extensions], [sensors]")  # fmt: skip
    if "plant" not in doc:
        raise ConfigError(f"prior {where!r} has no [plant] table")
    plant = _table(doc, "plant", HeliParams, where)
    ext = _table(doc, "extensions", PlantExtensions, where)
    sens = _table(doc, "sensors", Sensors, where)
    return PlantPrior(
        plant,
        ext.rotor_lag if "rotor_lag" in doc.get("extensions", {}) else None,
        sens.delay if "delay" in doc.get("sensors", {}) else None,
    )

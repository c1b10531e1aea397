"""Named vector layouts for the compiled kernels: one declaration per parameter or state
vector, from which offsets, sizes, packing and the tests derive.

A compiled kernel reads a flat float vector by offset; ``Layout`` names those offsets once::

    AUTOPILOT = Layout("autopilot", ("limit", 1), ("filter", 6), ...)
    ADAPTIVE = Layout("adaptive", AUTOPILOT, ("eta", 3), ("K", 3), ...)   # AUTOPILOT first
    ETA = ADAPTIVE.at("eta")          # a module-level int: a constant to numba

``pack`` builds a vector from every field by name (missing, unknown or wrongly sized fields
are errors) and ``unpack`` reads one back, so a kernel vector can never be assembled in the
wrong order silently. ``lanes`` reads and writes a field of one lane of a structure of arrays
(the lane kernels' flat arrays: row r of lane j at r·lanes + j) as a tuple.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .jit import njit


@dataclass(frozen=True)
class Layout:
    """Fields (name, size) laid out in order in a float vector of ``size`` entries."""

    name: str
    fields: tuple[tuple[str, int], ...]

    def __init__(self, name: str, *parts):
        """``parts``: (field name, size) pairs and Layouts (whose fields are inlined there)."""
        fields: list[tuple[str, int]] = []
        for part in parts:
            fields += part.fields if isinstance(part, Layout) else [tuple(part)]
        names = [f for f, _ in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {name!r} repeats a field: {names}")
        if any(not isinstance(n, int) or n < 1 for _, n in fields):
            raise ValueError(f"layout {name!r} has a field size < 1: {fields}")
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "fields", tuple(fields))

    @functools.cached_property
    def size(self) -> int:
        return sum(n for _, n in self.fields)

    @functools.cached_property
    def _slots(self) -> dict[str, tuple[int, int]]:
        """Field → (offset, size), for ``pack`` (which the engine calls several times a run)."""
        offsets = np.cumsum([0] + [n for _, n in self.fields]).tolist()
        return {name: (offsets[i], n) for i, (name, n) in enumerate(self.fields)}

    def at(self, field: str) -> int:
        """Offset of ``field``."""
        offset = 0
        for name, n in self.fields:
            if name == field:
                return offset
            offset += n
        raise KeyError(f"layout {self.name!r} has no field {field!r}; fields: {self.names}")

    def width(self, field: str) -> int:
        return dict(self.fields)[field]

    @property
    def names(self) -> list[str]:
        return [name for name, _ in self.fields]

    def row_names(self, **groups: tuple[str, ...]) -> tuple[str, ...]:
        """The name of every row in order: a one-row field's own name, and ``groups[field]``
        (one name per row) for a field of several rows (a controller's ``SIGNALS`` from its
        signal rows' layout, so a row's name and its offset cannot disagree)."""
        unknown = sorted(set(groups) - set(self.names))
        if unknown:
            raise ValueError(f"layout {self.name!r} has no field(s) {unknown}")
        out: list[str] = []
        for name, n in self.fields:
            rows = tuple(groups.get(name, (name,) if n == 1 else ()))
            if len(rows) != n:
                raise ValueError(f"layout {self.name!r}: {name} has {n} rows, named {rows}")
            out += rows
        if len(set(out)) != len(out):
            raise ValueError(f"layout {self.name!r} repeats a row name: {out}")
        return tuple(out)

    def pack(self, **values) -> np.ndarray:
        """The vector holding ``values`` (every field, a number for size-1 fields)."""
        slots = self._slots
        if values.keys() != slots.keys():
            missing = [n for n in self.names if n not in values]
            unknown = sorted(set(values) - set(self.names))
            raise ValueError(f"layout {self.name!r}: missing {missing}, unknown {unknown}")
        out = np.empty(self.size)
        for name, (offset, n) in slots.items():
            value = values[name]
            if n == 1 and isinstance(value, int | float):  # the common case, without numpy
                out[offset] = value
            else:
                value = np.asarray(value, float).reshape(-1)
                if value.size != n:
                    raise ValueError(
                        f"layout {self.name!r}: {name} needs {n} values, got {value.size}"
                    )
                out[offset : offset + n] = value
        return out

    def unpack(self, vector) -> dict[str, float | np.ndarray]:
        """Field name → value (a float for size-1 fields) of a vector of this layout."""
        vector = np.asarray(vector, float)
        if vector.shape != (self.size,):
            raise ValueError(f"layout {self.name!r} is {self.size} long, got {vector.shape}")
        return {
            name: float(vector[self.at(name)])
            if n == 1
            else vector[self.at(name) : self.at(name) + n]
            for name, n in self.fields
        }

    def lanes(self, field: str, lanes: int, count: int | None = None):
        """(load, store) of the first ``count`` (default: all) rows of ``field`` for one lane
        of a flat array of this layout's rows, ``lanes`` lanes per row: ``load(A, j)`` is the
        tuple of A[(at + c)·lanes + j], ``store(A, j, values)`` writes one back. Compiled
        inline, at constant offsets (numba builds no tuple in a loop: the code is generated)."""
        count = self.width(field) if count is None else count
        if not 1 <= count <= self.width(field):
            raise ValueError(f"layout {self.name!r}: {field} has {self.width(field)} rows")
        return _lane_access(self.at(field) * lanes, lanes, count)

    @functools.cached_property
    def load(self):
        """Compiled ``load(A, 0)``: the whole vector A of this layout as a tuple (the type a
        lane's ``lanes`` load gives, so a piece called on either compiles once)."""
        return _lane_access(0, 1, self.size)[0]


@functools.cache
def _lane_access(offset: int, lanes: int, count: int):
    items = ", ".join(f"A[{offset + c * lanes} + j]" for c in range(count))
    source = f"def load(A, j):\n    return ({items},)\n\ndef store(A, j, t):\n    {items}, = t\n"
    scope: dict = {}
    exec(compile(source, f"<heli3dof.layout lanes {offset} {lanes} {count}>", "exec"), scope)
    return njit(inline="always")(scope["load"]), njit(inline="always")(scope["store"])

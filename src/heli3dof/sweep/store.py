"""A sweep folder on disk: its manifest and its rows.

``OUT/sweep.json`` records the spec's hash and the chunk size; rows live in
``OUT/runs/part-KKKKKK.parquet``, one file per chunk of runs, each written atomically. Read
them all with ``read_rows`` (or ``pandas.read_parquet("OUT/runs")``).
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
from pathlib import Path

from .. import __version__
from ..errors import ConfigError, Heli3dofError
from ..io import atomic_write
from ..sim.metric_kernels import METRIC_NAMES
from .chunk import columns
from .spec import MAX_RUNS, SweepSpec

PARTS = "runs"


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise Heli3dofError("sweeps write Parquet: pip install 'heli3dof[sweep]'") from None
    return pa, pq


def schema(spec: SweepSpec):
    """The Arrow schema of a sweep's rows."""
    pa, _ = _pyarrow()
    fields = [("run", pa.int64()), ("controller", pa.string()), ("seed", pa.int64())]
    if spec.grid:
        fields += [("point", pa.int64()), ("draw", pa.int64())]
    fields += [(v.path, pa.float64()) for v in spec.variables]
    fields += [("success", pa.bool_()), ("message", pa.string()), ("t_fail", pa.float64())]
    fields += [(name, pa.float64()) for name in ("sigma_e", "sigma_c", *METRIC_NAMES)]
    return pa.schema(fields)


def part_path(out: Path, k: int) -> Path:
    return Path(out) / PARTS / f"part-{k:06d}.parquet"


def write_part(out: Path, k: int, cols: dict, spec: SweepSpec) -> Path:
    """Chunk ``k``'s rows as one Parquet file, written atomically."""
    pa, pq = _pyarrow()
    sch = schema(spec)
    table = pa.table([pa.array(cols[f.name], type=f.type) for f in sch], schema=sch)
    final = part_path(out, k)
    with atomic_write(final, binary=True) as fh:
        pq.write_table(table, fh)
    return final


def part_rows(path: Path) -> int:
    """Rows in a Parquet part (from its footer); -1 if it cannot be read."""
    _, pq = _pyarrow()
    try:
        return pq.read_metadata(path).num_rows
    except Exception:  # noqa: BLE001 - any unreadable file is simply not a finished part
        return -1


def read_rows(out, columns=None):
    """Every row of the sweep in ``out`` (a pyarrow Table, in run order)."""
    pa, pq = _pyarrow()
    files = sorted((Path(out) / PARTS).glob("part-*.parquet"))
    if not files:
        raise Heli3dofError(f"no sweep results in {out}")
    return pa.concat_tables([pq.read_table(f, columns=columns) for f in files])


# ---------------------------------------------------------------- summary


# ---------------------------------------------------------------- figures


MANIFEST = "sweep.json"


def chunk_ranges(spec: SweepSpec, chunk_size: int) -> list[tuple[int, int, int]]:
    """(k, start, stop) of every chunk."""
    n = spec.total_runs
    return [(k, a, min(a + chunk_size, n)) for k, a in enumerate(range(0, n, chunk_size))]


def _manifest(spec: SweepSpec, chunk_size: int) -> dict:
    return {
        "spec_hash": spec.digest(),
        "name": spec.name,
        "base": spec.base.name,
        "controllers": list(spec.controllers),
        "variables": [
            {"path": v.path, "kind": v.kind, "params": list(v.params)} for v in spec.variables
        ],  # fmt: skip
        "runs": spec.total_runs,
        "draws_per_point": spec.runs,
        "grid_points": spec.points,
        "seed": spec.seed,
        "chunk_size": chunk_size,
        "columns": columns(spec),
        "heli3dof": __version__,
    }


LOCK = ".lock"


def check_folder(out: Path, resume: bool) -> None:
    """Refuse ``out`` when it cannot take this sweep: ``resume`` needs a sweep there; a new
    sweep needs a missing or empty folder (never another sweep or the user's files)."""
    manifest = out / MANIFEST
    if resume and not manifest.exists():
        raise ConfigError(f"nothing to resume in {out}: it holds no sweep ({MANIFEST})")
    if not resume and out.exists():
        if not out.is_dir():
            raise ConfigError(f"--out {out} is not a folder")
        if manifest.exists():
            raise ConfigError(
                f"{out} already holds a sweep; pass --resume to complete it or choose another --out"
            )
        if any(out.iterdir()):
            raise ConfigError(f"--out {out} is a folder with other files, not a sweep; choose "
                              "a new or empty folder")  # fmt: skip


@contextlib.contextmanager
def lock(out: Path):
    """Hold ``out`` for this process: a lock file with the pid, created exclusively and
    removed on exit; a lock left by a process that no longer runs (on this host) is stale and
    taken over; a live one refuses the second sweep."""
    path = out / LOCK
    me = f"{os.getpid()} {socket.gethostname()}"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            owner = path.read_text().split() if path.exists() else []
            pid = int(owner[0]) if owner and owner[0].isdigit() else None
            same_host = len(owner) > 1 and owner[1] == socket.gethostname()
            if pid is not None and (not same_host or process_alive(pid)):
                raise ConfigError(
                    f"{out} is in use by another sweep (pid {pid} on {' '.join(owner[1:])}); "
                    f"wait for it, or remove {path} if that process is gone"
                ) from None
            path.unlink(missing_ok=True)  # stale
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(me)
        break
    try:
        yield
    finally:
        path.unlink(missing_ok=True)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` of this host is running (one of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def prepare(out: Path, spec: SweepSpec, *, resume: bool, spec_text: str | None = None) -> int:
    """Set up ``out`` for ``spec`` and return the chunk size to use (the stored one when
    resuming); stale temporary part files are removed."""
    path = out / MANIFEST
    if path.exists():
        if not resume:
            raise ConfigError(
                f"{out} already holds a sweep; pass --resume to complete it or choose another --out"
            )
        try:
            stored = json.loads(path.read_text())
            digest, chunk = stored["spec_hash"], int(stored["chunk_size"])
        except (ValueError, KeyError, TypeError):
            raise Heli3dofError(f"{path} is not a sweep manifest") from None
        if not 1 <= chunk <= MAX_RUNS:
            raise Heli3dofError(f"{path}: chunk_size {stored['chunk_size']!r} is not an "
                                f"integer in 1..{MAX_RUNS}; not a sweep manifest")  # fmt: skip
        if digest != spec.digest():
            raise ConfigError(
                f"cannot resume: the spec differs from the sweep in {out} (spec hash "
                f"{digest[:12]} on disk, {spec.digest()[:12]} now); use the same spec and "
                f"--runs, or another --out"
            )
    else:
        if (out / PARTS).is_dir() and any((out / PARTS).glob("part-*.parquet")):
            raise ConfigError(f"{out / PARTS} holds parts but no {MANIFEST}; not a sweep folder")
        chunk = spec.chunk_size
        with atomic_write(path) as fh:
            json.dump(_manifest(spec, chunk), fh, indent=2)
        if spec_text is not None:
            with atomic_write(out / "spec.toml") as fh:
                fh.write(spec_text)
    (out / PARTS).mkdir(parents=True, exist_ok=True)
    for stale in (out / PARTS).glob(".part-*.tmp"):
        stale.unlink(missing_ok=True)
    return chunk


def pending(out: Path, spec: SweepSpec, chunk_size: int) -> list[tuple[int, int, int]]:
    """Chunks without a complete part on disk (a part with the wrong row count is redone)."""
    m = len(spec.controllers)
    todo = []
    for k, a, b in chunk_ranges(spec, chunk_size):
        p = part_path(out, k)
        if p.exists() and part_rows(p) == (b - a) * m:
            continue
        p.unlink(missing_ok=True)
        todo.append((k, a, b))
    return todo

"""Monte Carlo and grid sweeps: chunks of runs on a backend, rows to Parquet, resumable.

``run_sweep(spec, out)`` splits the runs into chunks of ``spec.chunk_size`` (chunk k holds
runs [k·C, (k+1)·C)), runs each chunk for every controller through the batch engine, and
writes its rows as ``OUT/runs/part-KKKKKK.parquet`` atomically. Backends: ``local`` (the
parallel numba batch in this process, all cores or ``workers`` threads) or Dask
(``dask="local"`` starts a LocalCluster of ``workers`` single-threaded processes, or the
address of a running scheduler); both give the same rows bit for bit, since a run depends
only on (spec, run index).

``OUT/sweep.json`` records the spec's hash and the chunk size. ``resume=True`` keeps the
parts already written, removes stale temporary files and runs the missing chunks; resuming
with a different spec is an error. Dask tasks are pure and keyed by (spec hash, chunk), so a
worker lost mid-task just has its chunk recomputed elsewhere.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, Heli3dofError
from ..sim import checks
from .backends import _distributed, dask_backend, local_backend
from .figures import write_figures
from .spec import SweepSpec
from .store import MANIFEST, PARTS, _pyarrow, check_folder, lock, pending, prepare, write_part
from .summary import summary_data, summary_rows, write_summary


@dataclass(frozen=True)
class SweepOutcome:
    """What a finished sweep wrote: rows (runs × controllers), failures among them, chunks
    computed in this session (the rest were on disk), wall time [s] and files."""

    out: Path
    rows: int
    failures: int
    computed_chunks: int
    elapsed: float
    summary: list[dict]
    files: list[Path] = field(default_factory=list)


class Progress:
    """One ``\\r`` line on a stream: runs done, runs/s, ETA, failures so far."""

    def __init__(self, total: int, done: int = 0, stream=None, every: float = 0.25):
        self.total, self.done, self.failures = total, done, 0
        self.start_done, self.t0, self.last = done, time.perf_counter(), 0.0
        self.stream, self.every = stream, every

    @property
    def rate(self) -> float:
        dt = time.perf_counter() - self.t0
        return (self.done - self.start_done) / dt if dt > 0 else math.nan

    def update(self, rows: int, failures: int) -> None:
        self.done += rows
        self.failures += failures
        now = time.perf_counter()
        if self.stream is not None and (now - self.last >= self.every or self.done >= self.total):
            self.last = now
            rate = self.rate
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            eta_s = (
                "--:--" if not math.isfinite(eta) else time.strftime("%H:%M:%S", time.gmtime(eta))
            )
            pct = 100.0 * self.done / max(1, self.total)
            self.stream.write(
                f"\rsweep: {self.done}/{self.total} runs ({pct:.0f} %)  {rate:.0f} runs/s  "
                f"ETA {eta_s}  failures {self.failures}   "
            )  # fmt: skip
            self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.stream.write("\n")
            self.stream.flush()


def run_sweep(
    spec: SweepSpec,
    out,
    *,
    resume: bool = False,
    workers: int | None = None,
    dask: str | None = None,
    client=None,
    progress=sys.stderr,
    spec_text: str | None = None,
    figures: bool = True,
) -> SweepOutcome:
    """Run (or complete, with ``resume``) ``spec`` into folder ``out``; see the module doc.

    ``client``: an existing ``distributed.Client`` to use (implies the Dask backend)."""
    _pyarrow()  # the extras and the options, before anything is written
    if dask is not None or client is not None:
        _distributed()
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):  # fmt: skip
        raise ConfigError(f"--workers must be an integer >= 1, got {workers!r}")
    if dask is None and client is None and workers is not None:
        import numba

        most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # numba sets it at import
        if workers > most:
            raise ConfigError(
                f"--workers must be in 1..{most} for the local backend, got {workers}"
            )
    out = Path(out)
    check_folder(out, resume)
    base = spec.base
    n, substeps = checks.samples(base.duration, base.fs), checks.substeps(base.substeps)
    m = len(spec.controllers)
    checks.work(spec.total_runs * m, n, substeps, 0.0)
    t0 = time.perf_counter()
    existed = out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with lock(out):
            chunk = prepare(out, spec, resume=resume, spec_text=spec_text)
            todo = pending(out, spec, chunk)
            total = spec.total_runs * m
            done = total - sum((b - a) * m for _, a, b in todo)
            backend = _run_chunks(spec, out, todo, Progress(total, done, progress), workers,
                                  dask, client)  # fmt: skip
            elapsed = time.perf_counter() - t0
            data = _check_complete(out, spec)
            rows = summary_rows(spec, data)
            info = {
                "spec_hash": spec.digest(), "elapsed": elapsed, "backend": backend,
                "rate": (total - done) / elapsed if elapsed > 0 else math.nan,
            }  # fmt: skip
            files = write_figures(out, spec, data) if figures else []
            info["figures"] = files
            files = [*write_summary(out, spec, rows, info), *files]
    except BaseException:
        if not resume and not any((out / PARTS).glob("part-*.parquet")):
            _discard(out, existed)  # a sweep that failed before its first part leaves nothing
        raise
    return SweepOutcome(
        out, total, int(np.count_nonzero(~data["success"])), len(todo), elapsed, rows, files
    )


def _run_chunks(spec, out, todo, bar, workers, dask, client) -> str:
    """Run the chunks ``todo`` on the backend, writing each part as it comes; the backend's
    name."""
    if client is not None or dask is not None:
        chunks = dask_backend(spec, todo, dask or "local", workers, client)
        backend = f"dask ({dask or 'client'})"
    else:
        chunks = local_backend(spec, todo, workers)
        backend = "local"
    try:
        for k, cols in chunks:
            write_part(out, k, cols, spec)
            bar.update(len(cols["run"]), int(np.count_nonzero(~cols["success"])))
    finally:
        chunks.close()
        bar.close()
    return backend


def _discard(out: Path, existed: bool) -> None:
    """Remove what a new sweep wrote into ``out`` before its first part (and ``out`` itself
    if the sweep made it)."""
    for name in (MANIFEST, "spec.toml"):
        (out / name).unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        (out / PARTS).rmdir()
        if not existed:
            out.rmdir()


def _check_complete(out: Path, spec: SweepSpec) -> dict:
    """The summary's columns, after checking that every (run, controller) is there once."""
    data = summary_data(out, spec)
    m = len(spec.controllers)
    key = np.where(data["controller"] >= 0, data["run"] * m + data["controller"], -1)
    expected = spec.total_runs * m
    distinct = np.unique(key).size
    if key.size != expected or distinct != expected or (key < 0).any():
        raise Heli3dofError(f"{out}: {key.size} rows, {distinct} distinct, expected {expected}")
    return data

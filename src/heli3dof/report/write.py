"""The writer of a reproduction: given the studies' data, it writes every output file into a
directory, each atomically. It draws figures from recorded results and never simulates."""

from __future__ import annotations

import csv
import multiprocessing
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

from .. import plots
from ..io import atomic_write
from ..studies.montecarlo import MC_SEED
from .context import ReportContext, StudyData
from .sections import figures, render_report
from .tables import csv_value, metrics_markdown, metrics_rows


def _write_csv(path: Path, header: list, rows: list[list]) -> None:
    with atomic_write(path) as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(rows)


def _draw(build, path: Path) -> float:
    """Draw one figure of the plan and save it; returns the seconds it took."""
    start = time.perf_counter()
    plots.save_png(build(), path)
    return time.perf_counter() - start


def _done(seconds: float) -> Future:
    future: Future[float] = Future()
    future.set_result(seconds)
    return future


class FigureDrawer:
    """Draws the report's figures into ``out_dir`` in worker processes (forked, one per
    core), so they render beside the studies that are still running and beside each other.
    Each figure is drawn by the same builder as in one process (``sections.figures.plan``),
    so the files are the same. Where processes cannot be forked (or ``workers`` is 0) the
    figures are drawn here, one after the other, when submitted."""

    def __init__(self, out_dir, workers: int | None = None):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.futures: dict[str, tuple[str, Future]] = {}
        workers = (os.cpu_count() or 1) if workers is None else workers
        fork = "fork" in multiprocessing.get_all_start_methods()
        self.pool = None
        if workers > 0 and fork:
            context = multiprocessing.get_context("fork")
            self.pool = ProcessPoolExecutor(workers, mp_context=context)

    def submit(self, data: StudyData) -> None:
        """Start drawing every figure of ``data``'s plan not submitted yet."""
        for key, (file, build) in figures.plan(data).items():
            if key in self.futures:
                continue
            if self.pool is None:
                future = _done(_draw(build, self.out / file))
            else:
                future = self.pool.submit(_draw, build, self.out / file)
            self.futures[key] = (file, future)

    def collect(self, data: StudyData, say) -> dict[str, str]:
        """Wait for every figure of ``data``'s plan (key -> file, in the plan's order)."""
        self.submit(data)
        drawn = {}
        for key, (file, _) in figures.plan(data).items():
            seconds = self.futures[key][1].result()
            drawn[key] = file
            say(f"figure {file} ({seconds:.1f} s)")
        return drawn

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(cancel_futures=True)
            self.pool = None

    def __enter__(self) -> FigureDrawer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_outputs(out_dir, data: StudyData, *, progress=None, drawer=None) -> Path:
    """Write into ``out_dir``: per run ``<name>.csv`` and ``<name>.json``; ``metrics.csv``
    and ``metrics.md``; ``compare.csv`` and ``compare.md`` of the comparison; the figures
    (``sections.figures.plan``); ``monte_carlo.csv`` of the robust study; ``report.md``;
    ``realistic.csv`` of the realistic-plant study. Returns the path of report.md;
    ``progress`` gets one-line status messages. ``drawer``: a ``FigureDrawer`` on
    ``out_dir`` that may already draw some of the figures (default: a new one, closed on
    return)."""
    say = progress or (lambda msg: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    own = drawer is None
    drawer = FigureDrawer(out) if own else drawer
    try:
        drawer.submit(data)  # the figures draw while the tables are written
        _write_tables(out, data)
        drawn = drawer.collect(data, say)
    finally:
        if own:
            drawer.close()
    mc = data.robust.monte_carlo if data.robust is not None else None
    if mc is not None:
        keys = list(mc[0]) if mc else []
        _write_csv(out / "monte_carlo.csv", ["seed", *keys],
                   [[MC_SEED, *(csv_value(r[k]) for k in keys)] for r in mc])  # fmt: skip
    path = out / "report.md"
    with atomic_write(path) as fh:
        fh.write(render_report(ReportContext.build(data, drawn)))
    if data.realistic is not None:
        rows = data.realistic["degradation"]
        keys = list(rows[0])
        _write_csv(out / "realistic.csv", keys, [[csv_value(r[k]) for k in keys] for r in rows])
    say(f"wrote {path}")
    return path


def _write_tables(out: Path, data: StudyData) -> None:
    """The runs' series and summaries, the metrics and the comparison tables."""
    for run in data.runs:
        name = run.scenario.name
        run.result.to_csv(out / f"{name}.csv")
        run.result.to_json(out / f"{name}.json", run.scenario.events())
    _write_csv(out / "metrics.csv", *metrics_rows(data.runs))
    with atomic_write(out / "metrics.md") as fh:
        fh.write("# Metrics\n\n" + metrics_markdown(data.runs))
    if data.comparison is not None:
        from ..studies.compare import write_comparison

        write_comparison(data.comparison, out, figures=False)

"""A sweep's figures: histograms of σ_e and σ_c, success against each [vary] variable and,
for grids, maps of success and median σ_e over the ``map`` variables (PNG, Agg)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from ..io import atomic_write
from .spec import SweepSpec


def _subplots(nrows: int, ncols: int, figsize, squeeze: bool = True):
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=squeeze)


def _save(fig, path: Path) -> Path:
    with atomic_write(path, binary=True) as fh:
        fig.savefig(fh, format="png", dpi=110)
    return path


def _hist_sigma(out: Path, spec: SweepSpec, data: dict) -> Path:
    fig, axes = _subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in zip(axes, ("sigma_e", "sigma_c"), ("σ_e", "σ_c"), strict=True):
        ok = data["success"] & np.isfinite(data[key]) & (data[key] > 0)
        if ok.any():
            lo, hi = np.log10(data[key][ok].min()), np.log10(data[key][ok].max())
            bins = np.logspace(lo, hi + 1e-9, 40)
            for name in spec.controllers:
                mine = data["controller"] == spec.controllers.index(name)
                v = data[key][ok & mine]
                rate = np.mean(data["success"][mine])
                ax.hist(v, bins=bins, histtype="step", lw=1.5, label=f"{name} ({rate:.0%} ok)")
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(f"{label} (runs that kept control)")
        ax.set_ylabel("runs")
        ax.legend(fontsize=8)
    fig.suptitle(f"{spec.name}: {spec.total_runs} runs per controller")
    fig.tight_layout()
    path = _save(fig, out / "hist_sigma.png")
    return path


def _scaled(x: np.ndarray) -> tuple[np.ndarray, float]:
    """``x`` divided by a power of ten when its values are too large for an axis to tick
    (the span of a normal with std 1e308 overflows), and that power."""
    finite = np.abs(x[np.isfinite(x)])
    top = float(finite.max()) if finite.size else 0.0
    if top < 1e100:
        return x, 1.0
    scale = 10.0 ** np.floor(np.log10(top))
    return x / scale, float(scale)


def _edges(x: np.ndarray, n: int) -> np.ndarray:
    """``n`` bins over the finite values of ``x``, increasing even for one value or a span
    wider than the largest float (a normal with std 1e308)."""
    x = x[np.isfinite(x)]
    lo, hi = (float(x.min()), float(x.max())) if x.size else (0.0, 1.0)
    t = np.linspace(0.0, 1.0, n + 1)
    with np.errstate(all="ignore"):
        edges = lo * (1.0 - t) + hi * t  # never hi - lo, which may overflow
        if not np.all(np.diff(edges) > 0):
            pad = max(abs(lo) * 1e-6, 1e-12)
            edges = (lo - pad) * (1.0 - t) + (lo + pad) * t
    return edges


def _success_by_value(out: Path, spec: SweepSpec, data: dict) -> Path | None:
    variables = spec.vary[:6]
    if not variables:
        return None
    fig, axes = _subplots(1, len(variables), figsize=(4 * len(variables), 3.4), squeeze=False)
    for ax, v in zip(axes[0], variables, strict=True):
        x, scale = _scaled(data[v.path])
        edges = _edges(x, 20)
        first = (data["controller"] == 0) & np.isfinite(x)
        ax.hist(x[first], bins=edges, color="0.85", label="draws")
        ax.set_xlabel(v.path + ("" if scale == 1.0 else f" (× {scale:.0e})"))
        ax.set_ylabel("draws")
        twin = ax.twinx()
        centres = 0.5 * (edges[1:] + edges[:-1])
        for name in spec.controllers:
            mine = data["controller"] == spec.controllers.index(name)
            idx = np.clip(np.searchsorted(edges, x[mine], side="right") - 1, 0, 19)
            count = np.bincount(idx, minlength=20)
            ok = np.bincount(idx, weights=data["success"][mine], minlength=20)
            with np.errstate(invalid="ignore", divide="ignore"):
                twin.plot(centres, ok / count, marker=".", label=name)
        twin.set_ylim(-0.02, 1.02)
        twin.set_ylabel("success rate")
    twin.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    path = _save(fig, out / "success_by_value.png")
    return path


def map_table(spec: SweepSpec, data: dict, name: str):
    """(x values, y values or None, success rate, median σ_e) over the ``map`` variables for
    controller ``name``, aggregated over draws and any other grid variable."""
    mine = data["controller"] == spec.controllers.index(name)
    grids = {v.path: np.asarray(v.params) for v in spec.grid}
    axes = [grids[p] for p in spec.map_axes]
    idx = [
        np.searchsorted(np.sort(a), data[p][mine]) for a, p in zip(axes, spec.map_axes, strict=True)
    ]
    shape = tuple(a.size for a in axes)
    flat = np.ravel_multi_index(idx, shape)
    count = np.bincount(flat, minlength=math.prod(shape))
    ok = data["success"][mine]
    rate = np.bincount(flat, weights=ok, minlength=count.size) / np.maximum(count, 1)
    sigma = np.full(count.size, np.nan)
    s_e = data["sigma_e"][mine]
    for cell in np.unique(flat[ok]):
        sigma[cell] = np.median(s_e[ok & (flat == cell)])
    values = [np.sort(a) for a in axes]
    return (
        values[0],
        values[1] if len(values) > 1 else None,
        rate.reshape(shape),
        sigma.reshape(shape),
    )


def _maps(out: Path, spec: SweepSpec, data: dict) -> list[Path]:
    if not spec.map_axes:
        return []
    from matplotlib.colors import LogNorm

    paths = []
    m = len(spec.controllers)
    for what, title in (("success", "success rate"), ("sigma_e", "median σ_e (kept control)")):
        fig, axes = _subplots(1, m, figsize=(4.6 * m, 3.9), squeeze=False)
        for ax, name in zip(axes[0], spec.controllers, strict=True):
            x, y, rate, sigma = map_table(spec, data, name)
            z = rate if what == "success" else sigma
            if y is None:
                ax.plot(x, z, marker="o")
                ax.set_xlabel(spec.map_axes[0])
                ax.set_ylabel(title)
            else:
                finite = z[np.isfinite(z) & (z > 0)]
                norm = (
                    None if what == "success" or finite.size == 0
                    else LogNorm(finite.min(), max(finite.max(), finite.min() * 1.0001))
                )  # fmt: skip
                kw = {"vmin": 0.0, "vmax": 1.0, "cmap": "RdYlGn"} if what == "success" else {}
                im = ax.imshow(z.T, origin="lower", aspect="auto", norm=norm, **kw)
                ax.set_xticks(range(x.size), [f"{v:.3g}" for v in x], rotation=45, fontsize=7)
                ax.set_yticks(range(y.size), [f"{v:.3g}" for v in y], fontsize=7)
                ax.set_xlabel(spec.map_axes[0])
                ax.set_ylabel(spec.map_axes[1])
                fig.colorbar(im, ax=ax, label=title)
                if z.size <= 144:
                    for (i, j), v in np.ndenumerate(z):
                        text = "" if not np.isfinite(v) else f"{v:.2g}"
                        ax.text(i, j, text, ha="center", va="center", fontsize=6)
            ax.set_title(name)
        fig.tight_layout()
        paths.append(_save(fig, out / f"map_{what}.png"))
    return paths


def write_figures(out: Path, spec: SweepSpec, data: dict) -> list[Path]:
    """Histograms, success against each [vary] variable and the grid maps (PNG, Agg)."""
    out = Path(out)
    paths = [_hist_sigma(out, spec, data), _success_by_value(out, spec, data)]
    paths += _maps(out, spec, data)
    return [p for p in paths if p is not None]

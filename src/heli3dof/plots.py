"""Figures in the manner of the paper's Figs. 3-8 and 10, and a Lyapunov diagnostic.

Every function is a pure consumer: it takes ``SimResult`` objects (and never runs a
simulation) and returns a ``matplotlib.figure.Figure`` drawn on an Agg canvas, so nothing
here touches pyplot's global state or needs a screen. ``save_png`` writes a figure
atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .io import atomic_write
from .model.params import REGRESSOR_NAMES
from .sim.result import SimResult

#: Colours per axis, shared by every figure (roll ε, yaw ψ, pitch θ).
AXIS_COLOURS = {"eps": "C0", "psi": "C1", "theta": "C2"}
#: Colours of the control signals v1, v2, u2.
CONTROL_COLOURS = {"v1": "C3", "v2": "C4", "u2": "C5"}
FAIL_COLOUR = "crimson"
DPI = 110

_PARAM_LABELS = {
    "P_eps_J": (r"$\hat P_{\epsilon,1}$  ($J_\epsilon/L_a$)", "kg m"),
    "P_eps_G": (r"$\hat P_{\epsilon,2}$  ($G/L_a$)", "N"),
    "P_psi": (r"$\hat P_\psi$  ($J_\psi/L_a$)", "kg m"),
    "P_theta": (r"$\hat P_\theta$  ($J_\theta/L_h$)", "kg m"),
}


# --------------------------------------------------------------------------- helpers


def new_figure(width: float, height: float) -> Figure:
    """An empty figure of ``width`` × ``height`` [in] on an Agg canvas, constrained layout."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path, *, dpi: int = DPI) -> Path:
    """Write ``fig`` as PNG atomically (``io.atomic_write``)."""
    with atomic_write(path, binary=True) as fh:
        fig.savefig(fh, format="png", dpi=dpi)
    return Path(path)


def _duration(result: SimResult) -> float:
    return result.info.duration


def _limit(result: SimResult) -> float | None:
    """The controller's saturation level [N] to draw, if it has one and it acts."""
    controller = result.info.controller
    limit = getattr(controller, "limit", None)
    saturation = getattr(controller, "saturation", "virtual")
    return float(limit) if isinstance(limit, int | float) and saturation != "none" else None


def _panel(ax, letter: str, title: str) -> None:
    ax.set_title(f"({letter}) {title}", loc="left", fontsize=10)


def _time_axis(ax, result: SimResult, *, label: bool = True, legend_fail: bool = True) -> None:
    ax.set_xlim(0.0, _duration(result))
    ax.grid(True, alpha=0.3)
    if label:
        ax.set_xlabel("time [s]")
    if not result.success and result.t_fail is not None:
        text = f"lost control ({result.t_fail:.2f} s)" if legend_fail else None
        ax.axvline(result.t_fail, color=FAIL_COLOUR, lw=1.2, ls="-", label=text)


def _events(ax, events: Sequence[float]) -> None:
    for i, t in enumerate(events):
        ax.axvline(t, color="0.5", lw=0.7, ls=":", label="event" if i == 0 else None)


def _title(result: SimResult, title: str | None) -> str:
    text = title or result.info.scenario
    if not result.success:
        text += f"\nLOST CONTROL: {result.message}"
    return text


def _intervals(mask: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, end) times of the runs of True in ``mask`` (each sample covers [t, t + dt))."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return []
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(float(t[a]), float(t[b - 1] + dt)) for a, b in zip(starts, ends, strict=True)]


def _shade_saturation(ax, result: SimResult, *, label: bool = True) -> None:
    sat = result.signals.get("saturated")
    if sat is None:
        return
    for i, (a, b) in enumerate(_intervals(sat > 0.5, result.t, result.dt)):
        ax.axvspan(a, b, color="orange", alpha=0.25, lw=0, label="saturated" if i == 0 else None)


def _plot_errors(ax, result: SimResult) -> None:
    e = result.errors
    labels = (r"$e_\epsilon$", r"$e_\psi$", r"$e_\theta$")
    for i, axis in enumerate(("eps", "psi", "theta")):
        ax.plot(result.t, e[:, i], color=AXIS_COLOURS[axis], lw=1.0, label=labels[i])
    ax.set_ylabel("error [rad]")


def _plot_controls(ax, result: SimResult) -> None:
    s = result.signals
    series = (("v1", s.get("v1")), ("v2", s.get("v2")), ("u2", result.u[:, 1]))
    labels = {"v1": r"$v_1$", "v2": r"$v_2$", "u2": r"$u_2$"}
    for name, values in series:
        if values is not None:
            ax.plot(result.t, values, color=CONTROL_COLOURS[name], lw=0.9, label=labels[name])
    limit = _limit(result)
    if limit is not None:
        ax.axhline(limit, color="k", lw=0.8, ls="--", label=f"±{limit:g} N saturation")
        ax.axhline(-limit, color="k", lw=0.8, ls="--")
        ax.set_ylim(-1.25 * limit, 1.25 * limit)
    ax.set_ylabel("control [N]")


def _legend(ax, **kw) -> None:
    ax.legend(fontsize=8, loc=kw.pop("loc", "best"), ncol=kw.pop("ncol", 1), **kw)


# --------------------------------------------------------------------------- figures


def response_figure(
    result: SimResult, *, title: str | None = None, events: Sequence[float] = ()
) -> Figure:
    """Figs. 4, 6, 8, 10: (a) tracking errors, (b) yaw, (c) pitch, (d) roll, (e) controls.

    ``events`` [s] (e.g. disturbance times) are marked with dotted lines in panel (a). A run
    that lost control has its ``t_fail`` marked in every panel and its message in the title.
    """
    fig = new_figure(11.0, 9.0)
    grid = fig.add_gridspec(3, 2)
    ax_e = fig.add_subplot(grid[0, 0])
    ax_psi = fig.add_subplot(grid[0, 1], sharex=ax_e)
    ax_theta = fig.add_subplot(grid[1, 0], sharex=ax_e)
    ax_eps = fig.add_subplot(grid[1, 1], sharex=ax_e)
    ax_u = fig.add_subplot(grid[2, :], sharex=ax_e)
    t, x, ref = result.t, result.x, result.ref

    _plot_errors(ax_e, result)
    _events(ax_e, events)
    _panel(ax_e, "a", "tracking errors")

    ax_psi.plot(t, x[:, 1], color=AXIS_COLOURS["psi"], lw=1.2, label=r"$\psi$")
    ax_psi.plot(t, ref[:, 1], color="k", lw=0.9, ls="--", label=r"$\psi^*$")
    ax_psi.set_ylabel("yaw [rad]")
    _panel(ax_psi, "b", "yaw")

    theta_star = result.signals.get("theta_star")
    ax_theta.plot(t, x[:, 2], color=AXIS_COLOURS["theta"], lw=1.2, label=r"$\theta$")
    if theta_star is not None:
        ax_theta.plot(t, theta_star, color="k", lw=0.9, ls="--", label=r"$\theta^*$")
    ax_theta.set_ylabel("pitch [rad]")
    _panel(ax_theta, "c", "pitch")

    ax_eps.plot(t, x[:, 0], color=AXIS_COLOURS["eps"], lw=1.2, label=r"$\epsilon$")
    ax_eps.plot(t, ref[:, 0], color="k", lw=0.9, ls="--", label=r"$\epsilon^*$")
    ax_eps.set_ylabel("roll [rad]")
    _panel(ax_eps, "d", "roll")

    _plot_controls(ax_u, result)
    _panel(ax_u, "e", "control signals")

    for ax in (ax_e, ax_psi, ax_theta, ax_eps, ax_u):
        _time_axis(ax, result, legend_fail=ax is ax_e)
        _legend(ax, ncol=2 if ax is not ax_u else 5, loc="upper right")
    fig.suptitle(_title(result, title), fontsize=11, color="k" if result.success else FAIL_COLOUR)
    return fig


def estimates_figure(result: SimResult, *, title: str | None = None) -> Figure:
    """Fig. 5: (a) P̂_ε (both components), (b) P̂_θ, (c) P̂_ψ, with their true values (Eq. 10,
    ``info.true_params``) dashed."""
    true = dict(zip(REGRESSOR_NAMES, result.info.true_params, strict=True))
    if not any(key in result.signals for key in REGRESSOR_NAMES):
        fig = new_figure(8.0, 2.0)
        fig.text(0.5, 0.5, f"controller {result.info.controller_name!r} records no parameter "
                 f"estimates ({', '.join(REGRESSOR_NAMES)})", ha="center", va="center")  # fmt: skip
        return fig
    fig = new_figure(11.0, 7.0)
    grid = fig.add_gridspec(2, 2)
    panels = (
        ("a", r"$\hat P_\epsilon$", fig.add_subplot(grid[0, :]), ("P_eps_J", "P_eps_G")),
        ("b", r"$\hat P_\theta$", fig.add_subplot(grid[1, 0]), ("P_theta",)),
        ("c", r"$\hat P_\psi$", fig.add_subplot(grid[1, 1]), ("P_psi",)),
    )
    for k, (letter, heading, ax, keys) in enumerate(panels):
        units = set()
        for j, key in enumerate(keys):
            if key not in result.signals:
                continue
            colour = f"C{2 * k + j}"
            label, unit = _PARAM_LABELS.get(key, (key, ""))
            units.add(unit)
            ax.plot(result.t, result.signals[key], color=colour, lw=1.3, label=label)
            if np.isfinite(true.get(key, np.nan)):
                ax.axhline(
                    true[key], color=colour, lw=1.0, ls="--", label=f"true {true[key]:.4g} {unit}"
                )
        ax.set_ylabel("estimate [" + " / ".join(sorted(units)) + "]")
        _panel(ax, letter, heading)
        _time_axis(ax, result, legend_fail=k == 0)
        _legend(ax, ncol=2, loc="best")
    fig.suptitle(_title(result, title or "parameter estimates"), fontsize=11)
    return fig


def reference_figure(result: SimResult, *, title: str | None = None) -> Figure:
    """Fig. 3: the desired roll ε* and yaw ψ* of a run (its sampled reference)."""
    fig = new_figure(8.0, 3.6)
    ax = fig.add_subplot()
    ax.plot(
        result.t, result.ref[:, 0], color=AXIS_COLOURS["eps"], lw=1.4, label=r"roll $\epsilon^*$"
    )
    ax.plot(result.t, result.ref[:, 1], color=AXIS_COLOURS["psi"], lw=1.4, label=r"yaw $\psi^*$")
    ax.set_ylabel("desired angle [rad]")
    ax.set_xlim(0.0, _duration(result))
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    _legend(ax, loc="upper right")
    ax.set_title(title or "desired trajectories", fontsize=11)
    return fig


def mass_figure(doubled: SimResult, halved: SimResult, *, title: str | None = None) -> Figure:
    """Fig. 7: tracking errors for (a) doubled and (b) halved mass, and the control signals
    for (c) doubled and (d) halved mass."""
    fig = new_figure(11.0, 7.0)
    axes = fig.subplots(2, 2, sharex=True)
    for col, (result, name) in enumerate(((doubled, "doubled mass"), (halved, "half mass"))):
        ax_e, ax_u = axes[0, col], axes[1, col]
        _plot_errors(ax_e, result)
        _panel(ax_e, "ab"[col], f"tracking errors, {name}")
        _plot_controls(ax_u, result)
        _panel(ax_u, "cd"[col], f"control signals, {name}")
        for ax in (ax_e, ax_u):
            _time_axis(ax, result, label=ax is ax_u, legend_fail=ax is ax_e)
            _legend(ax, ncol=2, loc="upper right")
        if not result.success:
            ax_e.set_title(f"LOST CONTROL: {result.message}", loc="right", color=FAIL_COLOUR)
    fig.suptitle(title or "parameter variations", fontsize=11)
    return fig


def lyapunov_figure(result: SimResult, *, title: str | None = None) -> Figure:
    """V (as printed in the proof of Theorem 1) and V_weighted along a run, with the saturated
    samples shaded: (a) both functions (log scale when they span more than two decades),
    (b) the two parts of V_weighted (sliding variables, parameter errors), (c) the size of the
    per-sample change of V_weighted, increases and decreases marked apart."""
    s = result.signals | result.lyapunov()
    fig = new_figure(11.0, 8.5)
    axes = fig.subplots(3, 1, sharex=True)
    ax_v, ax_parts, ax_dv = axes
    if "V" not in s or "V_weighted" not in s:
        ax_v.text(0.5, 0.5, "this controller records no Lyapunov function", ha="center")
        return fig
    t, v, vw = result.t, s["V"], s["V_weighted"]
    ax_v.plot(t, v, color="C0", lw=1.2, label=r"$V$ (as printed, $\frac{1}{2}\sum s^2 + \dots$)")
    ax_v.plot(t, vw, color="C3", lw=1.2, label=r"$V_w$ (inertia-weighted $s^2$)")
    both = np.concatenate([v, vw])
    both = both[np.isfinite(both) & (both > 0)]
    if both.size and both.max() > 100.0 * both.min():
        ax_v.set_yscale("log")
    ax_v.set_ylabel("V [-]")
    _panel(ax_v, "a", "Lyapunov functions")

    s_part = 0.5 * sum(s[k] ** 2 for k in ("s_eps", "s_psi", "s_theta"))
    estimate = v - s_part
    weighted_s = vw - estimate

    def positive(x):
        return np.where(x > 0, x, np.nan)

    ax_parts.semilogy(t, positive(weighted_s), color="C1", lw=1.0, label="sliding part of $V_w$")
    label = r"parameter part $\frac{1}{2}\sum \tilde P^T\Gamma^{-1}\tilde P$"
    ax_parts.semilogy(t, positive(estimate), color="C2", lw=1.2, label=label)
    ax_parts.set_ylabel("part of V [-]")
    _panel(ax_parts, "b", r"parts of $V_w$")

    if t.size > 1:
        dv = np.diff(vw)
        up, down = dv > 0, dv < 0
        ax_dv.semilogy(t[:-1][down], -dv[down], ".", ms=2, color="0.55", label="decrease")
        ax_dv.semilogy(t[:-1][up], dv[up], ".", ms=3, color="C3", label="increase")
    ax_dv.set_ylabel(r"$|V_w(t_{k+1}) - V_w(t_k)|$ [-]")
    _panel(ax_dv, "c", r"change of $V_w$ per sample")

    for i, ax in enumerate(axes):
        _shade_saturation(ax, result)
        _time_axis(ax, result, label=i == 2)
        _legend(ax, loc="upper right", ncol=3)
    fig.suptitle(_title(result, title or "Lyapunov function of Theorem 1"), fontsize=11)
    return fig


__all__ = [
    "estimates_figure",
    "lyapunov_figure",
    "mass_figure",
    "reference_figure",
    "response_figure",
    "save_png",
]


def _robust_limit(values: list[np.ndarray]) -> float:
    """A symmetric y-limit that shows the bulk of ``values`` (the 99.5th percentile of |v|
    over them, with a margin): one diverging sample does not flatten the rest."""
    data = np.concatenate([np.abs(v[np.isfinite(v)]) for v in values if v.size])
    return 1.15 * float(np.quantile(data, 0.995)) if data.size and data.max() > 0 else 1.0


def _zoom_inset(ax, result: SimResult, series, window: float = 1.0) -> None:
    """An inset of the last ``window`` seconds before a loss of control, on its own
    y-scale, in the empty part of the panel (after t_fail, else before); the window is
    shaded on ``ax`` (inside its limits, so nothing is drawn over the titles)."""
    t = result.t
    if result.success or result.t_fail is None or t.size < 2:
        return
    a = max(float(t[0]), result.t_fail - window)
    mask = t >= a
    after = result.t_fail / max(_duration(result), 1e-9) < 0.45
    inset = ax.inset_axes([0.52, 0.1, 0.45, 0.8] if after else [0.05, 0.1, 0.4, 0.8])
    lo, hi = np.inf, -np.inf
    for values, style in series:
        inset.plot(t[mask], values[mask], lw=0.9, **style)
        finite = values[mask][np.isfinite(values[mask])]
        if finite.size:
            lo, hi = min(lo, finite.min()), max(hi, finite.max())
    pad = 0.08 * (hi - lo) if np.isfinite(hi - lo) and hi > lo else 0.1
    inset.set_xlim(a, result.t_fail)
    inset.set_ylim(lo - pad, hi + pad)
    inset.axvline(result.t_fail, color=FAIL_COLOUR, lw=1.0)
    inset.tick_params(labelsize=6)
    inset.set_title(f"zoom: the last {result.t_fail - a:.2g} s", fontsize=7, pad=2)
    for side in inset.spines.values():
        side.set_edgecolor(FAIL_COLOUR)
    ax.axvspan(a, result.t_fail, color=FAIL_COLOUR, alpha=0.15, lw=0)


def comparison_figure(results: dict[str, SimResult], *, title: str | None = None) -> Figure:
    """Fig. 9 for several controllers: one column per controller, the tracking errors (top
    row) and the control signals v1, v2, u2 (bottom row), each row on one shared y-scale
    (set by the runs that kept control, so a diverging run does not flatten the others).
    A run that lost control has its t_fail marked, the reason in its column title, and a
    zoom inset on the last second before it, on its own scale."""
    names = list(results)
    n = len(names)
    fig = new_figure(2.9 * n + 1.0, 6.2)
    axes = fig.subplots(2, n, sharex=True, sharey="row", squeeze=False)
    kept = [r for r in results.values() if r.success] or list(results.values())
    e_lim = _robust_limit([r.errors.ravel() for r in kept])
    controls = {name: (r.signals.get("v1"), r.signals.get("v2"), r.u[:, 1])
                for name, r in results.items()}  # fmt: skip
    kept_names = [n for n in names if any(results[n] is r for r in kept)]
    c_lim = _robust_limit([np.ravel(v) for name in kept_names
                           for v in controls[name] if v is not None])  # fmt: skip
    limits = [v for v in map(_limit, results.values()) if v is not None]
    if limits:
        c_lim = max(c_lim, 1.1 * max(limits))
    e_labels = (r"$e_\epsilon$", r"$e_\psi$", r"$e_\theta$")
    u_labels = (r"$v_1$", r"$v_2$", r"$u_2$")
    for col, name in enumerate(names):
        result = results[name]
        ax_e, ax_u = axes[0, col], axes[1, col]
        _plot_errors(ax_e, result)
        _plot_controls(ax_u, result)
        ax_u.set_ylim(-c_lim, c_lim)
        ax_e.set_ylim(-e_lim, e_lim)
        if col:
            ax_e.set_ylabel("")
            ax_u.set_ylabel("")
        head = name if result.success else f"{name}\nLOST CONTROL at {result.t_fail:.2f} s"
        ax_e.set_title(head, fontsize=10, color="k" if result.success else FAIL_COLOUR)
        for ax in (ax_e, ax_u):
            _time_axis(ax, result, label=ax is ax_u, legend_fail=False)
        errors = [(result.errors[:, i], {"color": AXIS_COLOURS[a], "label": e_labels[i]})
                  for i, a in enumerate(("eps", "psi", "theta"))]  # fmt: skip
        _zoom_inset(ax_e, result, errors)
        series = [(v, {"color": CONTROL_COLOURS[k], "label": lab})
                  for v, k, lab in zip(controls[name], CONTROL_COLOURS, u_labels, strict=True)
                  if v is not None]  # fmt: skip
        _zoom_inset(ax_u, result, series)
    _legend(axes[0, -1], ncol=3, loc="upper right")
    _legend(axes[1, -1], ncol=2, loc="upper right")
    fig.suptitle(f"controller comparison: {title}" if title else "controller comparison",
                 fontsize=11)  # fmt: skip
    return fig

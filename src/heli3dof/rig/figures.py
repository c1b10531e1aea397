"""Figures of rig runs (pure consumers, Agg canvas): the loop's timing, and a rig run over
its simulation."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..plots import AXIS_COLOURS, new_figure
from .realtime import COMPUTE, READ, WAKE, WRITE


def timing_figure(record, title: str = "") -> Figure:
    """(a) the period between wake-ups, (b) the compute time and the write's lateness after
    the deadline, as histograms [ms]; the period and its deadline-miss line marked."""
    a = record.array()
    period = record.period
    fig = new_figure(9.0, 3.4)
    ax1, ax2 = fig.subplots(1, 2)
    wakes = a[:, WAKE] + record.samples() * period  # on the clock (relative to t0)
    intervals = np.diff(wakes) * 1e3
    ax1.hist(intervals, bins=60, color="C0")
    ax1.axvline(period * 1e3, color="k", ls=":", lw=1, label=f"period {period * 1e3:.3g} ms")
    ax1.set(xlabel="wake-to-wake interval [ms]", ylabel="ticks", yscale="log",
            title="(a) loop period")  # fmt: skip
    ax1.legend(fontsize=8)
    compute = (a[:, COMPUTE] - a[:, READ]) * 1e3
    late = a[:, WRITE] * 1e3
    ax2.hist(compute, bins=60, color="C2", alpha=0.8, label="compute (read → command)")
    ax2.hist(late, bins=60, color="C1", alpha=0.6, label="write after deadline")
    ax2.axvline(period * 1e3, color="crimson", ls=":", lw=1, label="miss (one period)")
    ax2.set(xlabel="time [ms]", ylabel="ticks", yscale="log", title="(b) compute and write")
    ax2.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def replay_figure(rig, sim, nrmse: dict, title: str = "") -> Figure:
    """Rig (solid) and simulation (dashed) of the same scenario and controller: ε, ψ, θ with
    their references, and u1, u2; each axis's NRMSE in its panel."""
    fig = new_figure(9.0, 8.0)
    axes = fig.subplots(4, 1, sharex=True)
    labels = {"eps": r"roll $\epsilon$ [rad]", "psi": r"yaw $\psi$ [rad]",
              "theta": r"pitch $\theta$ [rad]"}  # fmt: skip
    for i, (axis, label) in enumerate(labels.items()):
        ax = axes[i]
        c = AXIS_COLOURS[axis]
        ax.plot(rig.t, rig.x[:, i], color=c, lw=1.2, label="rig")
        ax.plot(sim.t, sim.x[:, i], color=c, lw=1.0, ls="--", label="simulation")
        if i < 2:
            ax.plot(sim.t, sim.ref[:, i], color="k", lw=0.8, ls=":", label="reference")
        ax.set_ylabel(label)
        ax.text(0.99, 0.05, f"NRMSE {nrmse[axis]:.3g}", transform=ax.transAxes, ha="right",
                fontsize=8)  # fmt: skip
        ax.legend(fontsize=7, loc="upper right", ncol=3)
    ax = axes[3]
    for j, name in enumerate(("u1", "u2")):
        ax.plot(rig.t, rig.u[:, j], color=f"C{3 + j}", lw=1.0, label=f"{name} rig")
        ax.plot(sim.t, sim.u[:, j], color=f"C{3 + j}", lw=0.8, ls="--", label=f"{name} sim")
    ax.set(ylabel="inputs [N]", xlabel="t [s]")
    ax.legend(fontsize=7, loc="upper right", ncol=4)
    if title:
        fig.suptitle(title)
    return fig

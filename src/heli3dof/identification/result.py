"""``Identification``: what ``heli3dof identify`` found, as data (parameters with their 95 %
intervals, correlations, fits, whiteness), a plant (``plant``, ``extensions``), a plant file
(``to_toml``), a table and figures.

The plant file holds a ``[plant]`` and ``[extensions]`` table (a scenario's plant, and the
prior of adaptive-lab: ``--set controller.prior=DIR/plant.toml``) and the measurement delay
as ``[sensors] delay``. Only ratios are identified (``fit``'s docstring), so the file fixes
the lengths L_a, L_w, L_h (``lengths``: the rig's, measured with a ruler; the Quanser lab
manual's by default) and derives the rest: J_ε = P_eps_J L_a, J_ψ = P_psi L_a,
J_θ = P_theta L_h, G = P_eps_G L_a split into M_h, M_w by the point-mass arm (J_ε = M_h L_a²
+ M_w L_w², with g = 9.81 m/s²), friction b = (b/L) L. Any choice of lengths moves the same.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypedDict

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write, jsonable
from ..model.extensions import PlantExtensions
from ..model.params import HeliParams, quanser_params
from .fit import AXES, UNITS, FitOutcome

_QUANSER = quanser_params()
#: Default lengths of the plant file [m]: the Quanser lab manual's L_a, L_w, L_h.
DEFAULT_LENGTHS = (_QUANSER.L_a, _QUANSER.L_w, _QUANSER.L_h)
#: A parameter whose 95 % interval is wider than this fraction of its estimate, or two
#: whose correlation exceeds CORRELATED, is not pinned by the data (a warning).
WIDE, CORRELATED = 0.5, 0.95
G = 9.81


class Estimate(TypedDict):
    """One parameter of ``Identification.parameters``: the estimate, its standard error and
    95 % interval (low, high), in ``unit``."""

    estimate: float
    stderr: float
    low: float
    high: float
    unit: str


def plant_of(lumped, lengths=DEFAULT_LENGTHS) -> HeliParams:
    """The plant with the lumped parameters [P_eps_J, P_eps_G, P_psi, P_theta] and
    ``lengths`` (L_a, L_w, L_h) [m] (module docstring)."""
    p_eps_j, p_eps_g, p_psi, p_theta = (float(v) for v in lumped)
    la, lw, lh = lengths
    j_eps, gravity = p_eps_j * la, p_eps_g * la
    m_w = (j_eps - gravity * la / G) / (lw * (la + lw))
    m_h = (gravity / G + m_w * lw) / la
    if not (m_h > 0 and m_w > 0):  # no point-mass arm fits: keep J_ε, make G from the masses
        m_h = 0.5 * j_eps / la**2
        m_w = (m_h * la - gravity / G) / lw
    if not m_w > 0:
        m_w, m_h = 0.5 * j_eps / lw**2, (gravity / G + 0.5 * j_eps / lw) / la
    return HeliParams(M_h=m_h, M_w=m_w, L_a=la, L_w=lw, L_h=lh, g=G, J_eps=j_eps,
                      J_psi=p_psi * la, J_theta=p_theta * lh)  # fmt: skip


def _lengths(value) -> tuple[float, float, float]:
    try:
        la, lw, lh = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"lengths must be (L_a, L_w, L_h) in m, got {value!r}") from None
    if not all(math.isfinite(v) and v > 0 for v in (la, lw, lh)):
        raise ConfigError(f"lengths must be positive and finite, got {value!r}")
    return la, lw, lh


@dataclass(frozen=True)
class Identification:
    """The result of ``heli3dof.identify``: ``outcome`` (``fit.FitOutcome``), the plant
    file's ``lengths`` (L_a, L_w, L_h) [m] and the warnings the fit gave."""

    outcome: FitOutcome
    lengths: tuple[float, float, float] = DEFAULT_LENGTHS
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self):
        object.__setattr__(self, "lengths", _lengths(self.lengths))

    # ------------------------------------------------------------ numbers

    @property
    def names(self) -> tuple[str, ...]:
        return self.outcome.names

    @property
    def model(self) -> str:
        return self.outcome.options.model

    @property
    def delay(self) -> int:
        """The measurement delay [samples]."""
        return self.outcome.delay

    @property
    def stderr(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.outcome.covariance), 0.0, None))

    @property
    def parameters(self) -> dict[str, Estimate]:
        """Per parameter: estimate, stderr, low and high of the 95 % interval, unit."""
        out: dict[str, Estimate] = {}
        for name, est, se in zip(self.names, self.outcome.estimate, self.stderr, strict=True):
            out[name] = {"estimate": float(est), "stderr": float(se),
                         "low": float(est - 1.96 * se), "high": float(est + 1.96 * se),
                         "unit": UNITS[name]}  # fmt: skip
        return out

    @property
    def correlation(self) -> np.ndarray:
        cov = self.outcome.covariance
        d = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
        return cov / np.outer(d, d)

    def unpinned(self) -> list[str]:
        """Sentences naming what the data do not pin (wide intervals, high correlations)."""
        out = []
        for name, p in self.parameters.items():
            width = p["high"] - p["low"]
            if not math.isfinite(width) or width > WIDE * abs(p["estimate"]):
                out.append(f"{name} is not pinned by the data: 95 % interval "
                           f"[{p['low']:.4g}, {p['high']:.4g}] {p['unit']}")  # fmt: skip
        corr = self.correlation
        for i in range(len(self.names)):
            for j in range(i + 1, len(self.names)):
                if abs(corr[i, j]) > CORRELATED:
                    out.append(f"{self.names[i]} and {self.names[j]} are correlated "
                               f"({corr[i, j]:+.3f}): the data do not separate them")  # fmt: skip
        return out

    @property
    def plant(self) -> HeliParams:
        """The identified plant (``lengths`` fixed; module docstring)."""
        return plant_of(self.outcome.estimate[:4], self.lengths)

    @property
    def extensions(self) -> PlantExtensions:
        """The identified friction, rotor lag and gyroscopic terms (ideal model: none)."""
        if self.model != "lab":
            return PlantExtensions()
        la, _, lh = self.lengths
        e = self.outcome.estimate
        lever = np.array([la, la, lh])
        return PlantExtensions(viscous=tuple((e[4:7] * lever).tolist()),
                               coulomb=tuple((e[7:10] * lever).tolist()),
                               rotor_lag=float(e[10]), gyroscopic=True)  # fmt: skip

    # ------------------------------------------------------------ views

    def as_dict(self) -> dict:
        """JSON-ready: the identification.json document."""
        o = self.outcome
        return {
            "model": self.model,
            "records": o.records,
            "fs": 1.0 / o.dt,
            "delay_samples": o.delay,
            "holdout": o.options.holdout,
            "clip_seconds": o.options.clip,
            "samples": o.samples,
            "parameters": self.parameters,
            "correlation": {"names": list(self.names), "matrix": self.correlation.tolist()},
            "offsets": {
                name: {
                    "eps": {"estimate": float(off[0]), "stderr": float(se[0])},
                    "theta": {"estimate": float(off[1]), "stderr": float(se[1])},
                }
                for name, off, se in zip(o.records, o.offsets, o.offset_stderr, strict=True)
            },  # fmt: skip
            "fit_train": o.fit_train,
            "fit_holdout": o.fit_holdout,
            "residual_std": dict(zip(AXES, o.sigma.tolist(), strict=True)),
            "whiteness": o.whiteness,
            "delay_screening": o.screening,
            "lengths": dict(zip(("L_a", "L_w", "L_h"), self.lengths, strict=True)),
            "warnings": list(self.warnings),
            "seconds": o.seconds,
            "evaluations": o.evaluations,
        }

    def table(self) -> str:
        """The parameters as a Markdown table (estimate, stderr, 95 % interval, unit)."""
        lines = ["| parameter | estimate | stderr | 95 % interval | unit |",
                 "|---|---:|---:|---|---|"]  # fmt: skip
        for name, p in self.parameters.items():
            lines.append(f"| {name} | {p['estimate']:.6g} | {p['stderr']:.2g} | "
                         f"[{p['low']:.6g}, {p['high']:.6g}] | {p['unit']} |")  # fmt: skip
        fits = self.outcome.fit_holdout or self.outcome.fit_train
        which = "held-out" if self.outcome.fit_holdout else "training"
        lines.append("")
        lines.append(f"delay {self.delay} sample(s); {which} fit: "
                     + ", ".join(f"{a} {fits[a]:.1f} %" for a in AXES))  # fmt: skip
        return "\n".join(lines) + "\n"

    def to_toml(self) -> str:
        """The plant file (module docstring)."""
        plant, ext = self.plant, self.extensions
        o = self.outcome
        head = [
            f"# Identified by heli3dof identify ({self.model} model) from "
            f"{', '.join(o.records)}; delay {o.delay} sample(s) at {1.0 / o.dt:g} Hz.",
            "# Only ratios are identified (P_eps_J = J_eps/L_a, P_eps_G = G/L_a, P_psi = "
            "J_psi/L_a, P_theta = J_theta/L_h,",
            "# friction per lever arm): the lengths are fixed at L_a, L_w, L_h = "
            + ", ".join(f"{v:g}" for v in self.lengths)
            + " m and the masses follow from them.",
            "# A scenario's plant, or adaptive-lab's prior: --set controller.prior=<this file>",
        ]
        body = ["", "[plant]"]
        for key in ("M_h", "M_w", "L_a", "L_w", "L_h", "g", "J_eps", "J_psi", "J_theta"):
            body.append(f"{key} = {float(getattr(plant, key))!r}")
        if self.model == "lab":
            body += ["", "[extensions]",
                     f"viscous = [{', '.join(repr(float(v)) for v in ext.viscous)}]",
                     f"coulomb = [{', '.join(repr(float(v)) for v in ext.coulomb)}]",
                     f"rotor_lag = {float(ext.rotor_lag)!r}", "gyroscopic = true"]  # fmt: skip
        body += ["", "[sensors]", f"delay = {int(o.delay)}"]
        return "\n".join(head + body) + "\n"

    def plot(self, path=None):
        """Measured vs simulated angles on the held-out data (training data if none) and the
        residuals; written as PNG to ``path`` if given. Returns the Figure."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        o = self.outcome
        held = o.holdout is not None  # fit sets holdout_pred and fit_holdout with it
        if o.holdout is not None and o.holdout_pred is not None and o.fit_holdout is not None:
            data, pred, fits = o.holdout, o.holdout_pred, o.fit_holdout
        else:
            data, pred, fits = o.train, o.train_pred, o.fit_train
        fig = Figure(figsize=(10, 7.5), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(3, 2, sharex=True)
        labels = {"eps": "ε [rad]", "psi": "ψ [rad]", "theta": "θ [rad]"}
        rows = data.clip_rows()
        for i, a in enumerate(AXES):
            left, right = axes[i]
            for c, r in enumerate(rows):
                t = data.t[r]
                left.plot(
                    t, data.y[r, i], color="0.3", lw=1.0, label="measured" if c == 0 else None
                )
                left.plot(t, pred[r, i], color="C1", lw=1.0, ls="--",
                          label="simulated" if c == 0 else None)  # fmt: skip
                right.plot(t, 1e3 * (data.y[r, i] - pred[r, i]), color="C0", lw=0.6)
            left.set_ylabel(labels[a])
            left.set_title(f"{a}: fit {fits[a]:.1f} %", fontsize=9, loc="left")
            right.set_ylabel(f"residual {a} [mrad]")
        axes[0, 0].legend(fontsize=8, loc="upper right")
        axes[-1, 0].set_xlabel("t [s]")
        axes[-1, 1].set_xlabel("t [s]")
        which = "held-out data (parameters fixed, each clip's initial state fitted)"
        fig.suptitle(f"heli3dof identify ({self.model} model): "
                     f"{which if held else 'training data'}", fontsize=10)  # fmt: skip
        if path is not None:
            with atomic_write(path, binary=True) as fh:
                fig.savefig(fh, format="png", dpi=110)
        return fig

    def write(self, out) -> list[Path]:
        """plant.toml, identification.json and identify.png in the folder ``out``."""
        out = Path(out)
        files = [out / "plant.toml", out / "identification.json", out / "identify.png"]
        with atomic_write(files[0]) as fh:
            fh.write(self.to_toml())
        with atomic_write(files[1]) as fh:
            json.dump(jsonable(self.as_dict()), fh, indent=2)
        self.plot(files[2])
        return files

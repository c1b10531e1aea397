"""The robust variant of the paper's controller (``controllers.ROBUST``, registry name
"adaptive-robust") on every paper preset and on the excitation preset, its ablation (each
remedy set back alone), a probe of its σ_e on mass-x2 and the Monte Carlo robustness batch:
the numbers its five targets (T1–T5, ours) are judged on."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.events import convergence_time, jump_recoveries, relative_errors
from ..analysis.report_numbers import TOL, max_or_nan, measure
from ..model.disturbances import ANGLE_AXES
from ..model.params import REGRESSOR_NAMES
from ..sim.result import SimResult
from .montecarlo import MC_CONTROLLERS, MC_RUNS, MC_SEED, monte_carlo_rows
from .paper import Run

#: Registry name of the robust variant.
ROBUST_CONTROLLER = "adaptive-robust"
#: Name of the study (its experiment in the claims table).
ROBUST = "robust"
#: The 120 s persistently exciting preset of the parameter-convergence target.
EXCITATION = "excitation"
#: T4: these presets' σ_e no worse than the paper preset's nominal σ_e.
SIGMA_PRESETS = ("mass-x2", "mass-half", "sine")
#: T5: every estimate within this relative error of its true value, from some time on.
EXCITATION_TOL = 0.10
#: Variants of the robust variant run on mass-x2 to show where its σ_e comes from:
#: (label, changed options; None for the robust variant itself).
MASS_PROBE = (
    ("robust variant", None),
    ("no feedforward jerk limit", {"feedforward_rate_limit": math.inf}),
    ("paper Γ_ψ = 0.008", {"gamma_psi": 8e-3}),
    ("faster Γ_ψ = 1", {"gamma_psi": 1.0}),
)
#: Window after each ψ* step in which the swing of θ* is measured [s].
THETA_SWING_WINDOW = 0.15


def excitation_numbers(result: SimResult, prefix: str) -> dict:
    """Convergence time of all estimates to EXCITATION_TOL and their final relative errors."""
    rel = relative_errors(result)
    m = {f"{prefix}_success": bool(result.success), f"{prefix}_message": result.message}
    m[f"{prefix}_conv_time"] = (
        convergence_time(result.t, list(rel.values()), EXCITATION_TOL)
        if rel and result.success else math.inf
    )  # fmt: skip
    for name, values in rel.items():
        m[f"{prefix}_final_rel_{name}"] = float(values[-1]) if values.size else math.nan
    return m


def robust_numbers(
    robust: dict[str, Run],
    excitation: SimResult | None,
    paper_excitation: SimResult | None,
    paper_sigma_e: float,
) -> dict:
    """Every number the robust targets use: ``robust`` the robust variant's runs by preset
    name, ``excitation`` / ``paper_excitation`` its and the paper preset's excitation runs
    (None: not run), ``paper_sigma_e`` the paper preset's nominal σ_e (the T4 bound). Every
    key is present; a number whose run is missing is NaN (``ic_duration``: inf)."""
    m: dict = {"experiment": ROBUST, "presets": list(robust), "paper_sigma_e": paper_sigma_e}
    m["lost"] = {n: r.result.message for n, r in robust.items() if not r.result.success}
    if excitation is not None and not excitation.success:
        m["lost"][EXCITATION] = excitation.message
    m["success"] = not m["lost"]
    dist = robust.get("disturbances")
    m["jump_recoveries"] = jump_recoveries(dist.scenario, dist.result, TOL) if dist else []
    m["jump_recovery_worst"] = max_or_nan([r for *_, r in m["jump_recoveries"]])
    ic = robust.get("initial-conditions")
    m["ic_settle"], m["ic_duration"] = math.nan, math.inf
    if ic is not None:
        e = ic.result.errors
        m["ic_settle"] = (
            convergence_time(ic.result.t, (np.abs(e) / TOL).T, 1.0)
            if ic.result.success else math.inf
        )  # fmt: skip
        m["ic_duration"] = float(ic.scenario.duration)
    for name in SIGMA_PRESETS:
        run = robust.get(name)
        m[f"sigma_e_{name}"] = (
            math.nan if run is None else run.measured["sigma_e"] if run.result.success
            else math.inf
        )  # fmt: skip
    m["excitation_run"] = excitation is not None
    m["paper_excitation_run"] = paper_excitation is not None
    if excitation is not None:
        m.update(excitation_numbers(excitation, "robust"))
    if paper_excitation is not None:
        m.update(excitation_numbers(paper_excitation, "paper"))
    return m


def robust_assumptions(result: SimResult, controller) -> dict:
    """Where the robust variant breaks Theorem 1's assumptions: fractions of the samples
    that are saturated, have P̂ on a projection bound, or |θ*| at the pitch limit."""
    s, n = result.signals, result.t.size
    if not n:
        return {}
    lo, hi = np.asarray(controller.p_min, float), np.asarray(controller.p_max, float)
    on_bound = np.zeros(n, bool)
    for i, k in enumerate(REGRESSOR_NAMES):
        on_bound |= (s[k] <= lo[i]) | (s[k] >= hi[i])
    limit = float(controller.pitch_limit)
    at_limit = np.abs(s["theta_star"]) >= limit * (1 - 1e-12) if math.isfinite(limit) else (
        np.zeros(n, bool))  # fmt: skip
    sat = s.get("saturated", np.zeros(n)) > 0.5
    return {
        "saturated": float(np.mean(sat)),
        "projection": float(np.mean(on_bound)),
        "pitch_limit": float(np.mean(at_limit)),
        "any": float(np.mean(sat | on_bound | at_limit)),
    }


def theta_swings(result: SimResult, times, window: float = THETA_SWING_WINDOW) -> list[float]:
    """Range of θ* over [t, t + window] after each time (the ψ* steps)."""
    t, ts = result.t, result.signals.get("theta_star", np.zeros(result.t.size))
    out = []
    for t0 in times:
        inside = (t >= t0 - 1e-9) & (t <= t0 + window + 1e-9)
        out.append(float(np.ptp(ts[inside])) if inside.any() else math.nan)
    return out


@dataclass(frozen=True)
class Ablation:
    """One remedy of the robust variant set back to the paper's value: ``label`` names the
    remedy removed, ``change`` says what was set (``{field}`` stands for the value of that
    field in ``overrides``, the arguments of ``dataclasses.replace``), ``measured`` holds
    the ``robust_numbers`` of the variant."""

    label: str
    change: str
    overrides: dict
    measured: dict


def ablations() -> list[tuple[str, str, dict]]:
    """(label, change, overrides) of each remedy of the robust variant set back to the
    paper's value alone (see ``Ablation``)."""
    from ..controllers import make_controller

    paper = make_controller("adaptive")
    inf4 = (math.inf,) * 4
    return [
        ("thrust floor off", "min_v1 = −∞", {"min_v1": -math.inf}),
        ("adaptation not paused", "pause_when_saturated = False",
         {"pause_when_saturated": False}),
        ("no projection", "p_min = −∞, p_max = +∞",
         {"p_min": tuple(-v for v in inf4), "p_max": inf4}),
        ("no pitch limit", "pitch_limit = ∞", {"pitch_limit": math.inf}),
        ("no feedforward jerk limit", "feedforward_rate_limit = ∞",
         {"feedforward_rate_limit": math.inf}),
        ("paper η and K", "η = {eta}, K = {K}", {"eta": paper.eta, "K": paper.K}),
        ("paper Γ", "Γ = {gamma}", {"gamma": paper.gamma}),
    ]  # fmt: skip


@dataclass(frozen=True)
class RobustStudy:
    """Everything the robust section shows: the robust runs by preset, the excitation runs
    (robust, paper), the target numbers, the ablation, the mass-x2 probe, where the runs
    break Theorem 1's assumptions, and the Monte Carlo summary of ``mc_runs`` draws (None:
    not run)."""

    controller: object
    runs: dict[str, Run]
    excitation: SimResult | None
    paper_excitation: SimResult | None
    measured: dict
    ablation: list[Ablation]
    probe: list[dict]
    assumptions: dict
    monte_carlo: list[dict] | None
    mc_runs: int | None


def _run_with(controller, presets) -> dict[str, Run]:
    from .paper import run_scenario

    return {n: run_scenario(dataclasses.replace(sc, controller=controller))
            for n, sc in presets.items()}  # fmt: skip


def _mass_probe(robust) -> list[dict]:
    """The MASS_PROBE variants on mass-x2: σ_e and its parts, the θ* swings after the ψ*
    steps and P̂_ψ at the second ψ* step."""
    from ..scenario import PAPER_PRESETS

    probe = []
    mass = PAPER_PRESETS["mass-x2"]
    psi_steps = mass.reference.step_times("psi")
    for label, probed in MASS_PROBE:
        change: dict[str, Any] = dict(probed or {})
        if "gamma_psi" in change:
            g = change.pop("gamma_psi")
            change["gamma"] = (*robust.gamma[:2], g, robust.gamma[3])
        c = dataclasses.replace(robust, **change)
        sc = dataclasses.replace(mass, controller=c)
        result = sc.run()
        mm = measure(sc, result)
        i = np.searchsorted(result.t, psi_steps[1] - 1e-9) if len(psi_steps) > 1 else 0
        probe.append({
            "label": label, "gamma_psi": c.gamma[2], "robust": not change,
            "success": result.success,
            "sigma_e": mm["sigma_e"], **{f"sigma_e_{a}": mm[f"sigma_e_{a}"] for a in ANGLE_AXES},
            "swings": theta_swings(result, psi_steps),
            "P_psi_at_step": float(result.signals["P_psi"][min(i, result.t.size - 1)]),
            "P_psi_true": float(result.info.true_params[2]),
            "step_time": psi_steps[1] if len(psi_steps) > 1 else math.nan,
        })  # fmt: skip
    return probe


def run_robust(
    paper_sigma_e: float, *, mc_runs: int | None = MC_RUNS, progress=None
) -> RobustStudy:
    """The robust variant on every paper preset and the excitation preset, the paper
    preset on the excitation preset, the ablation, the mass-x2 probe and the Monte Carlo
    summary of ``mc_runs`` draws (None: not run). ``paper_sigma_e``: the paper preset's
    nominal σ_e, the bound of T4."""
    from ..controllers import make_controller
    from ..scenario import PAPER_PRESETS, PRESETS

    say = progress or (lambda msg: None)
    start = time.perf_counter()
    robust = make_controller(ROBUST_CONTROLLER)
    runs = _run_with(robust, PAPER_PRESETS)
    exc = dataclasses.replace(PRESETS[EXCITATION], controller=robust).run()
    paper_exc = PRESETS[EXCITATION].run()
    m = robust_numbers(runs, exc, paper_exc, paper_sigma_e)
    ablation = []
    for label, change, overrides in ablations():
        controller = dataclasses.replace(robust, **overrides)
        a_runs = _run_with(controller, PAPER_PRESETS)
        a_exc = dataclasses.replace(PRESETS[EXCITATION], controller=controller).run()
        measured = robust_numbers(a_runs, a_exc, None, paper_sigma_e)
        ablation.append(Ablation(label, change, overrides, measured))
    probe = _mass_probe(robust)
    assumptions = {n: robust_assumptions(runs[n].result, robust)
                   for n in ("nominal", "disturbances") if n in runs}  # fmt: skip
    say(f"{ROBUST}: {ROBUST_CONTROLLER} on {len(runs)} presets + {EXCITATION}, ablation of "
        f"{len(ablation)} remedies ({time.perf_counter() - start:.2f} s)")  # fmt: skip
    rows = None
    if mc_runs is not None:
        start = time.perf_counter()
        rows = monte_carlo_rows(mc_runs, MC_SEED)
        say(f"monte carlo: {len(MC_CONTROLLERS)} controllers × {mc_runs} runs, seed {MC_SEED} "
            f"({time.perf_counter() - start:.2f} s)")  # fmt: skip
    return RobustStudy(robust, runs, exc, paper_exc, m, ablation, probe, assumptions, rows,
                       mc_runs)  # fmt: skip

"""The comparative study the paper's conclusion envisions: every controller on the paper's six
experiments, on the two lab plants and on a Monte Carlo of ±50 % plants, ranked with
bootstrap 95 % intervals.

Families of units: ``paper`` (the six presets of Sec. 4.2), ``lab`` (``realistic`` and
``quanser-nominal``) and ``monte-carlo`` (the draws of ``montecarlo.spec`` on ``nominal``:
every mass, length and inertia within ±50 %, initial angles within ±0.25 rad; draw i is the
same plant for every controller). The plain-Python controllers (no compiled kernel) get the
first ``slow_draws`` draws only, the others ``draws``.

The ranking metric is σ_e of roll and yaw, σ_e(ε+ψ) [rad² s]: NMPC and LQR command no θ*
(their recorded θ* is θ, e_θ ≡ 0), so the full σ_e would favour them. Per family and
controller: the kept fraction and the median of σ_e(ε+ψ) over the units with a lost run
counted as +∞ (its σ_e is partial: the run stopped); controllers are ranked by kept fraction,
then by that median, so a lost run never ranks ahead of a kept one. Each carries a percentile
bootstrap 95 % interval (``scipy.stats.bootstrap``, resampling the units), and each pair of
neighbours in the ranking the paired bootstrap interval of the win rate (the fraction of
shared units where the upper one is better, a tie counting ½): a difference is *real* when
that interval excludes ½. With fewer than MIN_UNITS units no interval is given.

Configurations: each controller with its registry defaults unless ``tuned`` gives one
(a mapping name → controller or gains, or ``load_tuned(DIR)``: DIR/<name>/best.toml or
DIR/<name>.toml); the study records which. Bad input does not stop it: an unknown name, a
configuration that does not build, or a run that raises becomes rows that say why.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from ..analysis.rows import result_row
from ..controllers import make_controller
from ..controllers.own import runs_compiled
from ..errors import ConfigError
from ..scenario import PAPER_PRESETS, PRESETS
from ..sweep.chunk import run_chunk
from ..validate import integer
from . import montecarlo

if TYPE_CHECKING:
    from ..controllers.base import Controller

#: The study's controllers: the three advanced schemes, then the paper's and ours.
STUDY_CONTROLLERS = (
    "backstepping", "nmpc", "rbf-adaptive", "adaptive", "adaptive-robust", "adaptive-lab",
    "pid", "smc-boundary", "lqr",
)  # fmt: skip
#: The schemes of the paper's future work (issue 23).
ADVANCED = ("backstepping", "nmpc", "rbf-adaptive")
LAB_PRESETS = ("realistic", "quanser-nominal")
FAMILIES = ("paper", "lab", "monte-carlo")
FAMILY_TITLES = {
    "paper": "the paper's six experiments",
    "lab": "the lab plants (realistic, quanser-nominal)",
    "monte-carlo": "Monte Carlo, ±50 % plants on nominal",
}
DRAWS = 500
SLOW_DRAWS = 20
#: Fewer units than this: no bootstrap interval (it would say nothing).
MIN_UNITS = 3
BOOTSTRAP_RESAMPLES = 2000
COLUMNS = (
    "family", "unit", "controller", "success", "message", "t_fail", "sigma_e",
    "sigma_e_eps_psi", "sigma_c", "step_time", "error",
)  # fmt: skip


@dataclass(frozen=True)
class Entry:
    """One controller of the study: its name, the configuration run (None: it did not build,
    ``error`` says why), where the configuration came from ("defaults" or "tuned: …"),
    whether it runs in the Python loop and the Monte Carlo draws it got."""

    name: str
    controller: Controller | None
    source: str
    python: bool = False
    draws: int = 0
    error: str = ""


@dataclass(frozen=True)
class Ranking:
    """One controller's place in a family: rank (1 best), units, kept count, the median
    σ_e(ε+ψ) with lost = ∞ and its 95 % interval, the median σ_c over kept units, and the
    win rate against the next one down with its interval and whether it is real."""

    family: str
    controller: str
    rank: int
    units: int
    kept: int
    kept_ci: tuple[float, float]
    median: float
    median_ci: tuple[float, float]
    sigma_c: float
    win_next: float = math.nan
    win_next_ci: tuple[float, float] = (math.nan, math.nan)
    real_next: bool | None = None


@dataclass(frozen=True)
class Study:
    """The study's entries, rows (``COLUMNS``), rankings per family, the options it ran
    with and the time it took [s]."""

    entries: list[Entry]
    rows: list[dict]
    rankings: dict[str, list[Ranking]]
    options: dict = field(default_factory=dict)
    elapsed: float = 0.0

    def entry(self, name: str) -> Entry | None:
        return next((e for e in self.entries if e.name == name), None)

    def row(self, family: str, unit: str, controller: str) -> dict | None:
        return next((r for r in self.rows if (r["family"], r["unit"], r["controller"])
                     == (family, unit, controller)), None)  # fmt: skip

    def step_time(self, controller: str) -> float:
        """Median wall time per sample of the controller's single runs [s] (NaN: none)."""
        times = [r["step_time"] for r in self.rows
                 if r["controller"] == controller and math.isfinite(r["step_time"])]  # fmt: skip
        return float(np.median(times)) if times else math.nan


# ----------------------------------------------------------------------------- configurations


def load_tuned(folder) -> dict[str, dict]:
    """Gains per controller from ``folder``'s TOML files: */best.toml (what ``heli3dof tune``
    writes: a scenario file whose ``[controller]`` table holds the tuned configuration and its
    ``name``) and *.toml (a table of gains, at the top level or under ``[controller]``). The
    controller is the table's ``name``, else the file's folder (best.toml) or stem."""
    from ..scenario import read_toml

    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"--tuned {str(folder)!r} is not a folder")
    out: dict[str, dict] = {}
    for path in sorted([*folder.glob("*/best.toml"), *folder.glob("*.toml")]):
        data = read_toml(path, "tuned configuration")
        table = data["controller"] if isinstance(data.get("controller"), dict) else data
        fallback = path.parent.name if path.name == "best.toml" else path.stem
        name = table.get("class") or table.get("name") or fallback
        gains = {k: v for k, v in table.items() if k not in ("name", "class")}
        if name in out:
            raise ConfigError(f"tuned configurations {out[name]['__source__']!r} and "
                              f"{str(path)!r} are both for {name!r}")  # fmt: skip
        out[name] = gains | {"__source__": str(path)}
    return out


def _entry(name: str, tuned: dict) -> Entry:
    """The study's entry for ``name``: its tuned configuration if given, else its defaults."""
    given = tuned.get(name)
    try:
        if given is None:
            controller, source = make_controller(name), "defaults"
        elif isinstance(given, dict):
            gains = {k: v for k, v in given.items() if k != "__source__"}
            controller = make_controller(name, **gains)
            source = f"tuned: {given.get('__source__', 'given gains')}"
        else:
            controller, source = given, "tuned: given configuration"
    except ConfigError as exc:
        return Entry(name, None, "defaults" if given is None else "tuned", error=str(exc))
    return Entry(name, controller, source, python=not runs_compiled(controller))


# ----------------------------------------------------------------------------- runs


def _failed_row(family: str, unit: str, name: str, why: str) -> dict:
    return {"family": family, "unit": unit, "controller": name, "success": False,
            "message": why, "t_fail": math.nan, "sigma_e": math.nan,
            "sigma_e_eps_psi": math.nan, "sigma_c": math.nan, "step_time": math.nan,
            "error": why}  # fmt: skip


def _built(entry: Entry) -> Controller:
    """The configuration of an entry that built (``run_study`` runs no other)."""
    return cast("Controller", entry.controller)


def _single(family: str, preset: str, entry: Entry) -> dict:
    """The row of ``entry`` on preset ``preset`` (a run that raises: a row saying so)."""
    scenario = dataclasses.replace(PRESETS[preset], controller=_built(entry))
    try:
        start = time.perf_counter()
        result = scenario.run()
        elapsed = time.perf_counter() - start
        m = result_row(result, scenario.events())
    except Exception as exc:  # the study goes on; the row says why
        return _failed_row(family, preset, entry.name, f"failed: {type(exc).__name__}: {exc}")
    return {
        "family": family, "unit": preset, "controller": entry.name,
        "success": bool(m["success"]), "message": m["message"],
        "t_fail": math.nan if m["t_fail"] is None else float(m["t_fail"]),
        "sigma_e": m["sigma_e"], "sigma_e_eps_psi": m["sigma_e_eps_psi"],
        "sigma_c": m["sigma_c"], "step_time": elapsed / max(1, result.t.size), "error": "",
    }  # fmt: skip


def _warm(entry: Entry) -> None:
    """One short run so that the timed runs exclude compiling (or building the NMPC)."""
    scenario = dataclasses.replace(PRESETS["nominal"], controller=_built(entry), duration=0.1)
    with contextlib.suppress(Exception):  # the timed runs report the failure
        scenario.run()


def _monte_carlo(entry: Entry, draws: int, seed: int, parallel: bool) -> list[dict]:
    """The Monte Carlo rows of ``entry``: draws 0 … draws − 1 of ``montecarlo.spec``."""
    base = dataclasses.replace(PAPER_PRESETS[montecarlo.MC_PRESET], controller=_built(entry))
    try:
        spec = montecarlo.spec(base, (entry.name,), runs=draws, seed=seed)
        rows = run_chunk(spec, 0, draws, parallel)
    except Exception as exc:  # the study goes on; the rows say why
        why = f"failed: {type(exc).__name__}: {exc}"
        return [_failed_row("monte-carlo", f"draw {i}", entry.name, why) for i in range(draws)]
    out = []
    for i in range(draws):
        t_fail = float(rows["t_fail"][i])
        out.append({
            "family": "monte-carlo", "unit": f"draw {int(rows['run'][i])}",
            "controller": entry.name, "success": bool(rows["success"][i]),
            "message": str(rows["message"][i]), "t_fail": t_fail,
            "sigma_e": float(rows["sigma_e"][i]),
            "sigma_e_eps_psi": float(rows["sigma_e_eps"][i] + rows["sigma_e_psi"][i]),
            "sigma_c": float(rows["sigma_c"][i]), "step_time": math.nan, "error": "",
        })  # fmt: skip
    return out


def run_study(
    controllers=STUDY_CONTROLLERS,
    *,
    draws: int = DRAWS,
    slow_draws: int = SLOW_DRAWS,
    seed: int = montecarlo.MC_SEED,
    tuned: dict | None = None,
    families=FAMILIES,
    resamples: int = BOOTSTRAP_RESAMPLES,
    parallel: bool = True,
    progress=None,
) -> Study:
    """Run the study (module docstring). ``draws``: Monte Carlo draws of the compiled
    controllers, ``slow_draws`` of the plain-Python ones (0: no Monte Carlo, said in its
    rows); ``seed``: the Monte Carlo's master seed, which also seeds the bootstrap;
    ``tuned``: configurations by name (``load_tuned``); ``families``: which to run;
    ``progress``: gets one-line status messages."""
    start = time.perf_counter()
    draws, slow_draws = integer(draws, "draws"), integer(slow_draws, "slow_draws")
    seed, resamples = integer(seed, "seed"), integer(resamples, "resamples", minimum=100)
    unknown = sorted(set(families) - set(FAMILIES))
    if unknown:
        raise ConfigError(f"unknown study families {unknown}; valid: {list(FAMILIES)}")
    say = progress or (lambda message: None)
    tuned = dict(tuned or {})
    entries, rows = [], []
    for name in dict.fromkeys(controllers):
        entry = _entry(name, tuned)
        if entry.controller is not None:
            entry = dataclasses.replace(entry, draws=slow_draws if entry.python else draws)
        entries.append(entry)
    for entry in entries:
        if entry.controller is None:
            say(f"study: {entry.name}: {entry.error}")
            for family in families:
                rows.append(_failed_row(family, "-", entry.name, entry.error))
            continue
        say(f"study: {entry.name} ({entry.source})")
        _warm(entry)
        if "paper" in families:
            rows += [_single("paper", p, entry) for p in PAPER_PRESETS]
        if "lab" in families:
            rows += [_single("lab", p, entry) for p in LAB_PRESETS]
        if "monte-carlo" in families:
            if entry.draws == 0:
                why = "not run: a Monte Carlo budget of 0 draws"
                rows.append(_failed_row("monte-carlo", "-", entry.name, why))
            else:
                rows += _monte_carlo(entry, entry.draws, seed, parallel)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(23,)))
    rankings = {f: rank(rows, f, rng, resamples) for f in families}
    options = {"draws": draws, "slow_draws": slow_draws, "seed": seed, "resamples": resamples,
               "families": list(families)}  # fmt: skip
    return Study(entries, rows, rankings, options, time.perf_counter() - start)


# ----------------------------------------------------------------------------- ranking


def scores(rows: list[dict], family: str, controller: str) -> dict[str, float]:
    """unit -> σ_e(ε+ψ) of ``controller``'s runs in ``family``, +∞ where control was lost
    (or the run failed); units that never ran (a row with unit "-") are left out."""
    out = {}
    for r in rows:
        if r["family"] == family and r["controller"] == controller and r["unit"] != "-":
            value = r["sigma_e_eps_psi"]
            out[r["unit"]] = value if r["success"] and math.isfinite(value) else math.inf
    return out


def _interval(data, statistic, rng, resamples, paired=False) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of ``statistic`` over the units (NaN: too few)."""
    import warnings

    import scipy.stats

    n = len(data[0])
    if n < MIN_UNITS:
        return (math.nan, math.nan)
    if all(np.all(np.asarray(d) == np.asarray(d)[0]) for d in data):
        value = float(statistic(*data))
        return (value, value)  # every resample is the same
    with warnings.catch_warnings():  # ∞ (lost) units: numpy's inf − inf inside scipy
        warnings.simplefilter("ignore", RuntimeWarning)
        res = scipy.stats.bootstrap(
            data, statistic, paired=paired, vectorized=False, n_resamples=resamples,
            confidence_level=0.95, method="percentile", rng=rng,
        )  # fmt: skip
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def _win_rate(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.mean((a < b) + 0.5 * (a == b)))


def versus(rows, family: str, a: str, b: str, rng, resamples: int = BOOTSTRAP_RESAMPLES):
    """(win rate of ``a`` over ``b`` on their shared units, its paired 95 % interval, real?)
    with real None when there are fewer than MIN_UNITS shared units."""
    sa, sb = scores(rows, family, a), scores(rows, family, b)
    shared = [u for u in sa if u in sb]
    if not shared:
        return math.nan, (math.nan, math.nan), None
    xa, xb = np.array([sa[u] for u in shared]), np.array([sb[u] for u in shared])
    ci = _interval((xa, xb), _win_rate, rng, resamples, paired=True)
    real = None if math.isnan(ci[0]) else bool(ci[0] > 0.5 or ci[1] < 0.5)
    return _win_rate(xa, xb), ci, real


def rank(rows: list[dict], family: str, rng, resamples: int = BOOTSTRAP_RESAMPLES) -> list:
    """The ranking of ``family`` (module docstring): best first."""
    names = list(dict.fromkeys(r["controller"] for r in rows if r["family"] == family))
    per = {n: scores(rows, family, n) for n in names}
    stats = []
    for n in names:
        values = np.array(list(per[n].values()))
        if values.size == 0:
            continue
        kept = np.isfinite(values)
        sigma_c = [r["sigma_c"] for r in rows if r["family"] == family and r["controller"] == n
                   and r["success"] and math.isfinite(r["sigma_c"])]  # fmt: skip
        stats.append(dict(
            controller=n, units=values.size, kept=int(kept.sum()),
            kept_ci=_interval((kept.astype(float),), np.mean, rng, resamples),
            median=float(np.median(values)),
            median_ci=_interval((values,), np.median, rng, resamples),
            sigma_c=float(np.median(sigma_c)) if sigma_c else math.nan,
            kept_mean=float(values[kept].mean()) if kept.any() else math.inf,
        ))  # fmt: skip
    stats.sort(key=lambda s: (-s["kept"] / s["units"], s["median"], s["kept_mean"],
                              s["controller"]))  # fmt: skip
    out = []
    for i, s in enumerate(stats):
        extra = {}
        if i + 1 < len(stats):
            win, ci, real = versus(rows, family, s["controller"], stats[i + 1]["controller"],
                                   rng, resamples)  # fmt: skip
            extra = dict(win_next=win, win_next_ci=ci, real_next=real)
        s.pop("kept_mean")
        out.append(Ranking(family=family, rank=i + 1, **s, **extra))
    return out

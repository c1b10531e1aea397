"""What the single and the vector tracking environments share: the options, the spaces, the
per-environment tables and the episode draws (domain randomisation), around the compiled
step of ``kernel``.

``Core(num_envs, **options)`` holds N environments; ``draw(i, rng)`` picks environment i's
next episode (its sensor-noise seed and the ``randomize`` values) from ``rng`` — gymnasium's
``np_random`` of that environment — and ``step(actions, reset)`` runs the compiled step.
Draws follow the sweeps (``sweep.sampling``): 64-bit words from the generator, the first the
episode's seed, the next one per variable mapped to a uniform in (0, 1) and through the
variable's distribution (``Variable.transform``), so the same seed gives the same episodes.
A draw the parameter classes reject (a normal's tail) is drawn again.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, cast

import numba
import numpy as np

from ..controllers import make_controller
from ..controllers.autopilot import AUTOPILOT, MEMORY
from ..controllers.base import AutopilotController, has_kernel
from ..controllers.dispatch import check_kind
from ..controllers.pid import PIDController
from ..errors import ConfigError
from ..model.sensors import ESTIMATOR
from ..scenario import Scenario, read_toml, resolve
from ..scenario.paths import apply_scenario, value_at
from ..sim import checks
from ..sim.kernels import Timing
from ..sim.status import COMPLETED, Status
from ..sim.stepper import Tables, allocate
from ..sweep.spec import parse_variable
from ..validate import choice, number
from . import kernel
from .kernel import ACTION_MODES, Agent, Envs, Out, Reward

#: Observation: the measured state as the sensors give it, the reference row, the last action.
STATE_NAMES = ("eps", "psi", "theta", "deps", "dpsi", "dtheta")
REFERENCE_NAMES = ("eps_ref", "psi_ref", "deps_ref", "dpsi_ref", "ddeps_ref", "ddpsi_ref")
#: Bounds of the observation's first 12 entries [rad, rad/s, rad/s²]: wider than the engine's
#: loss bounds (|ε|, |θ| ≤ π/2, rates ≤ 50 rad/s) for the measured angles, the yaw within two
#: turns; a value beyond its bound (a yaw reference of several turns) is clipped to it.
OBS_HIGH = (math.pi, 2 * math.pi, math.pi, 50.0, 50.0, 50.0,
            0.5 * math.pi, 2 * math.pi, 10.0, 10.0, 100.0, 100.0)  # fmt: skip
ACTION_NAMES = {
    "forces": ("F_front", "F_back"),
    "virtual": ("v1", "v2", "u2"),
    "residual": ("du1", "du2"),
}
#: Reward weights: tracking errors [1/rad²] and virtual inputs [1/N²] (Eq. 15's integrands).
WEIGHT_NAMES = ("e_eps", "e_psi", "e_theta", "v1", "v2", "u2")
DEFAULT_WEIGHTS = (1.0, 1.0, 1.0, 1e-4, 1e-4, 1e-4)
#: Rotor force bound [N] of the forces mode on a plant without motor limits: above the
#: largest rotor force of every built-in controller on the paper's presets (22 N).
FORCE_LIMIT = 25.0
#: Draws tried before a randomisation is declared impossible.
MAX_DRAWS = 100
#: Environments from which the vector step runs on several threads (numba's thread count).
PARALLEL_FROM = 32


@dataclass(frozen=True)
class Options:
    """The environment's options (``TrackingEnv``'s docstring)."""

    scenario: object = "nominal"
    action_mode: str = "virtual"
    controller: object = None
    normalize_actions: bool = True
    residual_limit: float = 2.0
    force_limit: float = FORCE_LIMIT
    reward_weights: object = None
    loss_penalty: float | None = None
    randomize: object = None


#: Options that ``reset(options=...)`` may change (the others fix the spaces).
RESET_OPTIONS = ("scenario", "controller", "reward_weights", "loss_penalty", "randomize")


def _scenario(value) -> Scenario:
    if isinstance(value, Scenario):
        return value
    if isinstance(value, str | Path):
        return resolve(str(value))
    raise ConfigError(f"scenario must be a preset name, a scenario file or a Scenario, got "
                      f"{value!r}")  # fmt: skip


class _Compiled(Protocol):
    """A built-in controller (``has_kernel``)."""

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]: ...


def _controller(value, scenario: Scenario):
    if value is None:
        return scenario.controller
    if isinstance(value, str):
        return make_controller(value)
    if isinstance(value, type) or not has_kernel(value):
        raise ConfigError(f"controller must be a built-in controller (a name or a configured "
                          f"one), got {value!r}")  # fmt: skip
    return value


def _weights(value) -> np.ndarray:
    weights = dict(zip(WEIGHT_NAMES, DEFAULT_WEIGHTS, strict=True))
    if value is not None:
        if not isinstance(value, dict):
            raise ConfigError(f"reward_weights must be a table of {list(WEIGHT_NAMES)}, got "
                              f"{value!r}")  # fmt: skip
        unknown = sorted(set(value) - set(WEIGHT_NAMES))
        if unknown:
            raise ConfigError(f"unknown reward weight(s) {unknown}; valid: {list(WEIGHT_NAMES)}")
        for key, w in value.items():
            weights[key] = number(w, f"reward_weights.{key}", nonneg=True)
    return np.array([weights[k] for k in WEIGHT_NAMES])


def _variables(value, base: Scenario) -> tuple:
    """The [vary] variables of ``randomize`` (a table, or a TOML file with a [vary] table),
    each checked on ``base`` at its bounds as a sweep file's are."""
    if value is None:
        return ()
    if isinstance(value, str | Path):
        data = read_toml(value, "randomize file")
        value = data.get("vary", data)
    if not isinstance(value, dict):
        raise ConfigError(f"randomize must be a [vary] table {{path: {{distribution: ..}}}} or "
                          f"a TOML file, got {value!r}")  # fmt: skip
    out = []
    for path, table in value.items():
        var = parse_variable(path, table, "vary")
        for probe in var.probe_values(value_at(base, var.steps, path)):
            try:
                apply_scenario(base, [(var.steps, probe)])
            except ConfigError as exc:
                raise ConfigError(f"randomize {path!r} = {probe!r}: {exc}") from None
        out.append(var)
    if len({v.steps for v in out}) != len(out):
        raise ConfigError(f"randomize names one number twice: {list(value)}")
    return tuple(out)


def _delay_bound(variables, base: Scenario) -> int:
    """Largest sensor delay a draw may give (longer draws are rejected)."""
    delay = base.sensors.delay
    for v in variables:
        if v.steps != ("sensors", "delay"):
            continue
        if v.kind == "normal":
            hi = v.params[0] + 6.0 * v.params[1]
        elif v.kind == "percent":
            hi = base.sensors.delay * (1.0 + v.params[0] / 100.0)
        else:
            hi = max(v.params)
        delay = max(delay, int(math.floor(hi)))
    return delay


def _autopilot(controller) -> AutopilotController:
    """The autopilot settings of the virtual mode: the controller's, if it has one."""
    return controller if isinstance(controller, AutopilotController) else PIDController()


def _check_run(scenario: Scenario, n: int) -> None:
    checks.run_inputs(scenario.duration, scenario.fs, n, scenario.substeps, scenario.reference,
                      scenario.disturbances, scenario.extensions, scenario.sensors,
                      scenario.plant)  # fmt: skip


ESTIMATOR_SIZE = ESTIMATOR.size


def _with_seed(base: Scenario, seed: int) -> Scenario:
    """``dataclasses.replace(base, seed=seed)`` in 0.8 µs instead of 5 µs (an episode is drawn
    every ≈ 50 env-steps): the fields copied, the seed set; ``Scenario`` has no
    ``__post_init__`` to rerun (a test checks both agree)."""
    episode = object.__new__(Scenario)
    episode.__dict__.update(base.__dict__)
    object.__setattr__(episode, "seed", seed)
    return episode


def check_reset(seed, options, num_envs: int | None = None) -> None:
    """``reset``'s arguments: ``seed`` None or an integer >= 0 (a vector environment: or one
    per environment), ``options`` None or a dict."""

    def ok(s):
        return s is None or (isinstance(s, int | np.integer) and not isinstance(s, bool)
                             and s >= 0)  # fmt: skip

    many = num_envs is not None and isinstance(seed, list | tuple | np.ndarray)
    if many and (len(seed) != num_envs or not all(ok(s) for s in seed)):
        raise ConfigError(f"seed must be None, an integer >= 0 or {num_envs} of them, got "
                          f"{seed!r:.80}")  # fmt: skip
    if not many and not ok(seed):
        what = "an integer >= 0" + ("" if num_envs is None else f" or {num_envs} of them")
        raise ConfigError(f"seed must be None or {what}, got {seed!r:.80}")
    if options is not None and not isinstance(options, dict):
        raise ConfigError(f"options must be None or a dict (e.g. {{'scenario': 'nominal'}}), "
                          f"got {options!r:.80}")  # fmt: skip


class Core:
    """N tracking environments (module docstring); ``options`` as ``TrackingEnv``'s."""

    agent: Agent  # the action box and the residual's controller (set by ``configure``)

    def __init__(self, num_envs: int = 1, *, parallel: bool | None = None, **options):
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        fields = {f.name for f in dataclasses.fields(Options)}
        unknown = sorted(set(options) - fields)
        if unknown:
            raise ConfigError(f"unknown option(s) {unknown}; valid: {sorted(fields)}")
        self.num_envs = num_envs
        self.options = Options(**options)
        choice(self.options.action_mode, "action_mode", ACTION_MODES)
        if not isinstance(self.options.normalize_actions, bool):
            raise ConfigError("normalize_actions must be true or false")
        self.mode = self.options.action_mode
        self.action_names = ACTION_NAMES[self.mode]
        if parallel is None:
            parallel = num_envs >= PARALLEL_FROM and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        self.configure({})

    # ------------------------------------------------------------ configuration

    def configure(self, changes: dict) -> None:
        """Apply ``changes`` (RESET_OPTIONS) and rebuild the tables; every environment then
        needs a reset. The spaces never change: a change that would move them is refused.
        A refused change leaves the environments as they were (``snapshot``)."""
        if not isinstance(changes, dict):
            raise ConfigError(f"reset options must be a dict of {list(RESET_OPTIONS)}, got "
                              f"{changes!r:.80}")  # fmt: skip
        saved = self.snapshot()
        try:
            self._configure(changes)
        except BaseException:
            self.restore(saved)
            raise

    def snapshot(self) -> dict:
        """What ``restore`` needs to undo a ``configure`` (the attributes it rebinds)."""
        saved = dict(self.__dict__)
        saved["episodes"] = list(saved.get("episodes", []))  # draw changes it in place
        return saved

    def restore(self, saved: dict) -> None:
        self.__dict__.clear()
        self.__dict__.update(saved)

    def _configure(self, changes: dict) -> None:
        bad = sorted(set(changes) - set(RESET_OPTIONS))
        if bad:
            raise ConfigError(f"reset options {bad} would change the spaces; valid at reset: "
                              f"{list(RESET_OPTIONS)} (the others are set at make)")  # fmt: skip
        opts = dataclasses.replace(self.options, **changes)
        base = _scenario(opts.scenario)
        controller = _controller(opts.controller, base)
        base = dataclasses.replace(base, controller=controller)
        n, substeps = checks.samples(base.duration, base.fs), checks.substeps(base.substeps)
        _check_run(base, n)
        x0 = np.asarray(base.x0, float)
        if x0.shape != (6,) or not np.all(np.isfinite(x0)):
            raise ConfigError(f"x0 must be 6 finite numbers, got {base.x0!r}")
        dt = 1.0 / base.fs
        variables = _variables(opts.randomize, base)
        low, high, offset, scale = self._action_box(base, controller, opts)
        if hasattr(self, "agent") and not (
            np.array_equal(low, self.agent.low) and np.array_equal(high, self.agent.high)
        ):
            raise ConfigError(f"the {self.mode} action box would change from "
                              f"{self.agent.low}..{self.agent.high} to {low}..{high}; "
                              f"make a new environment")  # fmt: skip
        penalty = opts.loss_penalty
        weights = _weights(opts.reward_weights)
        if penalty is None:
            penalty = float(weights[:3].sum()) * (0.5 * math.pi) ** 2
        penalty = number(penalty, "loss_penalty", nonneg=True)
        if self.mode == "residual":
            if not has_kernel(controller):  # the scenario's own may be a Python controller
                raise ConfigError(f"action_mode 'residual' needs a built-in controller (option "
                                  f"controller or the scenario's), got {controller!r}")  # fmt: skip
            kind, cp, cs = controller.kernel(dt)
            kind = check_kind(kind)
            n_sig = len(controller.signal_names)
        else:
            kind, cp, cs, n_sig = 0, np.zeros(1), np.zeros(1), 4
        roots = {v.steps[0] for v in variables}
        N = self.num_envs
        per_env = {
            "reference": "reference" in roots, "disturbances": "disturbances" in roots,
            "controller": "controller" in roots,
        }  # fmt: skip
        noisy = any(base.sensors.noise_std) or any(
            v.steps[:2] == ("sensors", "noise_std") for v in variables
        )
        delay = _delay_bound(variables, base)
        if delay >= n:
            raise ConfigError(f"randomize sensors.delay reaches {delay} samples, as long as the "
                              f"run ({n} samples); bound it below {n}")  # fmt: skip
        per_env_bytes = 8.0 * (
            6 * n * per_env["reference"]
            + 3 * n * noisy
            + 6 * (delay + 1)
            + 8
            + 6
            + 3
            + 40
            + ESTIMATOR_SIZE
            + 2 * len(low)
            + 16
        )
        checks.work(N, n, substeps, per_env_bytes)  # before anything per environment exists
        self.options, self.base, self.controller = opts, base, controller
        self.variables, self.samples, self.dt = variables, n, dt
        self._per_env, self._noisy = per_env, noisy
        jumps, torques, offsets = base.disturbances.encode(dt)
        ref = base.reference.sample(np.arange(n) * dt)
        D = N if self._per_env["disturbances"] else 1
        R = N if self._per_env["reference"] else 1
        C = N if self._per_env["controller"] else 1
        self.tables = Tables(
            plants=np.tile(base.plant.vector(), (N, 1)),
            extensions=np.tile(base.extensions.vector(), (N, 1)),
            x0=np.tile(x0, (N, 1)), references=np.tile(ref, (R, 1, 1)),
            jumps=np.tile(jumps, (D, 1, 1)), torques=np.tile(torques, (D, 1, 1)),
            offsets=np.tile(offsets, (D, 1, 1)),
            sensors=np.tile(base.sensors.vector(dt), (N, 1)),
            noise=np.zeros((N, n, 3) if self._noisy else (1, 1, 3)),
        )  # fmt: skip
        self.timing = Timing(dt, substeps, base.limits.vector(dt))
        self.plants = allocate(N, n, delay + 1)
        autopilot = AUTOPILOT.pack(**_autopilot(controller).autopilot_fields(dt))
        self.agent = Agent(
            mode=ACTION_MODES.index(self.mode), low=low, high=high, offset=offset, scale=scale,
            kind=kind, control_params=np.tile(cp, (C, 1)), control_init=np.tile(cs, (C, 1)),
            control_state=np.tile(cs, (N, 1)), signals=np.zeros((N, n_sig)),
            autopilot=np.tile(autopilot, (C, 1)), memory=np.zeros((N, MEMORY.size)),
            last=np.zeros((N, len(self.action_names))),
        )  # fmt: skip
        self.reward = Reward(weights, penalty)
        O = 12 + len(self.action_names)
        self.obs_low = np.concatenate([-np.array(OBS_HIGH), low])
        self.obs_high = np.concatenate([np.array(OBS_HIGH), high])
        self.out = Out(np.zeros((N, O)), np.zeros(N), np.zeros(N, np.bool_),
                       np.zeros(N, np.bool_), np.zeros(N, np.int64))  # fmt: skip
        self.episodes: list[Scenario | None] = [None] * N
        self._actions, self._what = np.zeros((N, len(self.action_names))), np.zeros(N, np.int8)
        self.envs = Envs(self._actions, self._what, self.agent, self.tables, self.plants,
                         self.timing, self.reward, self.obs_low, self.obs_high,
                         self.out)  # fmt: skip
        chunks = min(N, numba.get_num_threads()) if self.parallel else 1
        edges = np.linspace(0, N, chunks + 1).round().astype(int)
        bounds = zip(edges[:-1], edges[1:], strict=True)
        self._chunks = tuple(self._chunk(lo, hi) for lo, hi in bounds)
        if chunks > 1 and getattr(self, "_pool", None) is None:
            self._pool = ThreadPoolExecutor(chunks - 1, thread_name_prefix="heli3dof-gym")

    def _chunk(self, lo: int, hi: int) -> Envs:
        """Environments lo..hi-1 as an ``Envs`` of views of their own (``kernel.step``):
        per-environment rows sliced, shared tables as fresh views."""
        per_env = self._per_env

        def cut(array, own=True):
            return array[lo:hi] if own else array[:]

        a, t = self.agent, self.tables
        c = per_env["controller"]
        agent = a._replace(
            low=cut(a.low, False), high=cut(a.high, False), offset=cut(a.offset, False),
            scale=cut(a.scale, False), control_params=cut(a.control_params, c),
            control_init=cut(a.control_init, c), control_state=cut(a.control_state),
            signals=cut(a.signals), autopilot=cut(a.autopilot, c), memory=cut(a.memory),
            last=cut(a.last),
        )  # fmt: skip
        d = per_env["disturbances"]
        tables = Tables(
            plants=cut(t.plants), extensions=cut(t.extensions), x0=cut(t.x0),
            references=cut(t.references, per_env["reference"]), jumps=cut(t.jumps, d),
            torques=cut(t.torques, d), offsets=cut(t.offsets, d), sensors=cut(t.sensors),
            noise=cut(t.noise, self._noisy),
        )  # fmt: skip
        plants = type(self.plants)(*(cut(x) for x in self.plants))
        timing = Timing(self.timing.dt, self.timing.substeps, cut(self.timing.limits, False))
        return Envs(cut(self._actions), cut(self._what), agent, tables, plants, timing,
                    Reward(cut(self.reward.weights, False), self.reward.penalty),
                    cut(self.obs_low, False), cut(self.obs_high, False),
                    Out(*(cut(x) for x in self.out)))  # fmt: skip

    def _action_box(self, base: Scenario, controller, opts: Options):
        """(low, high) of the given action and its map to SI units (offset, scale)."""
        if self.mode == "forces":
            lo, hi = base.extensions.force_limits()
            if not (math.isfinite(lo) and math.isfinite(hi)):
                limit = number(opts.force_limit, "force_limit", positive=True)
                lo, hi = -limit, limit
            phys_lo, phys_hi = np.array([lo, lo]), np.array([hi, hi])
        elif self.mode == "virtual":
            limit = _autopilot(controller).limit
            phys_lo, phys_hi = np.full(3, -limit), np.full(3, limit)
        else:
            limit = number(opts.residual_limit, "residual_limit", positive=True)
            phys_lo, phys_hi = np.full(2, -limit), np.full(2, limit)
        if not opts.normalize_actions:
            return phys_lo, phys_hi, np.zeros_like(phys_lo), np.ones_like(phys_lo)
        ones = np.ones_like(phys_lo)
        return -ones, ones, 0.5 * (phys_hi + phys_lo), 0.5 * (phys_hi - phys_lo)

    # ------------------------------------------------------------ episodes

    def draw(self, i: int | np.integer, rng: np.random.Generator) -> Scenario:
        """Draw environment i's next episode from ``rng`` and write it into row i; returns
        the episode as a scenario (its ``seed`` the noise seed: ``run()`` replays it with the
        scenario's controller)."""
        m = len(self.variables)
        error = None
        for _ in range(MAX_DRAWS):
            # the generator's raw 64-bit words: what rng.integers(0, 2**64, size=1 + m,
            # dtype=np.uint64) returns (full range: no rejection), in 1 µs instead of 11 µs
            words = rng.bit_generator.random_raw(1 + m)
            seed = int(words[0] >> np.uint64(1))
            if not m:
                episode = _with_seed(self.base, seed)
                break
            uniforms = ((words[1:] >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53
            items = []
            for v, u in zip(self.variables, uniforms, strict=True):
                base_value = value_at(self.base, v.steps, v.path) if v.kind == "percent" else 0.0
                items.append((v.steps, float(v.transform(np.array([u]), base_value)[0])))
            try:
                episode = dataclasses.replace(apply_scenario(self.base, items), seed=seed)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    _check_run(episode, self.samples)
                if episode.sensors.delay >= self.plants.line.shape[1]:
                    raise ConfigError(f"sensors.delay {episode.sensors.delay} is beyond the "
                                      f"randomisation's bound")  # fmt: skip
                self._write(i, episode)
                break
            except ConfigError as exc:
                error = exc
        else:
            raise ConfigError(f"randomize: {MAX_DRAWS} draws in a row were invalid; the last: "
                              f"{error}")  # fmt: skip
        if self._noisy:
            self.tables.noise[i] = episode.sensors.noise(self.samples, seed)
        self.episodes[i] = episode
        return episode

    def _write(self, i: int | np.integer, s: Scenario) -> None:
        """Row i of the tables from the drawn scenario ``s``."""
        t = self.tables
        t.plants[i] = s.plant.vector()
        t.extensions[i] = s.extensions.vector()
        t.x0[i] = s.x0
        t.sensors[i] = s.sensors.vector(self.dt)
        if self._per_env["reference"]:
            t.references[i] = s.reference.sample(np.arange(self.samples) * self.dt)
        if self._per_env["disturbances"]:
            t.jumps[i], t.torques[i], t.offsets[i] = s.disturbances.encode(self.dt)
        if self._per_env["controller"]:
            a = self.agent
            a.autopilot[i] = AUTOPILOT.pack(**_autopilot(s.controller).autopilot_fields(self.dt))
            if self.mode == "residual":
                compiled = cast(_Compiled, s.controller)  # configure checked the base's
                _, a.control_params[i], a.control_init[i] = compiled.kernel(self.dt)

    # ------------------------------------------------------------ stepping

    def step(self, actions: np.ndarray, what: np.ndarray, resets: bool = True) -> Out:
        """One compiled step of every environment (``kernel``: ``what`` (N,) int8 of STEP,
        RESET, HOLD; ``resets``: whether any is RESET, whose start is then checked); the
        arrays returned are the core's own (copy them before handing them out)."""
        self._actions[:] = actions
        self._what[:] = what
        if len(self._chunks) == 1:
            kernel.step(self.envs)
        else:
            others = [self._pool.submit(kernel.step, c) for c in self._chunks[1:]]
            kernel.step(self._chunks[0])
            for f in others:
                f.result()
        if not resets:
            return self.out
        reset = what == kernel.RESET
        if reset.any():
            started = self.out.status[reset]
            if np.any(started != COMPLETED):
                i = int(np.flatnonzero(reset)[np.argmax(started != COMPLETED)])
                status = Status(int(self.out.status[i]))
                raise ConfigError(f"environment {i}'s episode starts outside the engine's "
                                  f"bounds ({status.name.lower()}); check x0 and the jumps at "
                                  f"t = 0")  # fmt: skip
        return self.out

    def message(self, i: int) -> str:
        """How environment i's episode ended (the engine's words)."""
        status = Status(int(self.out.status[i]))
        k = int(self.plants.k[i])
        return self.base.limits.describe(status, k, self.dt)

"""``TrackingEnv``: the 3-DOF helicopter tracking its scenario's references, one episode a
run of the scenario with the agent in the controller's place (``heli3dof/Tracking-v0``)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..sim.status import Status
from . import kernel
from .core import REFERENCE_NAMES, STATE_NAMES, Core, check_reset
from .render import draw

if TYPE_CHECKING:
    from ..scenario import Scenario


def observation_names(action_names) -> tuple[str, ...]:
    """Names of the observation's entries, in order."""
    return (*STATE_NAMES, *REFERENCE_NAMES, *(f"last_{a}" for a in action_names))


def spaces_of(core: Core) -> tuple[spaces.Box, spaces.Box]:
    """(observation, action) spaces of one environment of ``core``."""
    obs = spaces.Box(core.obs_low, core.obs_high, dtype=np.float64)
    act = spaces.Box(core.agent.low.copy(), core.agent.high.copy(), dtype=np.float64)
    return obs, act


class TrackingEnv(gym.Env):
    """Track the scenario's roll and yaw references with the 3-DOF helicopter.

    Each episode is one run of the scenario (its plant, extensions, sensors, disturbances,
    limits and duration) with the agent in the controller's place, sample by sample at the
    scenario's fs. Options (``gymnasium.make("heli3dof/Tracking-v0", **options)``):

    - ``scenario``: a preset name (e.g. ``"nominal"``, ``"realistic"``,
      ``"quanser-nominal"``), a scenario file or a ``Scenario`` (default ``"nominal"``);
    - ``action_mode``: ``"forces"`` (front and back rotor forces [N], within the motor limits
      — on a plant with a thrust constant, the motor voltages scaled by it — or ±
      ``force_limit`` (25 N) on a plant without), ``"virtual"`` (v1, v2, u2 [N] within the
      autopilot's ±limit, through the autopilot of Eqs. 5–6; default) or ``"residual"``
      (Δu1, Δu2 within ±``residual_limit`` [N], default 2 N, added to ``controller``'s
      u1, u2);
    - ``controller``: the built-in controller of the residual mode and the autopilot
      settings of the virtual mode (a registry name or a configured controller; default the
      scenario's);
    - ``normalize_actions``: actions in [-1, 1] mapped affinely onto those ranges (default);
      false: in SI units (bit-exact, no rounding of the map);
    - ``reward_weights``: {e_eps, e_psi, e_theta [1/rad²], v1, v2, u2 [1/N²]} (defaults 1, 1,
      1, 1e-4, 1e-4, 1e-4); the reward of a step is −dt (Σ w e² + Σ w c²), the integrands
      of Eq. 15 (``kernel``), so a return is minus the weighted σ_e + σ_c on the sample grid;
    - ``loss_penalty``: subtracted per second of episode left when control is lost [1/s]
      (default (w_eε + w_eψ + w_eθ)(π/2)²: the errors at the engine's bound for the rest of
      the episode, so ending early never pays);
    - ``randomize``: a sweep-style ``[vary]`` table (``{"plant.mass_factor": {"uniform":
      [0.5, 2.0]}, "sensors.delay": {"integers": [0, 2]}}``) or a TOML file with one, drawn
      at every reset from ``np_random`` (same paths and distributions as sweep files).

    ``reset(options=...)`` may change scenario, controller, reward_weights, loss_penalty and
    randomize (not what fixes the spaces). Observation (float64, ``observation_names``): the
    measured angles and rates as the sensors give them (encoders, noise, delay, estimated
    rates), the reference row [ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*] and the last action (clipped), each
    clipped to its bound (``core.OBS_HIGH``). An episode terminates when the engine's
    loss-of-control rule ends the run (bounds, joint stops, tracking errors; ``info`` has
    ``status`` and ``message``) and is truncated at the scenario's duration. ``info`` at
    reset has the episode's ``seed`` (sensor noise); ``env.unwrapped.episode`` is the
    episode as a ``Scenario``, whose ``run()`` replays it with a built-in controller.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **options):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise gym.error.Error(f"render_mode {render_mode!r} is not one of "
                                  f"{self.metadata['render_modes']}")  # fmt: skip
        self.render_mode = render_mode
        self._core = Core(1, **options)
        self.observation_space, self.action_space = spaces_of(self._core)
        self.action_names = self._core.action_names
        self.observation_names = observation_names(self.action_names)
        self._reset = np.array([kernel.RESET], np.int8)
        self._step = np.array([kernel.STEP], np.int8)
        self._zeros = np.zeros((1, len(self.action_names)))
        self._done = True
        self.episode: Scenario | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_reset(seed, options)
        super().reset(seed=seed)
        saved = self._core.snapshot()
        try:
            if options:
                self._core.configure(dict(options))
            self.episode = self._core.draw(0, self.np_random)
        except BaseException:  # a refused reset leaves the environment as it was
            self._core.restore(saved)
            raise
        out = self._core.step(self._zeros, self._reset)
        self._done = False
        return out.obs[0].copy(), {"t": 0.0, "seed": self.episode.seed}

    def step(self, action):
        if self._done:
            raise gym.error.ResetNeeded("the episode has ended (or not begun): call reset()")
        a = np.asarray(action, np.float64).reshape(1, -1)
        if a.shape[1] != len(self.action_names):
            raise ValueError(f"the {self._core.mode} action is {self.action_names}, got "
                             f"{np.shape(action)}")  # fmt: skip
        out = self._core.step(a, self._step, resets=False)
        terminated, truncated = bool(out.terminated[0]), bool(out.truncated[0])
        info: dict[str, float | str] = {"t": self.t}
        if terminated:
            info["status"] = Status(int(out.status[0])).name.lower()
            info["message"] = self._core.message(0)
        self._done = terminated or truncated
        return out.obs[0].copy(), float(out.reward[0]), terminated, truncated, info

    @property
    def t(self) -> float:
        """Time of the current sample [s]."""
        return int(self._core.plants.k[0]) * self._core.dt

    @property
    def state(self) -> np.ndarray:
        """The true state [ε, ψ, θ, ε̇, ψ̇, θ̇] at the current sample (what the reward reads)."""
        return self._core.plants.z[0, :6].copy()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        core = self._core
        k = int(core.plants.k[0])
        ref = core.tables.references[0, k]
        theta_star = core.plants.rec_signals[0, 0, 2] if k > 0 else math.nan  # NaN in forces
        return draw(core.plants.z[0, :6], ref, theta_star, (self.episode or core.base).plant)

"""``TrackingVectorEnv``: N tracking environments stepped in one compiled call (the
``vector_entry_point`` of ``heli3dof/Tracking-v0``).

Environment i is ``TrackingEnv`` seeded with seed + i: its own ``np_random`` draws its
episodes (noise seed and randomisation), so the vector environment equals N single ones
stepped side by side. Autoreset follows gymnasium 1.x's default (``AutoresetMode.NEXT_STEP``):
the step after an environment terminates or truncates resets it (the action is ignored,
reward 0, both flags false) and returns the new episode's first observation.
``reset(options={"reset_mask": mask})`` resets the environments of a boolean mask only (the
first reset resets them all).
``info["status"]`` holds each environment's engine status code (``Status``; 0 while control
is kept).
"""

from __future__ import annotations

from typing import cast

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import kernel
from .core import Core, check_reset
from .env import observation_names, spaces_of


class TrackingVectorEnv(VectorEnv):
    """``num_envs`` environments with ``TrackingEnv``'s options; ``parallel`` (default: from
    32 environments, when numba has several threads) deals them to numba's threads."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, *, parallel: bool | None = None,
                 render_mode: str | None = None, **options):  # fmt: skip
        if render_mode is not None:
            raise gym.error.Error("the vector environment does not render; render a single "
                                  "TrackingEnv")  # fmt: skip
        self._core = Core(num_envs, parallel=parallel, **options)
        self.num_envs = num_envs
        self.render_mode = None
        self.single_observation_space, self.single_action_space = spaces_of(self._core)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.action_names = self._core.action_names
        self.observation_names = observation_names(self.action_names)
        self._rngs: list[np.random.Generator | None] = [None] * num_envs
        self._what = np.full(num_envs, kernel.RESET, np.int8)
        self._zeros = np.zeros((num_envs, len(self.action_names)))
        self._started = False

    def reset(self, *, seed=None, options: dict | None = None):
        N = self.num_envs
        check_reset(seed, options, N)
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * N
        elif isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(N)]
        else:
            seeds = list(seed)
            if len(seeds) != N:
                raise ValueError(f"seed must be None, an int or {N} seeds, got {len(seeds)}")
        super().reset(seed=int(seed) if isinstance(seed, int | np.integer) else None)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(N, np.bool_)
        elif not (isinstance(mask, np.ndarray) and mask.shape == (N,) and mask.dtype == np.bool_
                  and mask.any()):  # fmt: skip
            raise ValueError(f"options['reset_mask'] must be a boolean array of shape ({N},) "
                             f"with at least one True")  # fmt: skip
        if options and not mask.all():
            raise ValueError("reset options that change the environments need every "
                             "environment reset (no reset_mask)")  # fmt: skip
        never = [int(i) for i in np.flatnonzero(~mask) if self._rngs[i] is None]
        if never:  # step would autoreset them without a generator
            raise ValueError(f"options['reset_mask'] leaves environment(s) {never} never "
                             f"reset: the first reset resets every environment")  # fmt: skip
        saved, rngs, started = self._core.snapshot(), list(self._rngs), self._started
        try:
            if options:
                self._core.configure(options)
            self._started = False  # until every environment of the mask is drawn
            for i in np.flatnonzero(mask):
                rng = self._rngs[i]
                if seeds[i] is not None or rng is None:
                    rng, _ = seeding.np_random(seeds[i])
                    self._rngs[i] = rng
                self._core.draw(i, rng)
        except BaseException:  # a refused reset leaves the environments as they were
            # a draw that failed wrote nothing; one that passed wrote its row: reset again
            drawn = any(a is not b for a, b in zip(self._core.episodes, saved["episodes"],
                                                   strict=True))  # fmt: skip
            self._core.restore(saved)
            self._rngs, self._started = rngs, started and not drawn
            raise
        what = np.where(mask, kernel.RESET, kernel.HOLD).astype(np.int8)
        out = self._core.step(self._zeros, what)
        self._what[mask] = kernel.STEP
        self._started = True
        return out.obs.copy(), {}

    def step(self, actions):
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        a = np.asarray(actions, np.float64)
        if a.shape != self._zeros.shape:
            raise ValueError(f"actions must have shape {self._zeros.shape} "
                             f"({self.action_names} per environment), got {a.shape}")  # fmt: skip
        what = self._what
        resets = np.flatnonzero(what == kernel.RESET)
        for i in resets:
            self._core.draw(i, cast(np.random.Generator, self._rngs[i]))  # reset gave it one
        out = self._core.step(a, what, resets=len(resets) > 0)
        self._what = np.where(out.terminated | out.truncated, kernel.RESET,
                              kernel.STEP).astype(np.int8)  # fmt: skip
        info = {"status": out.status.copy(), "_status": np.ones(self.num_envs, np.bool_)}
        return (out.obs.copy(), out.reward.copy(), out.terminated.copy(), out.truncated.copy(),
                info)  # fmt: skip

    @property
    def episodes(self) -> list:
        """Each environment's current episode as a ``Scenario`` (``TrackingEnv.episode``)."""
        return list(self._core.episodes)

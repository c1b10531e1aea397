"""The gymnasium environments: API, seeding, the closed loop reproduced, flags, vector env."""

import dataclasses
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import heli3dof.gym  # noqa: E402  (registers heli3dof/Tracking-v0)
from heli3dof.controllers import make_controller  # noqa: E402
from heli3dof.controllers.dispatch import controller_step  # noqa: E402
from heli3dof.errors import ConfigError  # noqa: E402
from heli3dof.gym import TrackingEnv, TrackingVectorEnv  # noqa: E402
from heli3dof.scenario import preset  # noqa: E402
from heli3dof.sim.stepper import SteppablePlant  # noqa: E402

ENV_ID = heli3dof.gym.ENV_ID
MODES = ("forces", "virtual", "residual")
SHORT = dataclasses.replace(preset("realistic"), duration=1.0)  # 101 samples
RANDOMIZE = {
    "plant.mass_factor": {"uniform": [0.8, 1.2]},
    "sensors.delay": {"integers": [0, 2]},
    "x0.eps": {"uniform": [-0.1, 0.1]},
}


@pytest.mark.parametrize("mode", MODES)
def test_check_env_passes_without_warnings(mode):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, action_mode=mode, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    assert env.observation_space.shape == (12 + len(env.unwrapped.action_names),)
    assert env.action_space.low.tolist() == [-1.0] * len(env.unwrapped.action_names)


def pid_action(mode, controller, obs):
    """The action that makes the environment apply the built-in PID's input."""
    kind, params, state, signals = controller
    u1, u2 = controller_step(kind, params, state, obs[:6].copy(), obs[6:12].copy(), signals)
    if mode == "virtual":
        return np.array([signals[0], signals[1], u2])
    if mode == "residual":
        return np.zeros(2)
    return np.array([0.5 * (u1 + u2), 0.5 * (u1 - u2)])


def run_pid(mode, scenario, seed=3):
    """An episode driven by a scripted PID (actions in SI units); returns the true states
    per sample, the last step's flags and info, the return and the episode's scenario."""
    env = gym.make(ENV_ID, scenario=scenario, action_mode=mode, controller="pid",
                   normalize_actions=False).unwrapped  # fmt: skip
    obs, _ = env.reset(seed=seed)
    pid = make_controller("pid")
    kind, params, state = pid.kernel(env.unwrapped._core.dt)
    controller = (kind, params, state.copy(), np.zeros(len(pid.signal_names)))
    states, total = [env.state], 0.0
    for _ in range(env._core.samples):  # an episode that never ends fails, never hangs
        obs, reward, terminated, truncated, info = env.step(pid_action(mode, controller, obs))
        states.append(env.state)
        total += reward
        if terminated or truncated:
            break
    else:
        pytest.fail(f"the episode did not end within its {env._core.samples} samples")
    return np.array(states), terminated, truncated, info, total, env.episode


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", ["nominal", "realistic"])
def test_a_scripted_pid_reproduces_the_closed_loop(mode, name):
    """virtual and residual bit for bit; forces to rounding: u1 = F_f + F_b and u2 = F_f − F_b
    of the PID's forces F = (u1 ± u2)/2 may differ from its (u1, u2) in the last bit."""
    states, terminated, truncated, info, _, episode = run_pid(mode, name)
    result = dataclasses.replace(episode, controller=make_controller("pid")).run()
    n = len(result.t)
    if mode == "forces":
        np.testing.assert_allclose(states[:n], result.x, rtol=0, atol=1e-12)
    else:
        np.testing.assert_array_equal(states[:n], result.x)
    if result.success:  # nominal: the episode runs to the scenario's duration
        assert (terminated, truncated) == (False, True) and len(states) == n
        assert info["t"] == pytest.approx(episode.duration)
    elif mode != "forces":  # realistic: the engine's rule ends both at the same sample
        assert (terminated, truncated) == (True, False) and info["t"] == n * result.dt
        assert result.message == info["message"]
        assert info["status"] == "pitch_error"


def test_a_lost_episode_terminates_and_pays_for_the_time_left():
    env = gym.make(ENV_ID, action_mode="forces", normalize_actions=False).unwrapped
    env.reset(seed=0)
    for _ in range(env._core.samples):  # no thrust: the arm falls
        _, reward, terminated, truncated, info = env.step(np.zeros(2))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["status"] in ("roll_bound", "roll_error")
    left = 20.0 - info["t"]
    penalty = 3 * (0.5 * np.pi) ** 2
    assert reward == pytest.approx(-penalty * left, rel=0.01)
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2))


def test_the_return_is_minus_the_weighted_eq15_integrals():
    from heli3dof.analysis.run_metrics import run_metrics

    _, _, _, _, total, episode = run_pid("residual", "nominal")
    m = run_metrics(dataclasses.replace(episode, controller=make_controller("pid")).run())
    expected = m["sigma_e"] + 1e-4 * m["sigma_c"]
    assert -total == pytest.approx(expected, rel=0.02)


def rollout(env, seed, steps, action_seed=0):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(action_seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        out += [obs, reward, terminated, truncated]
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs)
    return out


def test_seeding_gives_identical_episodes_and_seeds_differ():
    def make():
        return gym.make(ENV_ID, scenario=SHORT, randomize=RANDOMIZE).unwrapped

    a, b, c = rollout(make(), 5, 150), rollout(make(), 5, 150), rollout(make(), 6, 150)
    assert len(a) == len(b)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])  # x0.eps drawn differently


def test_randomize_draws_the_sweep_distributions_from_np_random():
    env = TrackingEnv(scenario=SHORT, randomize=RANDOMIZE)
    draws = []
    for seed in range(40):
        env.reset(seed=seed)
        e = env.episode
        draws.append((e.plant.M_h / SHORT.plant.M_h, e.sensors.delay, e.x0[0]))
    mass, delay, eps = np.array(draws).T
    assert 0.8 <= mass.min() < mass.max() <= 1.2
    assert set(delay) == {0, 1, 2}
    assert -0.1 <= eps.min() < 0 < eps.max() <= 0.1
    env.reset(seed=3)
    first = env.episode
    env.reset(seed=3)
    assert env.episode == first


#: The ideal plant (laned in the vector step) and, with rotor lags of 0 or 1 s drawn, a mix
#: of ideal and extended plants in one vector env.
NOMINAL_SHORT = dataclasses.replace(preset("nominal"), duration=1.0)
MIXED = {**RANDOMIZE, "extensions.rotor_lag": {"integers": [0, 1]}}


def test_episode_draws_are_the_generators_uint64_words():
    """``Core.draw`` reads raw words: the same as ``integers(0, 2**64, dtype=uint64)``."""
    from gymnasium.utils import seeding

    env = TrackingEnv(scenario=SHORT, randomize=RANDOMIZE)
    for seed in range(20):
        env.reset(seed=seed)
        rng, _ = seeding.np_random(seed)
        words = rng.integers(0, 2**64, size=1 + len(RANDOMIZE), dtype=np.uint64)
        assert env.episode.seed == int(words[0] >> np.uint64(1))


def test_an_episode_without_randomisation_is_the_base_with_its_seed():
    from heli3dof.gym.core import _with_seed
    from heli3dof.scenario import PRESETS, Scenario

    env = TrackingEnv(scenario="realistic")
    env.reset(seed=3)
    assert env.episode == dataclasses.replace(env.unwrapped._core.base, seed=env.episode.seed)
    assert not hasattr(Scenario, "__post_init__")  # what _with_seed skips
    for base in PRESETS.values():
        assert _with_seed(base, 12345) == dataclasses.replace(base, seed=12345)
        assert hash(_with_seed(base, 7)) == hash(dataclasses.replace(base, seed=7))


@pytest.mark.parametrize("parallel", [False, True])
@pytest.mark.parametrize(("scenario", "randomize", "N"),
                         [(SHORT, RANDOMIZE, 4), (NOMINAL_SHORT, MIXED, 19)])  # fmt: skip
def test_the_vector_env_equals_n_single_envs(parallel, scenario, randomize, N):
    """19 environments: a block of 16 lanes and one of 3 (``kernel.step``)."""
    kwargs = dict(scenario=scenario, randomize=randomize, action_mode="virtual")
    steps = 230  # two autoresets (episodes of 100 steps, or fewer when lost)
    vec = TrackingVectorEnv(N, parallel=parallel, **kwargs)
    sync = gym.vector.SyncVectorEnv([lambda: TrackingEnv(**kwargs) for _ in range(N)])
    rng = np.random.default_rng(0)
    got = [vec.reset(seed=11)[0]]
    want = [sync.reset(seed=11)[0]]
    dones = 0
    for _ in range(steps):
        a = rng.uniform(-0.3, 0.3, (N, 3))
        o, r, te, tr, _ = vec.step(a)
        got += [o, r, te, tr]
        o, r, te2, tr2, _ = sync.step(a)
        want += [o, r, te2, tr2]
        dones += int(np.sum(te | tr))
    assert dones >= 2 * N
    for x, y in zip(got, want, strict=True):
        np.testing.assert_array_equal(x, y)
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    if randomize is MIXED:
        lags = [e.extensions.rotor_lag for e in vec.episodes]
        assert 0.0 in lags and 1.0 in lags


def test_the_laned_plants_equal_the_scalar_stepper_bit_for_bit():
    """The vector env's plants on the ideal plant (blocks of SIMD lanes) against
    ``SteppablePlant`` (``stepper.advance``, ``plant.rk4_step``) fed the same forces."""
    N, scenario = 19, dataclasses.replace(preset("nominal"), x0=(-0.3, 0.0, 0.1, 0, 0, 0))
    vec = TrackingVectorEnv(N, scenario=scenario, action_mode="forces",
                            normalize_actions=False)  # fmt: skip
    obs, _ = vec.reset(seed=0)
    plants = [SteppablePlant(scenario) for _ in range(N)]
    for p in plants:
        p.reset()
    rng = np.random.default_rng(1)
    hover = 0.5 * scenario.plant.hover_thrust
    live, steps = np.ones(N, np.bool_), 0
    while live.any():
        forces = hover * rng.uniform(0.6, 1.5, (N, 2))
        obs, _, te, tr, _ = vec.step(forces)
        steps += 1
        for i in np.flatnonzero(live):
            y = plants[i].step(forces[i, 0] + forces[i, 1], forces[i, 0] - forces[i, 1])
            np.testing.assert_array_equal(vec._core.plants.z[i, :6], plants[i].x)
            np.testing.assert_array_equal(vec._core.plants.y[i], y)
            assert plants[i].done == (te[i] or tr[i])
            live[i] = not plants[i].done
    assert steps > 20


def test_make_vec_uses_the_compiled_vector_env_and_reset_mask():
    envs = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        scenario=SHORT)  # fmt: skip
    assert isinstance(envs.unwrapped, TrackingVectorEnv)
    obs, _ = envs.reset(seed=0)
    for _ in range(5):
        after, *_ = envs.step(np.zeros((3, 3)))
    mask = np.array([True, False, False])
    again, _ = envs.reset(seed=[0, None, None], options={"reset_mask": mask})
    np.testing.assert_array_equal(again[0], obs[0])
    np.testing.assert_array_equal(again[1:], after[1:])


def test_a_first_reset_must_reset_every_environment():
    # mypy found it: a masked first reset left environments without a generator, and the next
    # step's autoreset drew from None (an AttributeError deep in numpy)
    envs = TrackingVectorEnv(2, scenario=SHORT)
    with pytest.raises(ValueError, match=r"leaves environment\(s\) \[1\] never reset"):
        envs.reset(seed=0, options={"reset_mask": np.array([True, False])})
    obs, _ = envs.reset(seed=0)
    envs.step(np.zeros((2, 3)))
    again, _ = envs.reset(seed=[None, 1], options={"reset_mask": np.array([False, True])})
    np.testing.assert_array_equal(again[1], obs[1])


def test_the_residual_mode_refuses_a_scenario_with_a_python_controller():
    # found while typing the residual's controller: an AttributeError ('no attribute kernel')
    from examples.my_controller import PD

    scenario = dataclasses.replace(NOMINAL_SHORT, controller=PD())
    with pytest.raises(ConfigError, match="action_mode 'residual' needs a built-in controller"):
        TrackingEnv(scenario=scenario, action_mode="residual")
    TrackingEnv(scenario=scenario, action_mode="virtual").reset(seed=0)  # its autopilot: pid's


def test_options_are_checked_and_reset_cannot_change_the_spaces():
    with pytest.raises(ConfigError, match="unknown option"):
        TrackingEnv(scenery="nominal")
    with pytest.raises(ConfigError, match="action_mode"):
        TrackingEnv(action_mode="thrust")
    with pytest.raises(ConfigError, match="randomize"):
        TrackingEnv(randomize={"plant.M_h": {"uniform": [-1.0, 1.0]}})
    with pytest.raises(ConfigError, match="unknown reward weight"):
        TrackingEnv(reward_weights={"e_roll": 1.0})
    env = TrackingEnv(normalize_actions=False, action_mode="forces")
    env.reset(seed=0)
    with pytest.raises(ConfigError, match="spaces"):
        env.reset(options={"action_mode": "virtual"})
    with pytest.raises(ConfigError, match="action box"):  # Quanser's motors: other forces
        env.reset(options={"scenario": "quanser-nominal"})
    obs, _ = env.reset(options={"scenario": SHORT, "reward_weights": {"v1": 0.0}})
    assert obs in env.observation_space


def test_render_draws_an_rgb_frame():
    env = TrackingEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.3, 0.1, 0.0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame < 255).any()

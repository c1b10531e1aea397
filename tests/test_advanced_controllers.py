"""The comparative study's controllers (issue 23): backstepping, rbf-adaptive, nmpc.

Targets (nominal σ_e ≤ 0.05 with control kept, control kept on realistic), contracts (input
limits, explicit state, determinism) and cross-checks against the paper's law, the prior
model and the reference's own filter.
"""

from __future__ import annotations

import builtins
import dataclasses

import numpy as np
import pytest

from heli3dof.controllers import make_controller
from heli3dof.controllers.backstepping import BacksteppingController
from heli3dof.controllers.nmpc import NMPCController
from heli3dof.controllers.rbf_adaptive import CENTRES, NODES, RBFAdaptiveController, basis
from heli3dof.errors import ConfigError
from heli3dof.model.params import PLANT_PRESETS
from heli3dof.scenario import PRESETS

pytest.importorskip("casadi")

NEW = ("backstepping", "rbf-adaptive", "nmpc")


def run(preset, controller, **changes):
    return dataclasses.replace(PRESETS[preset], controller=controller, **changes).run()


@pytest.fixture(scope="module")
def nominal():
    return {name: run("nominal", make_controller(name)) for name in NEW}


@pytest.mark.parametrize("name", NEW)
def test_keeps_control_on_nominal_at_the_papers_table_2_level(nominal, name):
    r = nominal[name]
    assert r.success, r.message
    assert r.metrics()["sigma_e"] <= 0.05


@pytest.mark.parametrize("name", NEW)
def test_keeps_control_on_realistic(name):
    r = run("realistic", make_controller(name))
    assert r.success, r.message
    assert np.isfinite(r.metrics()["sigma_e"])


@pytest.mark.parametrize("name", NEW)
def test_input_limits_are_respected(nominal, name):
    r, c = nominal[name], make_controller(name)
    if name == "nmpc":  # on the forces: |u1|, |u2| ≤ limit; θ* is θ as measured
        assert np.abs(r.u).max() <= c.limit
        np.testing.assert_array_equal(r.signals["theta_star"], r.x[:, 2])
    else:  # through the autopilot: v1, v2, u2 clipped at ±limit, |θ*| within the pitch limit
        v = np.abs(np.c_[r.signals["v1"], r.signals["v2"], r.u[:, 1]])
        assert v.max() <= c.limit
        assert np.abs(r.signals["theta_star"]).max() <= c.pitch_limit
    assert set(np.unique(r.signals["saturated"])) <= {0.0, 1.0}


def test_nmpc_keeps_each_rotor_within_its_motor_limits():
    c = NMPCController(model="quanser", motor_limits=(-2.85, 2.85))
    r = run("quanser-nominal", c, duration=4.0)
    front, back = 0.5 * (r.u[:, 0] + r.u[:, 1]), 0.5 * (r.u[:, 0] - r.u[:, 1])
    assert min(front.min(), back.min()) >= -2.85 - 1e-6
    assert max(front.max(), back.max()) <= 2.85 + 1e-6
    assert r.signals["saturated"].any()  # the limits bind on this rig


@pytest.mark.parametrize("name", NEW)
def test_two_runs_are_equal_bit_for_bit(nominal, name):
    again = run("nominal", make_controller(name))
    np.testing.assert_array_equal(again.x, nominal[name].x)
    np.testing.assert_array_equal(again.u, nominal[name].u)


@pytest.mark.parametrize("name", NEW)
def test_state_is_explicit_two_steps_from_one_state_are_equal(name):
    c = make_controller(name)
    state = c.init(0.01)
    y, ref = np.array([0.1, -0.2, 0.05, 0.3, -0.1, 0.2]), np.array([0.2, 0.1, 0, 0, 0, 0])
    u, mid, _ = c.step(0.0, y, ref, state)  # advance once, so the state holds memory
    first = c.step(0.01, y * 0.9, ref, mid)
    second = c.step(0.01, y * 0.9, ref, mid)  # from the same state: the same output
    np.testing.assert_array_equal(first[0], second[0])
    np.testing.assert_array_equal(first[2], second[2])
    for a, b in zip(dataclasses.astuple(first[1]), dataclasses.astuple(second[1]), strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(np.asarray(u), np.asarray(first[0]))  # the state matters


def test_backstepping_without_its_additions_is_the_papers_law():
    # λ = k = 0, no floor, no pitch limit, no projection, no anti-windup: z2 = s, α̇ = θ̈_r,
    # u = ΥᵀP̂ − K s and the same forward-Euler adaptation as Eqs. 11-12 (cos from math here,
    # from vmath in the compiled law: equal to rounding).
    paper = make_controller("adaptive")
    bs = BacksteppingController(
        c1=paper.eta, c2=paper.K, k=(0.0,) * 3, lam=(0.0,) * 3, gamma=paper.gamma,
        p_min=(-np.inf,) * 4, pitch_limit=np.inf, min_v1=-np.inf, hold_when_saturated=False,
    )  # fmt: skip
    a, b = run("nominal", paper, duration=6.0), run("nominal", bs, duration=6.0)
    assert a.success and b.success
    np.testing.assert_allclose(b.x, a.x, atol=1e-9)
    np.testing.assert_allclose(b.signals["P_theta"], a.signals["P_theta"], atol=1e-9)


def test_rbf_without_learning_is_backstepping_on_its_prior():
    prior = PLANT_PRESETS["paper"].regressor_params()
    rbf = RBFAdaptiveController(gamma_w=(0.0,) * 3, feedforward_rate_limit=np.inf)
    bs = BacksteppingController(
        c1=rbf.c1, c2=rbf.c2, k=rbf.k, lam=rbf.lam, gamma=(0.0,) * 4, p_hat0=tuple(prior),
        p_min=(-np.inf,) * 4, pitch_limit=rbf.pitch_limit, min_v1=rbf.min_v1,
    )  # fmt: skip
    a, b = run("nominal", rbf, duration=5.0), run("nominal", bs, duration=5.0)
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    np.testing.assert_array_equal(a.signals["f_eps"], 0.0)


def test_rbf_basis_nodes():
    h = basis(CENTRES[5], 1.0)
    assert h.shape == (NODES,) and h[5] == 1.0 and h[-1] == 1.0
    assert np.all(h[:-1] <= 1.0) and np.all(h > 0)
    far = basis(np.array([50.0, 0, 0]), 1.0)
    np.testing.assert_allclose(far[:-1], 0.0, atol=1e-300)


def test_rbf_network_learns_a_constant_torque():
    # A persistent roll torque the prior does not know: the network's output (the bias node
    # most of all) takes it up and the roll error shrinks against the same law without it.
    from heli3dof.scenario import from_dict

    torque = {"torques": [{"axis": "eps", "value": -1.0, "start": 0.0}]}
    base = from_dict({"base": "nominal", "disturbances": torque, "duration": 12.0})
    learn = dataclasses.replace(base, controller=RBFAdaptiveController()).run()
    fixed = dataclasses.replace(base, controller=RBFAdaptiveController(gamma_w=(0, 0, 0))).run()
    e_learn = learn.metrics()["sigma_e_eps"]
    assert learn.success and e_learn < 0.5 * fixed.metrics()["sigma_e_eps"]
    # f̂ estimates f = τ/L_a of a ẍ = u + b cos ε + f (σ-modification leaves it short of it).
    f_true = -1.0 / PLANT_PRESETS["paper"].L_a
    assert 0.7 * f_true > learn.signals["f_eps"][-100:].mean() > 1.1 * f_true


def test_nmpc_preview_is_the_references_own_prefilter():
    # Between two steps the paper's reference is ω²/(s+ω)² of a constant: the preview from
    # one row (r, ṙ, r̈) is its future exactly.
    ref = PRESETS["nominal"].reference
    c, dt, t0 = NMPCController(), 0.01, 1.3  # after the yaw step at 1 s, before 2.5 s
    rows = c.preview_rows(ref.sample(np.array([t0]))[0], dt)
    tau = np.cumsum(c.durations(dt))
    keep = t0 + tau < 2.5
    future = ref.sample(t0 + tau[keep])
    np.testing.assert_allclose(rows[keep], future[:, :4], atol=1e-9)


def test_nmpc_prediction_is_the_plant_when_the_model_is_the_plant():
    # Design model = simulated plant, no offset: the one-sample prediction the offset
    # estimate compares against is the next state up to RK4 (1 step vs the engine's 10).
    c = NMPCController(offset_gain=0.0)
    state, r = c.init(0.01), run("nominal", NMPCController(offset_gain=0.0), duration=2.0)
    for k in range(150):
        _, state, _ = c.step(r.t[k], r.x[k], r.ref[k], state)
        np.testing.assert_allclose(state.predicted, r.x[k + 1], atol=1e-6)


def test_nmpc_bad_configuration_names_the_key():
    for kw, key in ((dict(horizon=1), "horizon"), (dict(motor_limits=(2, 1)), "motor_limits"),
                    (dict(qp_solver="cplex"), "qp_solver"), (dict(q=(1, 2)), "q")):  # fmt: skip
        with pytest.raises(ConfigError, match=key):
            NMPCController(**kw)
    with pytest.raises(ConfigError, match="p_min"):
        BacksteppingController(p_min=(1.0,) * 4, p_max=(0.0,) * 4)
    with pytest.raises(ConfigError, match="model"):
        RBFAdaptiveController(model="moon")


def test_nmpc_without_casadi_is_a_one_line_error_naming_the_extra(monkeypatch):
    from heli3dof.controllers import nmpc

    real = builtins.__import__

    def no_casadi(name, *args, **kwargs):
        if name == "casadi":
            raise ImportError("no casadi")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_casadi)
    nmpc._solver.cache_clear()
    with pytest.raises(ConfigError, match=r"heli3dof\[nmpc\]"):
        NMPCController(horizon=7).init(0.01)

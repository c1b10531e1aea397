"""heli3dof excite / identify: the fit against plants it never saw, cross-checks with the
engine, the plant file as adaptive-lab's prior, and bad input."""

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

import heli3dof
from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.controllers.prior import read_prior
from heli3dof.errors import ConfigError, Heli3dofWarning
from heli3dof.identification.excite import excitation
from heli3dof.identification.fit import AXES
from heli3dof.identification.records import read_record
from heli3dof.identification.result import plant_of
from heli3dof.model.params import HeliParams, quanser_params
from heli3dof.scenario import load, preset, scenario_toml
from heli3dof.scenario.presets import LAB_SENSORS, QUANSER_EXTENSIONS

#: The draws of the targets test, fixed before looking at any result.
RIG_SEED = 21_2026
MOTORS_TOTAL = 2 * 0.1188 * 24.0  # Quanser: two motors of K_f · 24 V [N]


def draw_rigs(n=5, seed=RIG_SEED):
    """Rigs within ±30 % of the Quanser preset (each mass, length and inertia by its own
    factor), viscous and Coulomb friction 0.5–2× the lab values per axis, rotor lag 20–60 ms,
    the Quanser motors, stops and encoders, noise and delay as in ``realistic``. A draw is
    kept if it hovers with 15–60 % of its motors' total thrust (a counterweighted arm; the
    rule is part of the draw, fixed with the seed)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    q = quanser_params()
    sensors = dataclasses.replace(LAB_SENSORS, noise_std=(5e-4, 5e-4, 5e-4))
    rigs = []
    while len(rigs) < n:
        f = rng.uniform(0.7, 1.3, 8)
        plant = HeliParams(M_h=q.M_h * f[0], M_w=q.M_w * f[1], L_a=q.L_a * f[2],
                           L_w=q.L_w * f[3], L_h=q.L_h * f[4], J_eps=q.J_eps * f[5],
                           J_psi=q.J_psi * f[6], J_theta=q.J_theta * f[7])  # fmt: skip
        ext = dataclasses.replace(
            QUANSER_EXTENSIONS,
            viscous=tuple(np.array(QUANSER_EXTENSIONS.viscous) * rng.uniform(0.5, 2.0, 3)),
            coulomb=tuple(np.array(QUANSER_EXTENSIONS.coulomb) * rng.uniform(0.5, 2.0, 3)),
            rotor_lag=float(rng.uniform(0.02, 0.06)),
        )
        if 0.15 * MOTORS_TOTAL <= plant.hover_thrust <= 0.6 * MOTORS_TOTAL:
            rigs.append((plant, ext, sensors))
    return rigs


def truth(plant, ext):
    """The identifiable parameters of a rig, in the fit's order (``LAB_NAMES``)."""
    lever = np.array([plant.L_a, plant.L_a, plant.L_h])
    return np.concatenate([plant.regressor_params(), np.array(ext.viscous) / lever,
                           np.array(ext.coulomb) / lever, [ext.rotor_lag]])  # fmt: skip


def plant_file(path, plant, lag, delay):
    lines = ["[plant]", *(f"{k} = {float(getattr(plant, k))!r}"
                          for k in ("M_h", "M_w", "L_a", "L_w", "L_h", "g", "J_eps", "J_psi",
                                    "J_theta")),
             "[extensions]", f"rotor_lag = {lag!r}", "[sensors]", f"delay = {delay}"]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture(scope="module")
def experiment():
    """One excitation experiment, designed for the nominal Quanser rig (the lab knows its
    rig's family, not its parameters)."""
    return excitation(preset("quanser-nominal"), duration=60.0, seed=1)


@pytest.mark.slow
def test_targets_on_rigs_it_never_saw(experiment, tmp_path):
    """From one 60 s excite run each of 5 drawn rigs: lumped parameters within 3 %, viscous
    friction and rotor lag within 20 %, held-out fit ≥ 90 % per axis, 95 % intervals that
    cover the truth for ≥ 90 % of the parameters; adaptive-lab keeps control on each rig with
    the identified, the true and the nominal prior, and with the identified prior its σ_e is
    within 1.2× of the true prior's and no worse than the nominal prior's (the table of
    docs/identify.md: ``python tools/identify_rigs.py``)."""
    covered, total, rows = 0, 0, []
    for i, (plant, ext, sensors) in enumerate(draw_rigs()):
        run = dataclasses.replace(experiment, plant=plant, extensions=ext, sensors=sensors,
                                  seed=100 + i).run()  # fmt: skip
        assert run.success, run.message
        csv = run.to_csv(tmp_path / f"rig{i}.csv")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Heli3dofWarning)
            ident = heli3dof.identify(csv, model="lab", holdout=0.3)
        true = truth(plant, ext)
        est = np.array([p["estimate"] for p in ident.parameters.values()])
        err = (est - true) / true
        assert np.all(np.abs(err[:4]) < 0.03), (i, err[:4])
        assert np.all(np.abs(err[4:7]) < 0.20), (i, err[4:7])
        assert abs(err[10]) < 0.20, (i, err[10])
        assert ident.delay == sensors.delay, (i, ident.delay, sensors.delay)
        assert min(ident.outcome.fit_holdout.values()) >= 90.0, ident.outcome.fit_holdout
        for value, p in zip(true, ident.parameters.values(), strict=True):
            covered += p["low"] <= value <= p["high"]
            total += 1
        # adaptive-lab on the rig (the paper's reference, 20 s) with three priors
        prior = ident.write(tmp_path / f"id{i}")[0]
        true_prior = plant_file(tmp_path / f"true{i}.toml", plant, ext.rotor_lag, sensors.delay)
        rig = dataclasses.replace(preset("quanser-nominal"), plant=plant, extensions=ext,
                                  sensors=sensors, seed=i)  # fmt: skip
        sigma = {}
        for label, gains in (("identified", {"prior": str(prior)}),
                             ("true", {"prior": true_prior}), ("nominal", {})):  # fmt: skip
            c = make_controller("adaptive-lab-quanser", **gains)
            result = dataclasses.replace(rig, controller=c).run()
            assert result.success, (i, label, result.message)
            sigma[label] = result.metrics()["sigma_e"]
        rows.append(sigma)
        assert sigma["identified"] <= 1.2 * sigma["true"], (i, sigma)
        assert sigma["identified"] <= sigma["nominal"], (i, sigma)
    assert covered >= 0.9 * total, (covered, total, rows)


def _ideal_run(duration=30.0):
    """The ideal plant (Eq. 1, exact sensors) under adaptive-lab, exciting."""
    s = dataclasses.replace(preset("excitation"), duration=duration,
                            controller=make_controller("adaptive-lab"))  # fmt: skip
    result = s.run()
    assert result.success, result.message
    return result


def test_ideal_plant_recovered_exactly_from_the_engine():
    """Cross-check of the fit's plant (model.extensions' RK4 at one substep) with the
    engine's (plant.rk4_step at ten): noise-free Eq. 1 data give the lumped parameters to
    1e-4 and fits above 99.9 %; the record has no y_* columns, so eps, psi, theta are read."""
    result = _ideal_run()
    assert "y_eps" not in result.signals
    ident = heli3dof.identify(result, model="ideal", holdout=0.3, delay=0)
    est = np.array([p["estimate"] for p in ident.parameters.values()])
    true = HeliParams().regressor_params()
    assert np.max(np.abs(est / true - 1)) < 1e-4
    assert min(ident.outcome.fit_holdout.values()) > 99.9
    assert ident.outcome.delay == 0


def test_plant_file_fixes_lengths_not_dynamics(tmp_path):
    """Only ratios are identified: two plant files with different lengths carry the same
    lumped parameters (hence the same dynamics), and the file reads back as a prior."""
    lumped = np.array([1.38, -1.77, 1.44, 0.204])
    for lengths in ((0.66, 0.47, 0.18), (1.0, 0.3, 0.25)):
        p = plant_of(lumped, lengths)
        np.testing.assert_allclose(p.regressor_params(), lumped, rtol=1e-12)
        assert (p.L_a, p.L_w, p.L_h) == lengths and p.M_h > 0 and p.M_w > 0


def test_prior_file_is_the_preset_prior(tmp_path):
    """adaptive-lab with a plant file holding the Quanser preset (lag 0.03 s, delay 1) is
    adaptive-lab-quanser exactly (same kernel vectors); a lag set apart from the file's is
    an error naming both, and the option reaches --set and scenario files."""
    path = plant_file(tmp_path / "q.toml", quanser_params(), 0.03, 1)
    assert read_prior(path).plant == quanser_params()
    a = make_controller("adaptive-lab-quanser").kernel(0.01)
    b = make_controller("adaptive-lab-quanser", prior=path).kernel(0.01)
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    other = plant_file(tmp_path / "lag.toml", quanser_params(), 0.05, 2)
    c = make_controller("adaptive-lab-quanser", prior=other)
    assert (c.rotor_lag_prior, c.delay_prior) == (0.05, 2)
    with pytest.raises(ConfigError, match="rotor_lag_prior"):
        make_controller("adaptive-lab-quanser", prior=other, rotor_lag_prior=0.04)
    with pytest.raises(ConfigError, match="does not exist"):
        make_controller("adaptive-lab", prior=str(tmp_path / "none.toml"))
    (tmp_path / "bad.toml").write_text("[plant]\nJ_eps = -1\n")
    with pytest.raises(ConfigError, match="J_eps"):
        make_controller("adaptive-lab", prior=str(tmp_path / "bad.toml"))
    from heli3dof.scenario.paths import override

    s = dataclasses.replace(preset("quanser-nominal"),
                            controller=make_controller("adaptive-lab-quanser"))  # fmt: skip
    s = override(s, [f"controller.prior={path}"])
    assert s.controller.nominal == quanser_params()
    back = scenario_toml(s)
    (tmp_path / "s.toml").write_text(back)
    assert load(tmp_path / "s.toml").controller == s.controller


@pytest.mark.parametrize("base", ["realistic", "quanser-nominal"])
def test_excite_keeps_control(base, tmp_path):
    """``heli3dof excite`` writes a scenario file that reads back and keeps control on its
    rig within the stops, with every axis moving."""
    out = tmp_path / "exp.toml"
    assert main(["excite", base, "--seed", "3", "--out", str(out)]) == 0
    scenario = load(out)
    result = scenario.run()
    assert result.success, result.message
    stops = scenario.extensions
    assert np.max(np.abs(result.x[:, 0])) < stops.roll_stops[1]
    assert np.max(np.abs(result.x[:, 2])) < stops.pitch_stops[1]
    assert np.all(np.ptp(result.x[:, :3], axis=0) > 0.2)
    assert scenario.duration == 60.0


# ---------------------------------------------------------------- bad input


def _write(path, cols, data):
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="")
    return path


@pytest.fixture(scope="module")
def short_record(tmp_path_factory):
    """A 20 s ideal-plant record (t, eps, psi, theta, u1, u2)."""
    r = _ideal_run(20.0)
    cols, data = r.table()
    keep = [cols.index(c) for c in ("t", "eps", "psi", "theta", "u1", "u2")]
    return ["t", "eps", "psi", "theta", "u1", "u2"], data[:, keep]


def test_missing_columns_one_line_error(tmp_path, capsys):
    path = _write(tmp_path / "a.csv", ["t", "eps", "psi", "u1"], np.zeros((20, 4)))
    with pytest.raises(ConfigError, match=r"lacks column\(s\) \['theta', 'u2'\]"):
        read_record(path)
    assert main(["identify", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("heli3dof: error: record")


def test_different_sample_rates(tmp_path, short_record):
    cols, data = short_record
    a = _write(tmp_path / "a.csv", cols, data)
    slow = data[::2].copy()
    b = _write(tmp_path / "b.csv", cols, slow)
    with pytest.raises(ConfigError, match="different sample rates"):
        heli3dof.identify([a, b], model="ideal")


def test_constant_inputs_name_the_unidentifiable(tmp_path):
    t = np.arange(500) * 0.01
    data = np.column_stack([t, np.full(500, -0.4), np.zeros(500), np.zeros(500),
                            np.full(500, 1.0), np.zeros(500)])  # fmt: skip
    path = _write(tmp_path / "c.csv", ["t", "eps", "psi", "theta", "u1", "u2"], data)
    with pytest.raises(ConfigError, match=r"\['P_eps_J', 'P_theta', 'P_psi'\]"):
        heli3dof.identify(path, model="lab")


def test_lost_control_used_up_to_the_loss(tmp_path, short_record):
    """A record that ends with the pitch on its stop while u2 winds up is fitted up to the
    loss, and the warning says so."""
    cols, data = short_record
    n, extra = data.shape[0], 150
    tail = np.repeat(data[-1:], extra, axis=0)
    tail[:, 0] = data[-1, 0] + 0.01 * np.arange(1, extra + 1)
    tail[:, 3] = max(data[:, 3].max(), 0.0) + 0.05  # the pitch held beyond where it went
    tail[:, 5] = data[-1, 5] + np.linspace(0, 12.0, extra)  # u2 winding up
    path = _write(tmp_path / "lost.csv", cols, np.vstack([data, tail]))
    with pytest.warns(Heli3dofWarning, match=r"lost control at t = 20\.0"):
        ident = heli3dof.identify(path, model="ideal", delay=0, holdout=0.2)
    assert ident.outcome.samples["train"] + ident.outcome.samples["holdout"] < n
    est = np.array([p["estimate"] for p in ident.parameters.values()])
    np.testing.assert_allclose(est, HeliParams().regressor_params(), rtol=1e-3)


def test_nan_and_gaps_are_said_and_fitted_around(tmp_path, short_record):
    cols, data = short_record
    data = data.copy()
    data[700, 1] = np.nan
    data = np.delete(data, np.arange(1200, 1210), axis=0)  # a 0.1 s gap in t
    path = _write(tmp_path / "holes.csv", cols, data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", Heli3dofWarning)
        ident = heli3dof.identify(path, model="ideal", delay=0, holdout=0.2)
    said = " ".join(str(w.message) for w in caught)
    assert "row(s) with NaN" in said and "gap(s) in t" in said
    est = np.array([p["estimate"] for p in ident.parameters.values()])
    np.testing.assert_allclose(est, HeliParams().regressor_params(), rtol=1e-3)


def test_cli_writes_the_plant_file_and_json(tmp_path, short_record, capsys):
    cols, data = short_record
    path = _write(tmp_path / "r.csv", cols, data)
    out = tmp_path / "id"
    code = main(["identify", str(path), "--model", "ideal", "--delay", "0", "--out", str(out),
                 "--json"])  # fmt: skip
    assert code == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(doc["parameters"]) == {"P_eps_J", "P_eps_G", "P_psi", "P_theta"}
    for p in doc["parameters"].values():
        assert p["low"] <= p["estimate"] <= p["high"]
    assert set(doc["fit_holdout"]) == set(AXES)
    assert len(doc["correlation"]["matrix"]) == 4
    prior = read_prior(out / "plant.toml")
    np.testing.assert_allclose(prior.plant.regressor_params(),
                               [doc["parameters"][k]["estimate"] for k in doc["parameters"]],
                               rtol=1e-12)  # fmt: skip
    assert prior.delay == 0 and (out / "identify.png").stat().st_size > 0
    assert math.isfinite(doc["seconds"])


@pytest.mark.slow
def test_the_documented_loop_from_the_command_line(tmp_path, capsys):
    # docs/identify.md's loop on a rig unlike the preset (heavier body, longer arm): excite
    # -> run -> identify -> adaptive-lab with the fitted prior, every step through `main`.
    rig = tmp_path / "rig.toml"
    rig.write_text('base = "quanser-nominal"\nname = "my-rig"\n[plant]\nM_h = 1.55\nL_a = 0.70\n')
    exp, run_dir, ident = tmp_path / "exp.toml", tmp_path / "run", tmp_path / "id"
    assert main(["excite", str(rig), "--seed", "1", "--out", str(exp)]) == 0
    assert main(["run", str(exp), "--out", str(run_dir)]) == 0
    (record,) = run_dir.glob("*.csv")
    capsys.readouterr()
    assert main(["identify", str(record), "--out", str(ident), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    plant = load(rig).plant
    lumped = [doc["parameters"][k]["estimate"] for k in ("P_eps_J", "P_eps_G", "P_psi", "P_theta")]
    np.testing.assert_allclose(lumped, plant.regressor_params(), rtol=0.03)
    assert min(doc["fit_holdout"].values()) >= 90.0
    sigma = {}
    for label, extra in (("identified", ["--set", f"controller.prior={ident / 'plant.toml'}"]),
                         ("nominal", [])):  # fmt: skip
        code = main(["run", str(rig), "--controller", "adaptive-lab-quanser", *extra, "--json"])
        out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert code == 0 and out["success"], (label, out["message"])
        sigma[label] = out["sigma_e"]
    assert sigma["identified"] <= sigma["nominal"], sigma

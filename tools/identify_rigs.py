"""The numbers of docs/identify.md: identify the five rigs of tests/test_identify.py (drawn
within ±30 % of the Quanser preset) from one 60 s excite run each, and run adaptive-lab on
each with the identified, the true and the Quanser nominal prior.

    python tools/identify_rigs.py
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_identify import draw_rigs, plant_file, truth  # noqa: E402

import heli3dof  # noqa: E402
from heli3dof.controllers import make_controller  # noqa: E402
from heli3dof.errors import Heli3dofWarning  # noqa: E402
from heli3dof.identification.excite import excitation  # noqa: E402
from heli3dof.scenario import preset  # noqa: E402


def main() -> None:
    experiment = excitation(preset("quanser-nominal"), duration=60.0, seed=1)
    out = Path(tempfile.mkdtemp(prefix="identify-rigs-"))
    covered = total = 0
    print(
        "| rig | lumped max err % | viscous err % (ε, ψ, θ) | lag true → fit [ms] | "
        "held-out fit % (ε, ψ, θ) | fit time [s] | σ_e identified | σ_e true | σ_e nominal |"
    )
    print("|---|---:|---|---|---|---:|---:|---:|---:|")
    for i, (plant, ext, sensors) in enumerate(draw_rigs()):
        run = dataclasses.replace(experiment, plant=plant, extensions=ext, sensors=sensors,
                                  seed=100 + i).run()  # fmt: skip
        csv = run.to_csv(out / f"rig{i}.csv")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Heli3dofWarning)
            ident = heli3dof.identify(csv, model="lab", holdout=0.3)
        true = truth(plant, ext)
        est = np.array([p["estimate"] for p in ident.parameters.values()])
        err = 100 * (est - true) / true
        for value, p in zip(true, ident.parameters.values(), strict=True):
            covered += p["low"] <= value <= p["high"]
            total += 1
        prior = ident.write(out / f"id{i}")[0]
        true_prior = plant_file(out / f"true{i}.toml", plant, ext.rotor_lag, sensors.delay)
        rig = dataclasses.replace(preset("quanser-nominal"), plant=plant, extensions=ext,
                                  sensors=sensors, seed=i)  # fmt: skip
        sigma = []
        for gains in ({"prior": str(prior)}, {"prior": true_prior}, {}):
            result = dataclasses.replace(rig, controller=make_controller(
                "adaptive-lab-quanser", **gains)).run()  # fmt: skip
            sigma.append(f"{result.metrics()['sigma_e']:.4f}" + ("" if result.success else " LOST"))
        fits = ident.outcome.fit_holdout
        print(
            f"| {i} | {np.max(np.abs(err[:4])):.2f} | "
            + ", ".join(f"{e:+.1f}" for e in err[4:7])
            + f" | {1e3 * ext.rotor_lag:.1f} → {1e3 * est[10]:.1f} | "
            + ", ".join(f"{fits[a]:.1f}" for a in ("eps", "psi", "theta"))
            + f" | {ident.outcome.seconds:.1f} | "
            + " | ".join(sigma)
            + " |"
        )
    print(
        f"\n95 % intervals covering the truth: {covered} of {total} ({100 * covered / total:.0f} %)"
    )


if __name__ == "__main__":
    main()

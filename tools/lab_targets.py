"""The lab targets for a controller: each lab preset against its ideal twin.

    python tools/lab_targets.py [controller-name] [key=value ...]   (values in TOML syntax)

A run keeps control by the engine's rule (``sim.engine.Limits``: bounds, tracking errors
within π/2, at most 1 s on a joint stop). The targets: kept control, σ_e ≤ lqr's and ≤ 2 ×
the ideal twin's, control variation Σ|Δv1| + |Δv2| + |Δu2| ≤ 2 × lqr's.
"""

from __future__ import annotations

import dataclasses
import sys
import tomllib

from heli3dof.controllers import make_controller
from heli3dof.scenario import PRESETS
from heli3dof.studies.realism import ideal_twin

LAB = {"realistic": "adaptive-lab", "quanser-nominal": "adaptive-lab-quanser"}


def evaluate(scenario, controller) -> dict:
    run = dataclasses.replace(scenario, controller=controller)
    result = run.run()
    m = result.metrics(run.events())
    why = "" if result.success else result.message
    return {"kept": result.success, "why": why, "sigma_e": m["sigma_e"],
            "control_variation": m["control_variation"],
            "actuator_saturation": m["actuator_saturation"],
            "saturation_fraction": m["saturation_fraction"],
            "sigma_e_eps": m["sigma_e_eps"], "sigma_e_psi": m["sigma_e_psi"],
            "sigma_e_theta": m["sigma_e_theta"], "result": result}  # fmt: skip


def lab_row(preset: str, controller) -> dict:
    """A lab preset and its ideal twin for ``controller``."""
    scenario = PRESETS[preset]
    real = evaluate(scenario, controller)
    ideal = evaluate(ideal_twin(scenario), controller)
    return {"preset": preset, **{k: v for k, v in real.items() if k != "result"},
            "ideal_kept": ideal["kept"], "sigma_e_ideal": ideal["sigma_e"],
            "ratio": real["sigma_e"] / ideal["sigma_e"]}  # fmt: skip


def main(argv):
    name = argv[0] if argv else None
    changes = {}
    for item in argv[1:]:
        key, value = item.split("=", 1)
        changes[key] = tomllib.loads(f"v = {value}")["v"]
    for preset, default in LAB.items():
        row = lab_row(preset, make_controller(name or default, **changes))
        lqr = evaluate(PRESETS[preset], make_controller("lqr"))
        print(
            f"{preset:16s} kept={row['kept']!s:5s} σ_e={row['sigma_e']:.4g} "
            f"(ε {row['sigma_e_eps']:.3g} ψ {row['sigma_e_psi']:.3g} θ {row['sigma_e_theta']:.3g}) "
            f"ideal={row['sigma_e_ideal']:.4g} ratio={row['ratio']:.2f} "
            f"motors={100 * row['actuator_saturation']:.1f}% "
            f"alloc={100 * row['saturation_fraction']:.1f}% "
            f"variation={row['control_variation']:.0f} N "
            f"({row['control_variation'] / lqr['control_variation']:.2f}× lqr's; lqr σ_e "
            f"{lqr['sigma_e']:.4g}) "
            f"{row['why']}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])

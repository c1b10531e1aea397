"""The lab controller (``adaptive-lab``) on the lab plants: its targets, what each of its
ingredients contributes (one removed at a time) and its cost on the paper's experiments.

A user of ``adaptive-lab`` sets the prior of their plant family (``model``); on each lab
preset the study runs the matching one (``LAB_PRIOR``), and the degradation table of
``realism`` also shows the mismatched prior."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from ..controllers import make_controller
from ..scenario import PAPER_PRESETS, PRESETS
from ..sim.result import SimResult
from .compare import DEFAULT_CONTROLLERS
from .realism import REALISTIC_PRESETS, _row

#: The controllers of the lab-plant table.
LAB_CONTROLLERS = (*DEFAULT_CONTROLLERS, "lqr-kalman", "adaptive-lab", "adaptive-lab-quanser")
#: The adaptive-lab configuration a user of each lab preset would run (its plant family).
LAB_PRIOR = {"realistic": "adaptive-lab", "quanser-nominal": "adaptive-lab-quanser"}
#: Targets: σ_e within this factor of the ideal twin's, and motors clipped in at most this
#: fraction of the samples.
IDEAL_FACTOR = 2.0
MOTOR_CLIP = 0.10
#: ... and control variation Σ|Δv1| + |Δv2| + |Δu2| at most this factor of lqr's (what wears
#: a real rig's motors and excites its structure).
VARIATION_FACTOR = 2.0
#: One ingredient of adaptive-lab removed at a time (its options set to the "off" value).
ABLATIONS: dict[str, dict[str, Any]] = {
    "rates from the sensor stage, not the estimator": {"use_estimate": False},
    "no lag-aware pitch prediction (horizon 0)": {"pitch_horizon": 0.0},
    "no thrust and tilt reserves": {"tilt_reserve": 0.0, "thrust_reserve": 0.0},
    "elevation strictly first (no pitch share)": {"pitch_priority": 0.0},
    "no θ* rate limit": {"theta_star_rate": math.inf},
    "no minimum tilt (θ_min = 0)": {"min_tilt": 0.0},
    "no adaptation pause": {"pause_when_saturated": False},
    "no yaw-feedforward jerk limit": {"feedforward_rate_limit": math.inf},
    "thrust floor at 10 % of hover": {"min_v1_fraction": 0.1},
    "no projection (box 1e-3 … 1e3 × prior)": {"p_box": (1e-3, 1e3)},
    "no adaptation (Γ = 0)": {"gamma": (0.0, 0.0, 0.0, 0.0)},
    "P̂(0) = 0 as in the paper": {"p_hat0": (0.0, 0.0, 0.0, 0.0)},
}


@dataclass(frozen=True)
class LabStudy:
    """The targets per lab preset (numbers and whether each holds), the ablation rows, the
    paper experiments' rows and the run drawn as the section's figure."""

    targets: dict[str, dict]
    ablation: list[dict]
    paper: list[dict]
    figure: SimResult


def targets(rows: list[dict]) -> dict[str, dict]:
    """Per lab preset, from the degradation rows: adaptive-lab (its prior) kept control on it
    and on its ideal twin, σ_e ≤ IDEAL_FACTOR × the twin's, σ_e ≤ lqr's, motors clipped in
    ≤ MOTOR_CLIP of the samples, control variation ≤ VARIATION_FACTOR × lqr's."""
    by = {(r["scenario"], r["controller"]): r for r in rows}
    out = {}
    for preset, name in LAB_PRIOR.items():
        r, lqr = by[(preset, name)], by[(preset, "lqr")]
        out[preset] = {
            "controller": name, "sigma_e": r["sigma_e"], "sigma_e_ideal": r["sigma_e_ideal"],
            "sigma_e_lqr": lqr["sigma_e"], "motors": r["actuator_saturation"],
            "allocation": r["saturation_fraction"], "stop_time": r["stop_time"],
            "kept": bool(r["success"] and r["ideal_success"]),
            "ideal_ok": r["sigma_e"] <= IDEAL_FACTOR * r["sigma_e_ideal"],
            "lqr_ok": r["sigma_e"] <= lqr["sigma_e"],
            "motors_ok": r["actuator_saturation"] <= MOTOR_CLIP,
            "variation": r["control_variation"], "variation_lqr": lqr["control_variation"],
            "variation_ok": r["control_variation"] <= VARIATION_FACTOR * lqr["control_variation"],
        }  # fmt: skip
    return out


def run_lab(rows: list[dict]) -> LabStudy:
    """The study, given ``realism.degradation`` rows that include every LAB_PRIOR controller
    and lqr on REALISTIC_PRESETS."""
    ablation = []
    for label, change in ABLATIONS.items():
        row: dict[str, Any] = {"change": label}
        for preset in REALISTIC_PRESETS:
            run = dataclasses.replace(
                PRESETS[preset], controller=make_controller(LAB_PRIOR[preset], **change)
            )
            row[preset] = _row(run)
        ablation.append(row)
    paper = []
    for name, scenario in PAPER_PRESETS.items():
        run = dataclasses.replace(scenario, controller=make_controller("adaptive-lab"))
        paper.append({"experiment": name, **_row(run)})
    shown = dataclasses.replace(
        PRESETS["quanser-nominal"], controller=make_controller(LAB_PRIOR["quanser-nominal"])
    )
    return LabStudy(targets(rows), ablation, paper, shown.run())

"""Section "The lab plant" (not in the paper): every controller on the realistic presets
beside their ideal twins, the lab controller's targets, figure, ablation and cost on the
paper's experiments, and each effect of the lab plant alone."""

from __future__ import annotations

import dataclasses

from ...scenario import PRESETS
from ..context import ReportContext
from ..tables import fmt, markdown_table, measured, pct
from .figures import LAB_FIGURE

TITLE = "The lab plant (not in the paper)"


def _outcome(row: dict) -> str:
    return fmt(row["sigma_e"], 3) if row["success"] else f"lost ({row['message']})"


def render(ctx: ReportContext) -> str:
    study = ctx.data.realistic
    if study is None:
        return "Not run."

    names = study["controllers"]
    lines = [
        "What a laboratory helicopter adds to Eq. 1 (`heli3dof.model.extensions`, "
        "`heli3dof.model.sensors`): viscous and Coulomb friction, first-order rotor lag, motor "
        "voltage limits, joint stops on roll and pitch, the gyroscopic terms of a rotating "
        "arm; encoders, noise, delay, and rates estimated from the measured angles. The "
        "presets:",
        "",
    ]
    for preset in dict.fromkeys(r["scenario"] for r in study["degradation"]):
        sc = PRESETS[preset]
        lines.append(f"- `{preset}`: {sc.description}; extensions {_options(sc.extensions)}; "
                     f"sensors {_options(sc.sensors)}.")  # fmt: skip
    lines += [
        "",
        "Each controller with its default gains on the realistic presets and on their ideal "
        "twins (the same scenario with every extension and sensor effect off). All but the "
        "lab controllers were designed (where at all) on the ideal plant; `adaptive-lab` "
        "carries the Table 1 prior (±10 N per rotor), `adaptive-lab-quanser` the Quanser "
        "prior (±2.85 N per rotor), each also shown on the other family's plant; `lqr` is "
        'designed on Table 1 (`model = "paper"`), `lqr-kalman` is the same LQR on rates '
        "from its own Kalman filter. A run resting on a joint stop for more than the limit's "
        "time has lost control; *at stops* is the time it rested there.",
        "",
    ]
    table = [
        [r["scenario"], r["controller"], fmt(r["success"]) if r["success"]
         else f"no ({r['message']})", measured(r, "sigma_e", 3),
         fmt(r["sigma_e_ideal"]) if r["ideal_success"] else "lost", fmt(r["degradation"]),
         pct(r["saturation_fraction"]), pct(r["actuator_saturation"]),
         f"{fmt(r['stop_time'])} s"]
        for r in study["degradation"]
    ]  # fmt: skip
    head = ["scenario", "controller", "kept control", "σ_e", "σ_e ideal", "σ_e / ideal",
            "controller saturated", "motors clipped", "at stops"]  # fmt: skip
    lines.append(markdown_table(head, table))
    lines += ["", *_lab(ctx, study["lab"])]
    lines += [
        "",
        "Each effect of the `realistic` preset alone on the `nominal` experiment, and the "
        "two other rate estimators in place of its differenced rates (σ_e, or when control "
        "was lost):",
        "",
    ]
    effects = study["effects"]
    by_effect: dict[str, dict[str, dict]] = {}
    for r in effects:
        by_effect.setdefault(r["effect"], {})[r["controller"]] = r
    lines.append(markdown_table(["effect", *names], [
        [effect, *(_outcome(rows[n]) for n in names)] for effect, rows in by_effect.items()
    ]))  # fmt: skip
    broken = {
        effect: [n for n in names if not rows[n]["success"]] for effect, rows in by_effect.items()
    }
    lines += [""] + [
        f"- {effect} alone loses control with: {', '.join(lost)}."
        for effect, lost in broken.items() if lost
    ]  # fmt: skip
    return "\n".join(lines)


def _lab(ctx: ReportContext, lab) -> list[str]:
    """The lab controller: targets, figure, ablation, the paper's experiments."""
    from ...studies.lab import IDEAL_FACTOR, MOTOR_CLIP, VARIATION_FACTOR

    def verdict(ok: bool) -> str:
        return "holds" if ok else "**does not hold**"

    lines = [
        "**The lab controller.** `adaptive-lab` keeps the paper's structure (inverse-model "
        "adaptation with the Lyapunov-based update of Eq. 12 through the autopilot of "
        "Eqs. 5–6) and adds a Kalman estimate of the state that knows the commanded rotor "
        "forces through its prior, with rotor-lag and delay priors (in place of the sensor "
        "stage's differenced rates), a pitch loop on the state predicted one rotor lag ahead, "
        "a per-motor thrust allocation (the pitch's share first, then elevation), θ* shaped "
        "to what the motors and the pitch can follow, adaptation paused per axis while its "
        "input is not realised, and projection (`heli3dof.controllers.adaptive_lab`). Its "
        "targets, each preset with the prior of its plant family:",
        "",
    ]
    rows = []
    for preset, m in lab.targets.items():
        rows += [
            [preset, m["controller"], "kept control (and on the ideal twin)",
             "yes" if m["kept"] else "no", verdict(m["kept"])],
            [preset, m["controller"], f"σ_e ≤ {IDEAL_FACTOR:g} × the ideal twin's",
             f"{fmt(m['sigma_e'])} vs {fmt(m['sigma_e_ideal'])}", verdict(m["ideal_ok"])],
            [preset, m["controller"], "σ_e ≤ lqr's", f"{fmt(m['sigma_e'])} vs "
             f"{fmt(m['sigma_e_lqr'])}", verdict(m["lqr_ok"])],
            [preset, m["controller"], f"motors clipped in ≤ {pct(MOTOR_CLIP)} of the samples",
             f"{pct(m['motors'])} (its allocation limited the demand in "
             f"{pct(m['allocation'])})", verdict(m["motors_ok"])],
            [preset, m["controller"], f"control variation ≤ {VARIATION_FACTOR:g} × lqr's",
             f"{fmt(m['variation'])} N vs {fmt(m['variation_lqr'])} N",
             verdict(m["variation_ok"])],
        ]  # fmt: skip
    lines += [markdown_table(["preset", "controller", "target", "measured", "verdict"], rows),
              "", f"![adaptive-lab-quanser on quanser-nominal]({LAB_FIGURE})", "",
              "What each ingredient contributes: σ_e with one removed at a time (the full "
              "controller first):", ""]  # fmt: skip
    full = [["(none: the full controller)",
             *(fmt(lab.targets[p]["sigma_e"]) for p in lab.targets)]]  # fmt: skip
    ablated = [[r["change"], *(_outcome(r[p]) for p in lab.targets)] for r in lab.ablation]
    lines += [markdown_table(["removed", *lab.targets], full + ablated), ""]
    robust = ctx.data.robust.runs if ctx.data.robust is not None else {}
    paper = [
        [r["experiment"], _outcome(r), _outcome(robust[r["experiment"]].measured)
         if r["experiment"] in robust else "–"]
        for r in lab.paper
    ]  # fmt: skip
    lines += [
        "On the paper's experiments (ideal plant; `adaptive-lab` with the Table 1 prior), "
        "σ_e beside the robust variant's:",
        "",
        markdown_table(["experiment", "adaptive-lab", "adaptive-robust"], paper),
        "",
        "Over what a lab does not know (rotor lag 10–60 ms, friction ±50 %, masses and "
        "inertias ±20 %, arm lengths ±5 %, noise up to 1e-3 rad, 0–2 samples of delay, "
        "initial errors up to 0.1 rad on `quanser-nominal`): `heli3dof sweep "
        "examples/sweep-lab.toml` (500 draws per controller; not run by this report).",
    ]
    return lines


def _options(obj) -> str:
    """The fields of a dataclass that differ from its defaults, as `name = value`."""
    default = type(obj)()
    changed = [
        f"{f.name} = {getattr(obj, f.name)}"
        for f in dataclasses.fields(obj)
        if getattr(obj, f.name) != getattr(default, f.name)
    ]
    return "(" + ", ".join(changed) + ")" if changed else "(none)"

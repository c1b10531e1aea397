"""The scenario-file reference, generated from the dataclasses (the docs' one source of truth).

Keys, types and defaults come from the dataclass fields; the valid range of each key comes
from the classes' own validation, probed with out-of-range values (the ConfigError's words);
descriptions and units come from ``DOCS`` below, which a test keeps complete (a field
without an entry fails it). ``markdown()`` renders the page.
"""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import typing

from ..errors import ConfigError
from ..model.disturbances import InputTorque, MeasurementOffset, StateJump
from ..model.extensions import PlantExtensions
from ..model.params import HeliParams
from ..model.references import Sine, Steps
from ..model.sensors import Sensors
from ..sim.engine import Limits

#: (description, unit) of every key outside [controller]; "-" for no unit.
DOCS: dict[str, dict[str, tuple[str, str]]] = {
    "top": {
        "name": ("labels the run (file names, tables)", "-"),
        "description": ("what the scenario is", "-"),
        "base": ("a preset to start from (`heli3dof list`); the file then overrides it", "-"),
        "duration": ("length of the run", "s"),
        "fs": ("controller sample rate (zero-order hold between samples)", "Hz"),
        "substeps": ("RK4 steps of the plant per sample", "-"),
        "x0": ("initial state [ε, ψ, θ, ε̇, ψ̇, θ̇]", "rad, rad/s"),
        "seed": ("seed of the sensor noise", "-"),
    },
    "plant": {
        "M_h": ("helicopter (body and rotors) mass", "kg"),
        "M_w": ("counterweight mass", "kg"),
        "L_a": ("arm from the pivot to the rotors", "m"),
        "L_w": ("arm from the pivot to the counterweight", "m"),
        "L_h": ("distance between the rotors", "m"),
        "g": ("gravity", "m/s²"),
        "J_eps": ("inertia about the roll/elevation axis", "kg m²"),
        "J_psi": ("inertia about the yaw/travel axis", "kg m²"),
        "J_theta": ("inertia about the pitch axis", "kg m²"),
        "preset": ("start from a plant preset: `paper` (Table 1) or `quanser`", "-"),
        "mass_factor": ("scale masses and inertias together, after the other keys", "-"),
    },
    "steps": {
        "times": ("times of the level changes", "s"),
        "levels": ("target after each change", "rad"),
        "omega_n": ("bandwidth of the filter ω_n²/(s+ω_n)²", "rad/s"),
        "initial": ("level before the first change", "rad"),
    },
    "sine": {
        "amplitude": ("amplitude", "rad"),
        "frequency": ("angular frequency", "rad/s"),
        "phase": ("phase", "rad"),
        "offset": ("constant added", "rad"),
    },
    "jumps": {
        "time": ("when the state jumps (rounded up to a sample)", "s"),
        "axis": ("state that jumps", "-"),
        "value": ("added to the state", "rad or rad/s"),
    },
    "torques": {
        "axis": ("axis the torque acts on", "-"),
        "value": ("external torque", "N m"),
        "start": ("from (held over whole samples)", "s"),
        "end": ("until (exclusive; inf: to the end)", "s"),
    },
    "offsets": {
        "axis": ("measured angle that is offset", "-"),
        "value": ("offset added to the measurement", "rad"),
        "start": ("from", "s"),
        "end": ("until (exclusive; inf: to the end)", "s"),
    },
    "limits": {
        "max_roll": ("|ε| beyond this ends the run as lost control", "rad"),
        "max_pitch": ("|θ| bound", "rad"),
        "max_rate": ("bound on every angular rate", "rad/s"),
        "max_error": ("bound on every tracking error (e_θ against θ*)", "rad"),
        "max_stop_time": ("longest time the arm may rest on a joint stop", "s"),
    },
    "extensions": {
        "viscous": ("viscous friction per axis (ε, ψ, θ)", "N m s/rad"),
        "coulomb": ("Coulomb friction per axis", "N m"),
        "coulomb_velocity": ("velocity over which the Coulomb sign is smoothed", "rad/s"),
        "rotor_lag": ("first-order rotor lag τ_r (0: none)", "s"),
        "thrust_constant": ("K_f: thrust per motor volt (unset: forces as commanded)", "N/V"),
        "voltage_limits": ("motor voltage range (with thrust_constant)", "V"),
        "roll_stops": ("joint stops on ε, (low, high) (unset: none)", "rad"),
        "pitch_stops": ("joint stops on θ, (low, high) (unset: none)", "rad"),
        "restitution": ("rate kept (reversed) at a stop, 0: stops dead", "-"),
        "gyroscopic": ("the arm's centrifugal and Coriolis terms", "-"),
    },
    "sensors": {
        "counts_per_rev": ("encoder counts per revolution per axis (0: exact)", "-"),
        "noise_std": ("Gaussian measurement noise per axis", "rad"),
        "delay": ("measurement delay", "samples"),
        "rates": ("rate estimator", "-"),
        "bandwidth": ("low-pass of the differenced rates (`difference`)", "rad/s"),
        "levant_gain": ("L of Levant's differentiator (`levant`)", "rad/s²"),
        "kalman_accel_psd": ("acceleration PSD of the Kalman filter (`kalman`)", "rad²/s³"),
    },
}

#: (description, unit) of controller keys, by key (shared where controllers share a name;
#: a controller's own docstring, shown above its table, says the rest).
CONTROLLER_DOCS: dict[str, tuple[str, str]] = {
    # backstepping, rbf-adaptive, nmpc (the comparative study's controllers)
    "c1": ("backstepping virtual-rate gains c1 per axis (ε, ψ, θ)", "1/s"),
    "c2": ("backstepping gains on z2 per axis", "N s/rad"),
    "k": ("backstepping gains on z1 per axis", "N/rad"),
    "hold_when_saturated": ("integrals and estimates hold at a clipped sample", "-"),
    "gamma_w": ("RBF network learning rates Γ_w per axis", "1/s"),
    "sigma": ("σ-modification of the RBF weights", "1/s"),
    "scales": ("RBF input scales (angle, rate, α̇)", "rad, rad/s, rad/s²"),
    "width": ("width of the Gaussian nodes (normalised inputs)", "-"),
    "horizon": ("NMPC horizon N (intervals)", "-"),
    "interval": ("NMPC interval length after the first", "s"),
    "s": ("NMPC weights on the input moves (u1, u2)", "1/N²"),
    "terminal": ("NMPC weight factor of the last interval", "-"),
    "preview": ("NMPC reference preview: prefilter model or hold", "-"),
    "preview_bandwidth": ("ω of the NMPC preview's prefilter", "rad/s"),
    "offset_gain": ("NMPC offset-estimate gain κ (0: off)", "-"),
    "d_max": ("bound on the NMPC offset estimate per axis", "rad/s²"),
    "pitch_max": ("NMPC soft pitch bound θ_max", "rad"),
    "pitch_weight": ("NMPC soft pitch bound weight ρ (0: off)", "1/rad²"),
    "regularisation": ("NMPC Gauss-Newton Hessian regularisation μ", "-"),
    "qp_solver": ("NMPC QP solver through casadi.conic", "-"),
    "limit": ("saturation level", "N"),
    "saturation": ("where it acts: (v1, v2, u2), (u1, u2) or none", "-"),
    "theta_derivative": ("θ* derivatives: differences, command filter or zero", "-"),
    "filter_bandwidth": ("bandwidth of the θ* command filter", "rad/s"),
    "pitch_limit": ("bound on |θ*| (inf: off)", "rad"),
    "pitch_rate_limit": ("bound on the filtered command's rate (inf: off)", "rad/s"),
    "eta": ("reference-model bandwidths η per axis (ε, ψ, θ)", "1/s"),
    "K": ("feedback gains per axis", "N s/rad (ε, ψ), N s (θ)"),
    "gamma": ("adaptation gains Γ (P_ε,J, P_ε,G, P_ψ, P_θ)", "-"),
    "p_hat0": ("initial estimates P̂(0) (Eq. 10 order)", "kg m, N, kg m, kg m"),
    "min_v1": ("floor on v1 (robust option; -inf: off)", "N"),
    "pause_when_saturated": ("no adaptation at a clipped sample", "-"),
    "leakage": ("σ-modification σ", "1/s"),
    "p_min": ("projection box, lower bounds (Eq. 10 order)", "as p_hat0"),
    "p_max": ("projection box, upper bounds", "as p_hat0"),
    "feedforward_bandwidth": ("low-pass ω_f on the yaw feedforward's ψ̈_r (inf: off)", "rad/s"),
    "feedforward_rate_limit": ("jerk limit R_f on that ψ̈_r (inf: off)", "rad/s³"),
    "normalized_gradient": ("adaptation divided by 1 + |Υ|²", "-"),
    "kp": ("proportional gains (ε, ψ, θ)", "N/rad"),
    "ki": ("integral gains", "N/(rad s)"),
    "kd": ("derivative gains", "N s/rad"),
    "derivative": ("derivative on the measurement or on the error", "-"),
    "lam": ("sliding-surface slopes λ", "1/s"),
    "k_max": ("bounds of the adapted switching gains k̂", "N"),
    "phi": ("boundary-layer widths Φ", "rad/s"),
    "dead_zone": ("adaptation dead zone δ", "rad/s"),
    "switching": ("sign(s) or sat(s/Φ)", "-"),
    "model": ("design model / prior: a plant preset", "-"),
    "prior": (
        "a plant file as the prior (heli3dof identify's plant.toml; unset: the model's)",
        "-",
    ),
    "q": ("LQR state weights [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇, ∫e_ε, ∫e_ψ]", "-"),
    "r": ("LQR input weights [δu1, u2]", "1/N²"),
    "rates": ("rates from the sensor stage or the controller's Kalman filter", "-"),
    "rotor_lag_prior": ("the rotor lag the estimator assumes", "s"),
    "delay_prior": ("the delay the estimator assumes", "samples"),
    "counts_prior": ("the encoder counts the estimator assumes", "-"),
    "noise_prior": ("the measurement noise the estimator assumes", "rad"),
    "accel_psd": ("process-noise PSD of the acceleration", "rad²/s³"),
    "dist_psd": ("process-noise PSD of the disturbance state", "rad²/s⁵"),
    "plant": ("design model as a [controller.plant] table (overrides `model`)", "-"),
    "motor_limits": ("per-motor force limits (unset: the model's)", "N"),
    "gyroscopic_prior": ("the estimator's model has the gyroscopic terms", "-"),
    "dist_max": ("bound on the estimated disturbance accelerations", "rad/s²"),
    "use_estimate": ("the laws run on the state estimate x̂", "-"),
    "p_box": ("projection box as fractions of the prior P₀", "-"),
    "min_v1_fraction": ("floor on v1 as a fraction of the prior hover thrust (-inf: off)", "-"),
    "deadzone": ("adaptation dead zone per axis", "rad/s"),
    "pitch_horizon": ("prediction horizon h of the pitch loop", "s"),
    "pitch_lead": ("lead on u2 (0: off)", "s"),
    "lead_bandwidth": ("bandwidth of that lead", "rad/s"),
    "thrust_reserve": ("thrust kept in reserve, fraction of the motor range", "-"),
    "tilt_reserve": ("tilt reserve, fraction of the motor range", "-"),
    "min_tilt": ("least pitch command a heavy plant keeps for yaw", "rad"),
    "pitch_priority": (
        "differential force the pitch gets before elevation, fraction of the motor range",
        "-",
    ),
    "priority_bandwidth": ("low-pass of the pitch demand that claims that share", "rad/s"),
    "theta_star_rate": ("rate limit R_θ on θ*", "rad/s"),
    "pitch_rate_bound": ("bound on the pitch rate command (inf: off)", "rad/s"),
}

#: Section → (heading, class, how the file holds it).
SECTIONS = {
    "plant": ("[plant]", HeliParams, "keys override single fields of the base's plant"),
    "steps": ("[reference.eps.steps], [reference.psi.steps]", Steps,
              "one table per axis; replaces the base's reference"),
    "sine": ("[[reference.eps.sine]], [[reference.psi.sine]]", Sine,
             "any number per axis, summed with the steps"),
    "jumps": ("[[disturbances.jumps]]", StateJump, "state jumps; the section replaces the base's"),
    "torques": ("[[disturbances.torques]]", InputTorque, "external torques"),
    "offsets": ("[[disturbances.offsets]]", MeasurementOffset, "measurement offsets"),
    "limits": ("[limits]", Limits, "when a run has lost control (inf: off); replaces the base's"),
    "extensions": ("[extensions]", PlantExtensions,
                   "what a lab plant adds (all off by default); keys override single fields"),
    "sensors": ("[sensors]", Sensors, "what the controller measures; keys override single fields"),
}  # fmt: skip


def _type(f: dataclasses.Field, default) -> str:
    hint = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    hint = re.sub(r"\btyping\.", "", str(hint))
    return hint.replace("tuple[float, ...]", "list of numbers").replace("Component", "table")


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, str):
        return f'"{v}"'
    if v is None:
        return "(unset)"
    return f"{v:g}" if isinstance(v, float) else str(v)


_SHORT = (
    ("must be a finite number", "finite"), ("must be finite", "finite"), ("must be >= 0", "≥ 0"),
    ("must be > 0", "> 0"), ("must be an integer >=", "integer ≥"), ("must be a string", "text"),
    ("is not valid; valid:", "one of"), ("needs ", ""),
)  # fmt: skip


def _rule(message: str) -> str:
    """The rule a ConfigError states, without where and what it got."""
    pair = re.search(r"(\w+) \([^()]*\) exceeds (\w+)", message)
    if pair:
        return f"{pair.group(1)} ≤ {pair.group(2)}"
    text = re.sub(r",? got .*$", "", message)
    text = re.sub(r"^.*?\b(must|needs|is not valid)\b", r"\1", text).strip()
    for long, short in _SHORT:
        text = text.replace(long, short)
    return text


def _probes(default):
    if isinstance(default, bool):
        return [1]
    if isinstance(default, str):
        return ["?"]
    if isinstance(default, int | float):
        return [-1.0, 0.0, math.inf, 1e6]
    if isinstance(default, tuple) and default and isinstance(default[0], int | float):
        first = [(p, *default[1:]) for p in (-1.0, 0.0, math.inf)]
        return [*first, tuple(reversed(default)), default[:-1]]
    return []


def valid_range(make: typing.Callable, key: str, default) -> str:
    """What the class accepts for ``key``, probed: ``make(**{key: value})`` for values out
    of the usual ranges; the rules of the ConfigErrors, or "any number" when none fails."""
    rules = []
    for value in _probes(default):
        try:
            make(**{key: value})
        except ConfigError as exc:
            rule = _rule(str(exc))
            if rule and rule not in rules:
                rules.append(rule)
        except (TypeError, ValueError):
            pass
    if isinstance(default, str) and not rules:
        return "text"
    if isinstance(default, bool):
        return "true or false"
    if not rules:
        return "any number" if isinstance(default, int | float) else "—"
    return "; ".join(rules)


def _table(rows) -> list[str]:
    out = ["| key | type | unit | default | valid | what |", "|---|---|---|---|---|---|"]
    for key, *cells in rows:
        cells = [str(c).replace("|", "\\|") for c in cells]
        out.append(f"| `{key}` | " + " | ".join(cells) + " |")
    return out


def _row(cls, f, docs, base=None):
    default = getattr(base, f.name) if base is not None else f.default
    if default is dataclasses.MISSING:
        default = None

    def make(**kw):
        if base is not None:
            return dataclasses.replace(base, **kw)
        required = {g.name: _example(cls, g.name) for g in dataclasses.fields(cls)
                    if g.init and g.default is dataclasses.MISSING}  # fmt: skip
        return cls(**{**required, **kw})

    probe_default = default if default is not None else _example(cls, f.name)
    text, unit = docs.get(f.name, ("", ""))
    shown = "(required)" if f.default is dataclasses.MISSING and base is None else _value(default)
    return (f.name, _type(f, default), unit, shown, valid_range(make, f.name, probe_default), text)


_EXAMPLES = {"times": (1.0,), "levels": (0.1,), "amplitude": 0.1, "frequency": 1.0,
             "time": 1.0, "axis": "psi", "value": 0.1, "thrust_constant": 0.1,
             "roll_stops": (-0.5, 0.5), "pitch_stops": (-0.5, 0.5)}  # fmt: skip


def _example(cls, name):
    if cls in (InputTorque, MeasurementOffset) and name == "axis":
        return "theta"
    return _EXAMPLES.get(name)


def section_rows(section: str) -> list[tuple]:
    """The rows (key, type, unit, default, valid, what) of one section."""
    _, cls, _ = SECTIONS[section]
    docs = DOCS[section]
    base = cls() if all(f.default is not dataclasses.MISSING
                        for f in dataclasses.fields(cls) if f.init) else None  # fmt: skip
    rows = [_row(cls, f, docs, base) for f in dataclasses.fields(cls) if f.init]
    if section == "plant":
        rows.append(("preset", "str", "-", '"paper"', 'one of ["paper", "quanser"]',
                     docs["preset"][0]))  # fmt: skip
        rows.append(("mass_factor", "float", "-", "1", "must be > 0", docs["mass_factor"][0]))
    return rows


def _top_rows() -> list[tuple]:
    from .files import TOP_CHECKS
    from .scenario import Scenario

    default = Scenario("custom")
    rows = [("base", "str", "-", "(none)", "a preset name", DOCS["top"]["base"][0])]
    for key, check in TOP_CHECKS.items():
        rules = []
        for probe in [-1.0, 0.0, 1.5] if key not in ("name", "description", "x0") else [3]:
            try:
                check(probe, key)
            except ConfigError as exc:
                rules.append(_rule(str(exc)))
        if key == "x0":
            rules = ["6 numbers"]
        text, unit = DOCS["top"][key]
        rows.append((key, type(getattr(default, key)).__name__, unit,
                     _value(getattr(default, key)) if key != "name" else "the file's name",
                     "; ".join(dict.fromkeys(rules)) or "text", text))  # fmt: skip
    return rows


def controller_rows(name: str) -> list[tuple]:
    """Rows of a registry controller's keys (its defaults as the registry makes it)."""
    from ..controllers import make_controller

    base = make_controller(name)
    return [_row(type(base), f, CONTROLLER_DOCS, base) for f in dataclasses.fields(base)
            if f.init and f.name != "name"]  # fmt: skip


def markdown() -> str:
    """The scenario-file reference page."""
    from ..controllers.registry import CONTROLLERS, DESCRIPTIONS

    lines = [
        "# Scenario-file reference",
        "",
        "Generated from the dataclasses when the docs are built: keys, types and defaults",
        "are the fields', the *valid* column is what each class's validation accepts",
        "(probed with out-of-range values), so this page cannot drift from the code.",
        "Lists are TOML arrays; `inf` is written `inf`. Unknown keys, wrong types and values",
        "out of range are errors that name the key. Every key also works as a dotted path in",
        "`--set PATH=VALUE` and in sweep files (`plant.M_h`, `controller.K[0]`,",
        "`reference.psi[0].levels[1]`, `disturbances.jumps[0].value`).",
        "",
        "## Top level",
        "",
        *_table(_top_rows()),
        "",
    ]
    for key, (heading, _, how) in SECTIONS.items():
        lines += [f"## `{heading}`", "", f"{how[0].upper()}{how[1:]}.", "",
                  *_table(section_rows(key)), ""]  # fmt: skip
    lines += [
        "## `[controller]`",
        "",
        "`name = \"<registry name>\"` and that controller's keys below (the base's controller is",
        'kept when it has the same name), or `class = "module:Class"` and keyword arguments',
        "for your own controller (imported from the current folder, `PYTHONPATH` or the",
        "file's folder). Defaults are the registry's variant.",
        "",
    ]
    done = set()
    for name, (cls, _) in CONTROLLERS.items():
        lines += [f"### `{name}`", "", f"{DESCRIPTIONS[name][0].upper()}{DESCRIPTIONS[name][1:]}.",
                  ""]  # fmt: skip
        if cls not in done:
            done.add(cls)
            module = sys.modules[cls.__module__].__doc__ or ""
            doc = (cls.__doc__ or "").strip()
            if "see module" in doc or "see the module" in doc:
                doc = module.strip() + "\n\n" + doc
            lines += [f"*{cls.__module__}.{cls.__name__}*:", "", "```text", doc, "```", ""]
        lines += [*_table(controller_rows(name)), ""]
    return "\n".join(lines)

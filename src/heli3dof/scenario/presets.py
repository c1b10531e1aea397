"""The paper's experiments (Sec. 4) as named presets, and our additions (excitation, the
lab-like plants)."""

from __future__ import annotations

import dataclasses

from ..errors import ConfigError
from ..model.disturbances import Disturbances, StateJump
from ..model.extensions import PlantExtensions
from ..model.params import QUANSER_THRUST_CONSTANT, HeliParams, quanser_params
from ..model.references import Reference, Sine, Steps
from ..model.sensors import Sensors
from .scenario import Scenario

# Fig. 3 (our choice, see docs/design.md): steps through ω_n²/(s+ω_n)², ω_n = 2 rad/s.
PAPER_REFERENCE = Reference(
    eps=(Steps(times=(2.5, 8.5, 16.0), levels=(0.2, -0.1, 0.0)),),
    psi=(Steps(times=(1.0, 7.0, 13.0), levels=(0.5, -0.3, 0.0)),),
)
# Sec. 4.2.6: 0.33 rad/s on yaw and 0.5 rad/s on roll; amplitudes ours.
SINE_REFERENCE = Reference(
    eps=(Sine(amplitude=0.2, frequency=0.5),), psi=(Sine(amplitude=0.5, frequency=0.33),)
)
# Persistently exciting sums of sines (for parameter convergence), 120 s.
EXCITATION_REFERENCE = Reference(
    eps=(Sine(0.15, 0.7), Sine(0.10, 1.9, phase=1.0)),
    psi=(Sine(0.40, 0.4), Sine(0.20, 1.3, phase=0.5), Sine(0.10, 2.9)),
)
# Sec. 4.2.2: "a step disturbance of 1 rad ... to the yaw, pitch, and roll axes at 4, 9, 14 s".
PAPER_JUMPS = Disturbances(
    jumps=(StateJump(4.0, "psi", 1.0), StateJump(9.0, "theta", 1.0), StateJump(14.0, "eps", 1.0))
)

#: The experiments of Sec. 4, as the paper preset settles them (docs/design.md).
PAPER_PRESETS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("nominal", reference=PAPER_REFERENCE, figure="Figs. 4-5",
                 description="Nominal plant, P̂(0) = 0, step references (Sec. 4.2.1)"),
        Scenario("disturbances", reference=PAPER_REFERENCE, disturbances=PAPER_JUMPS,
                 figure="Fig. 6",
                 description="1 rad state jumps: yaw 4 s, pitch 9 s, roll 14 s (Sec. 4.2.2)"),
        Scenario("mass-x2", plant=HeliParams().with_mass_factor(2.0), reference=PAPER_REFERENCE,
                 figure="Fig. 7a,c", description="Masses and inertias doubled (Sec. 4.2.3)"),
        Scenario("mass-half", plant=HeliParams().with_mass_factor(0.5), reference=PAPER_REFERENCE,
                 figure="Fig. 7b,d", description="Masses and inertias halved (Sec. 4.2.3)"),
        Scenario("initial-conditions", reference=PAPER_REFERENCE, duration=3.0,
                 x0=(0.25, 0.25, 0.25, 0.0, 0.0, 0.0), figure="Fig. 8",
                 description="ε = ψ = θ = 0.25 rad at t = 0, shown over 3 s (Sec. 4.2.4)"),
        Scenario("sine", reference=SINE_REFERENCE, duration=40.0, figure="Fig. 10",
                 description="Sines of 0.33 rad/s on yaw and 0.5 rad/s on roll (Sec. 4.2.6)"),
    )
}  # fmt: skip

# What a lab helicopter adds. Plausible values, not identified on a machine:
# friction time constants J/b of 9-21 s (Table 1; Quanser 7-19 s), Coulomb torques of
# 0.3 % (Table 1) to 0.9 % (Quanser) of the gravity torque,
# a rotor lag of 0.03 s (small DC-motor propeller drives: tens of ms). Quanser's published
# data (3 DOF Helicopter specifications): pitch and elevation encoders 4096 counts/rev,
# travel 8192 (in quadrature), pitch range ±32°,
# elevation range 63.5° (split ±31.75° here: our assumption), K_f = 0.1188 N/V (lab manual),
# motor input ±24 V (Quanser's amplifier limit for these motors).
LAB_EXTENSIONS = PlantExtensions(
    viscous=(0.05, 0.05, 0.005), coulomb=(0.01, 0.01, 0.002), rotor_lag=0.03,
    roll_stops=(-0.554, 0.554), pitch_stops=(-0.5585, 0.5585), gyroscopic=True,
)  # fmt: skip
QUANSER_EXTENSIONS = dataclasses.replace(
    LAB_EXTENSIONS, thrust_constant=QUANSER_THRUST_CONSTANT, voltage_limits=(-24.0, 24.0)
)
# Encoders, one sample of delay, rates by differences filtered at 30 rad/s (about 5 Hz).
LAB_SENSORS = Sensors(
    counts_per_rev=(4096, 8192, 4096), delay=1, rates="difference", bandwidth=30.0
)

#: Every named scenario: the paper's experiments and our additions.
PRESETS: dict[str, Scenario] = PAPER_PRESETS | {
    s.name: s
    for s in (
        Scenario("excitation", reference=EXCITATION_REFERENCE, duration=120.0, figure="—",
                 description="Persistently exciting sums of sines, 120 s (not in the paper)"),
        Scenario("realistic", reference=PAPER_REFERENCE, extensions=LAB_EXTENSIONS,
                 sensors=dataclasses.replace(LAB_SENSORS, noise_std=(5e-4, 5e-4, 5e-4)),
                 figure="—",
                 description="Table 1 plant with friction, rotor lag, stops, gyroscopic terms; "
                             "encoders, noise, delay, estimated rates (not in the paper)"),
        Scenario("quanser-nominal", plant=quanser_params(), reference=PAPER_REFERENCE,
                 extensions=QUANSER_EXTENSIONS, sensors=LAB_SENSORS, figure="—",
                 description="Quanser 3-DOF Helicopter: its published parameters, ±24 V "
                             "motors, encoders, stops; friction and rotor lag plausible, not "
                             "identified (not in the paper)"),
    )
}  # fmt: skip


def preset(name: str) -> Scenario:
    """The preset ``name``; ConfigError naming the valid ones."""
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigError(f"unknown scenario preset {name!r}; valid: {sorted(PRESETS)}")
    return PRESETS[name]

"""Excitation experiments: a closed loop that stays safe on a rig like BASE, with a reference
that moves every axis the identification needs.

The reference is, on ε* and ψ*, a random step sequence (PRBS-like: dwell times and levels
drawn from the seed, steps bounded so that the reference's acceleration stays within what
the rig's pitch can give) plus a multisine of three components (frequencies spread over a
decade, equal peak accelerations, random phases). Yaw demands tilt the pitch (θ* follows
from Eq. 6), so the pitch, the rotor lag and the pitch friction are excited through the
yaw; direction changes of every axis
excite the Coulomb terms. Amplitudes keep ε within ``ROLL_MARGIN`` of the joint stops of
BASE (or of ``DEFAULT_ROLL`` without stops); the motors' limits are the controller's job
(adaptive-lab allocates within them).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..controllers import make_controller
from ..controllers.adaptive_lab import (
    SMOOTH_ACCEL_PSD,
    SMOOTH_FILTER_BANDWIDTH,
    TRACKING_TUNING,
    AdaptiveLabController,
)
from ..controllers.lqr import LQRController
from ..errors import ConfigError
from ..model.disturbances import Disturbances
from ..model.references import Reference, Sine, Steps
from ..validate import integer, number

#: Fraction of the roll stop the roll reference reaches at most (steps plus sines).
ROLL_MARGIN = 0.55
#: Roll amplitude without stops [rad].
DEFAULT_ROLL = 0.3
#: Yaw step levels within ±YAW_RANGE [rad].
YAW_RANGE = 0.7
#: Largest yaw step [rad] (through ω_n = 1 rad/s: ψ̈* ≤ YAW_JUMP rad/s², a pitch the rig can
#: hold well inside its stops).
YAW_JUMP = 0.35
#: Peak acceleration of each multisine component [rad/s²].
ROLL_ACCELERATION, YAW_ACCELERATION = 0.08, 0.1
#: Dwell between steps [s] (uniform).
DWELL = (2.0, 4.5)


def controller_for(base):
    """The controller of the experiment: BASE's own if it is adaptive-lab or LQR (they keep
    control on a lab plant), else adaptive-lab with the prior family of BASE's motors
    ("quanser" when it has a thrust constant, else "paper"). An adaptive-lab on its
    motor-friendly defaults runs the experiment with its tracking-first estimator and
    command filter (``TRACKING_TUNING``): the smoother defaults excite the delay and the
    rotor lag too little to tell them apart (measured on the rigs of the identification
    tests); other settings of a user's own are kept."""
    controller = base.controller
    if not isinstance(controller, AdaptiveLabController | LQRController):
        name = (
            "adaptive-lab-quanser"
            if base.extensions.thrust_constant is not None
            else "adaptive-lab"
        )
        controller = make_controller(name)
    if isinstance(controller, AdaptiveLabController) and (
        tuple(controller.accel_psd) == SMOOTH_ACCEL_PSD
        and controller.filter_bandwidth == SMOOTH_FILTER_BANDWIDTH
    ):
        controller = dataclasses.replace(controller, **TRACKING_TUNING)
    return controller


def _steps(rng, duration, amplitude, jump, start, omega_n):
    """Steps every ``DWELL`` seconds, each level within ±``amplitude`` and at most ``jump``
    from the one before [rad], through ω_n²/(s+ω_n)² (peak acceleration jump · ω_n²)."""
    times, levels, t, level = [], [], start, 0.0
    while t < duration - 1.0:
        level = float(np.clip(level + rng.uniform(-jump, jump), -amplitude, amplitude))
        times.append(round(t, 2))
        levels.append(round(level, 4))
        t += rng.uniform(*DWELL)
    return Steps(times=tuple(times), levels=tuple(levels), omega_n=omega_n)


def _multisine(rng, acceleration, frequencies):
    """Sines of equal peak acceleration [rad/s²] (amplitude a/ω²), random phases."""
    return tuple(
        Sine(amplitude=round(acceleration / f**2, 5), frequency=f,
             phase=round(float(rng.uniform(0, 2 * math.pi)), 4))
        for f in frequencies
    )  # fmt: skip


def excitation(base, *, duration: float = 60.0, seed: int = 0, controller=None):
    """The excitation scenario for a rig like ``base`` (a ``Scenario``): ``duration`` [s],
    reference drawn from ``seed`` (a ``numpy.random.SeedSequence`` entropy)."""
    duration = number(duration, "excite duration", positive=True)
    if duration < 10.0:
        raise ConfigError(f"excite duration must be at least 10 s, got {duration}")
    seed = integer(seed, "excite seed")
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    stops = base.extensions.roll_stops
    roll = ROLL_MARGIN * min(abs(stops[0]), abs(stops[1])) if stops else DEFAULT_ROLL
    eps = (
        _steps(rng, duration, 0.7 * roll, 0.6 * roll, 1.0, 2.0),
        *_multisine(rng, ROLL_ACCELERATION, (0.9, 2.3, 5.1)),
    )
    psi = (
        _steps(rng, duration, YAW_RANGE, YAW_JUMP, 0.5, 1.0),
        *_multisine(rng, YAW_ACCELERATION, (0.7, 1.9, 4.3)),
    )
    chosen = controller if controller is not None else controller_for(base)
    return dataclasses.replace(
        base, name=f"excite-{base.name}", reference=Reference(eps=eps, psi=psi),
        duration=duration, controller=chosen, disturbances=Disturbances(), seed=seed,
        x0=(0.0,) * 6,
        description=f"Excitation for identification on a rig like {base.name!r}: steps and "
        f"multisines on ε* and ψ*, seed {seed}, {duration:g} s (heli3dof excite)",
    )  # fmt: skip


def dry_run(scenario) -> dict:
    """The experiment simulated on its own rig model: kept control, largest |ε|, |θ| against
    the stops [rad], fraction of samples the motors clipped."""
    result = scenario.run()
    ext = scenario.extensions
    clipped = result.signals.get("actuator_saturated")
    return {
        "success": bool(result.success),
        "message": result.message,
        "max_abs_eps": float(np.max(np.abs(result.x[:, 0]))) if result.t.size else math.nan,
        "max_abs_theta": float(np.max(np.abs(result.x[:, 2]))) if result.t.size else math.nan,
        "roll_stop": None if ext.roll_stops is None else min(map(abs, ext.roll_stops)),
        "pitch_stop": None if ext.pitch_stops is None else min(map(abs, ext.pitch_stops)),
        "motors_clipped": float(np.mean(clipped)) if clipped is not None and clipped.size else 0.0,
    }

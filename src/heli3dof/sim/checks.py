"""What the engine checks before it allocates or runs anything.

- Timing: a run has at least two samples; ``duration × fs``, the substeps and the work
  (RK4 steps) and memory of an engine call stay within the ``Budget`` (raise it with
  ``set_budget`` or the command line's ``--max-memory`` / ``--max-steps``).
- Times: a sine is below the Nyquist frequency π·fs [rad/s]; the sensor delay is shorter
  than the run; a state jump, torque or offset that starts after the end of the run never
  acts, which a ``Heli3dofWarning`` says (a shortened preset does this on purpose;
  reference steps after the end are simply not reached).
- Integration: every plant time constant (rotor lag τ, viscous friction J/b, the Coulomb
  smoothing J ω_s / c) is at least one RK4 step h = 1/(fs · substeps); a faster one would
  make RK4 inaccurate or unstable (stable only for h/τ < 2.785), and the run would look like
  a controller losing control. The error names the substeps that resolve it.

- Representable: the plant's derived quantities (G, the accelerations per unit input) and
  the reference table are finite; a reference's step filter ω_n is below the Nyquist
  frequency; its steps × samples stay within ``MAX_REFERENCE_WORK``.
- Memory: the budget is also capped by what this machine can give (its physical memory and
  the process's address-space limit), so a raised ``--max-memory`` still fails cleanly.

Each failure is a ``ConfigError`` naming the value and what would be valid.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, warn
from ..model.params import VECTOR as PLANT_VECTOR
from ..model.references import Sine, Steps
from ..validate import integer, number


@dataclass(frozen=True)
class Budget:
    """Largest engine call accepted: ``max_samples`` per run, ``max_substeps`` per sample,
    ``max_steps`` RK4 steps in all and ``max_memory`` bytes of series and tables."""

    max_samples: float = 1e8
    max_substeps: int = 10_000
    max_steps: float = 1e11
    max_memory: float = 4 * 2**30


DEFAULT = Budget()
_budget = DEFAULT


def budget() -> Budget:
    """The budget in force."""
    return _budget


def set_budget(value: Budget) -> None:
    global _budget
    _budget = value


@contextlib.contextmanager
def budget_of(value: Budget):
    """Run a block under ``value`` (then restore the previous budget)."""
    before = budget()
    set_budget(value)
    try:
        yield value
    finally:
        set_budget(before)


def samples(duration, fs) -> int:
    """Samples of a run (both ends included); ConfigError if fewer than two or too many."""
    fs = number(fs, "sample rate fs [Hz]", positive=True)
    duration = number(duration, "duration [s]", positive=True)
    steps = duration * fs
    if not steps >= 0.5:
        raise ConfigError(
            f"a run needs at least two samples: duration {duration:g} s × fs {fs:g} Hz = "
            f"{steps:.3g} sample intervals; make the run at least {1.0 / fs:g} s long"
        )
    if steps + 1 > _budget.max_samples:
        raise ConfigError(
            f"duration {duration:g} s × fs {fs:g} Hz = {steps:.3g} samples per run, beyond the "
            f"budget of {_budget.max_samples:.3g}; shorten the run or lower fs"
        )
    return int(round(steps)) + 1


def substeps(value) -> int:
    value = integer(value, "substeps", minimum=1)
    if value > _budget.max_substeps:
        raise ConfigError(f"substeps {value} is beyond the budget of {_budget.max_substeps}")
    return value


#: Most steps of one reference axis, and most (steps × samples) its table may cost to sample
#: (each step is a pass over the samples after it).
MAX_REFERENCE_STEPS = 100_000
MAX_REFERENCE_WORK = 1e10


def available_memory() -> float:
    """Bytes this process can still allocate, at most: the smaller of the machine's available
    memory (``MemAvailable``, else its physical memory) and what the address-space limit
    (``RLIMIT_AS``) leaves beyond the process's current size; inf where neither is known."""
    limits = []
    with contextlib.suppress(OSError, ValueError, IndexError):
        with open("/proc/meminfo") as fh:
            info = dict(line.split(":", 1) for line in fh)
        limits.append(float(info["MemAvailable"].split()[0]) * 1024)
    if not limits:
        with contextlib.suppress(AttributeError, ValueError, OSError):
            limits.append(float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")))
    with contextlib.suppress(ImportError, ValueError, OSError):
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
        if soft != resource.RLIM_INFINITY and soft > 0:
            size = 0.0
            with (
                contextlib.suppress(OSError, ValueError, IndexError),
                open("/proc/self/statm") as fh,
            ):
                size = float(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            limits.append(max(0.0, soft - size))
    return min(limits) if limits else math.inf


def work(runs: int, n: int, substeps: int, bytes_per_run: float) -> None:
    """Refuse an engine call of ``runs`` runs whose RK4 steps or memory exceed the budget."""
    steps = float(runs) * n * substeps
    if steps > _budget.max_steps:
        raise ConfigError(
            f"{runs} run(s) × {n} samples × {substeps} substeps = {steps:.3g} RK4 steps, beyond "
            f"the budget of {_budget.max_steps:.3g} (raise it with --max-steps)"
        )
    memory = float(runs) * bytes_per_run
    if memory > _budget.max_memory:
        raise ConfigError(
            f"the run(s) would hold {memory / 2**30:.3g} GiB of series and tables, beyond the "
            f"budget of {_budget.max_memory / 2**30:.3g} GiB (raise it with --max-memory)"
        )
    machine = available_memory()
    if memory > 0.8 * machine:
        raise ConfigError(
            f"the run(s) would hold {memory / 2**30:.3g} GiB of series and tables, more than "
            f"this machine can give now ({0.8 * machine / 2**30:.3g} GiB: 80 % of its available "
            f"memory or address space); shorten the run, lower fs or run fewer at once"
        )


def plant_values(plant) -> None:
    """The plant's derived quantities (G [N m], hover thrust [N], the accelerations per unit
    input of ``params.VECTOR``) finite: else the plant cannot be represented."""
    with np.errstate(all="ignore"):
        derived = {"G": plant.G, "hover_thrust": plant.hover_thrust}
        derived |= dict(zip(PLANT_VECTOR.names, plant.vector().tolist(), strict=False))
    bad = {k: v for k, v in derived.items() if not math.isfinite(v)}
    if bad:
        fields = ", ".join(f"{f.name}={getattr(plant, f.name):g}" for f in
                           dataclasses.fields(plant))  # fmt: skip
        raise ConfigError(
            f"the plant ({fields}) cannot be represented: "
            + ", ".join(f"{k} = {v}" for k, v in bad.items())
            + "; give values whose products and ratios stay finite"
        )


def reference_values(reference, fs: float, n: int) -> None:
    """Step filters below Nyquist, and the cost of sampling the reference bounded."""
    nyquist = math.pi * fs
    steps = 0
    for axis in ("eps", "psi"):
        for i, part in enumerate(getattr(reference, axis, ())):
            if isinstance(part, Steps):
                steps += len(part.times)
                if part.omega_n >= nyquist:
                    raise ConfigError(
                        f"reference.{axis}[{i}].omega_n {part.omega_n:g} rad/s is at or above "
                        f"the Nyquist frequency of fs = {fs:g} Hz ({nyquist:.4g} rad/s)"
                    )
    if steps > MAX_REFERENCE_STEPS:
        raise ConfigError(
            f"the reference has {steps} steps, beyond the budget of {MAX_REFERENCE_STEPS}; use "
            f"fewer steps (or a sine)"
        )
    if float(steps) * n > MAX_REFERENCE_WORK:
        raise ConfigError(
            f"the reference has {steps} steps over {n} samples ({float(steps) * n:.3g} "
            f"step-samples), beyond the budget of {MAX_REFERENCE_WORK:.3g}; use fewer steps"
        )


def reference_table(table, reference) -> None:
    """A sampled reference (n, 6) finite: else the reference cannot be represented."""
    if not np.isfinite(table).all():
        columns = ("eps*", "psi*", "deps*", "dpsi*", "ddeps*", "ddpsi*")
        bad = [c for c, ok in zip(columns, np.isfinite(table).all(axis=0), strict=True) if not ok]
        raise ConfigError(
            f"the reference {reference!r:.120} gives non-finite {', '.join(bad)}; give "
            f"amplitudes, frequencies and levels whose values and derivatives stay finite"
        )


def run_inputs(duration, fs, n, steps, reference, disturbances, extensions, sensors, plant):
    """Times inside the run, sines below Nyquist, the delay shorter than the run, and plant
    time constants the integrator resolves (module docstring); ``steps``: substeps."""
    nyquist = math.pi * fs
    for axis in ("eps", "psi"):
        for i, part in enumerate(getattr(reference, axis, ())):
            where = f"reference.{axis}[{i}]"
            if isinstance(part, Sine) and part.frequency >= nyquist:
                raise ConfigError(
                    f"{where}.frequency {part.frequency:g} rad/s is at or above the Nyquist "
                    f"frequency of fs = {fs:g} Hz ({nyquist:.4g} rad/s)"
                )
    for kind, items, attr in (("jumps", disturbances.jumps, "time"),
                              ("torques", disturbances.torques, "start"),
                              ("offsets", disturbances.offsets, "start")):  # fmt: skip
        for i, item in enumerate(items):
            if getattr(item, attr) > duration:
                warn(
                    f"disturbances.{kind}[{i}].{attr} {getattr(item, attr):g} s is after the end "
                    f"of the run ({duration:g} s): it never acts"
                )
    reference_values(reference, fs, n)
    plant_values(plant)
    if sensors.delay >= n:
        raise ConfigError(
            f"sensors.delay {sensors.delay} samples is as long as the run ({n} samples)"
        )
    _resolved(fs, steps, extensions, plant)


def _resolved(fs, steps, extensions, plant) -> None:
    h = 1.0 / (fs * steps)
    inertias = (plant.J_eps, plant.J_psi, plant.J_theta)
    constants = [("extensions.rotor_lag", extensions.rotor_lag)] if extensions.rotor_lag else []
    for i, axis in enumerate(("eps", "psi", "theta")):
        if extensions.viscous[i] > 0:
            constants.append((f"extensions.viscous[{i}] (J_{axis}/b)",
                              inertias[i] / extensions.viscous[i]))  # fmt: skip
        if extensions.coulomb[i] > 0:
            tau = inertias[i] * extensions.coulomb_velocity / extensions.coulomb[i]
            constants.append((f"extensions.coulomb[{i}] (J_{axis} ω_s/c)", tau))
    for what, tau in constants:
        if tau < h:
            need = math.ceil(1.0 / (fs * tau))
            raise ConfigError(
                f"{what} gives a time constant of {tau:.3g} s, shorter than the RK4 step "
                f"{h:.3g} s at fs = {fs:g} Hz with {steps} substeps; use substeps >= {need}"
            )

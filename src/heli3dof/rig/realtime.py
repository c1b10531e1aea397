"""Real-time loop helpers: absolute deadlines, scheduling, and the per-tick timing record.

Sample k is due at ``deadline(k) = t0 + k · period`` on the monotonic clock (absolute, so
lateness never accumulates into drift). A host that paces itself sleeps to each deadline;
a rig that paces the loop (its own clock streams the samples, or a hardware-clocked task)
starts each tick when its sample arrives, and t0 is then the earliest phase seen,
min over k of (arrival_k − k · period): the grid on which the rig's samples arrive on time
(a host sleeping to a grid of its own would beat against the rig's clock). Each tick records
four instants: wake, after read, after compute, after write. From them (``stats``):

- jitter: wake − deadline [s] (how late the tick started);
- a deadline miss: the tick's command written after the next sample's deadline (the rig's
  next sample then holds the previous command);
- compute: after compute − after read [s] (the supervisor's checks, the controller's step).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

WAKE, READ, COMPUTE, WRITE = range(4)


def sleep_until(target: float) -> None:
    """Sleep until the monotonic clock reads ``target`` [s] (no spinning: a loop that sleeps
    is woken first by the scheduler on a loaded machine)."""
    while (left := target - time.monotonic()) > 0:
        time.sleep(left)


def realtime_setup(priority: int = 50, cpu: int = -1) -> list[str]:
    """SCHED_FIFO at ``priority`` and this process on one CPU (``cpu``-th of those allowed:
    the last by default), where permitted; returns one line per setting saying what was done
    or why not."""
    lines = []
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        lines.append(f"real-time: SCHED_FIFO priority {priority}")
    except (PermissionError, AttributeError, OSError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        lines.append(f"real-time: SCHED_FIFO not permitted ({reason}; it needs CAP_SYS_NICE or "
                     "an rtprio limit): normal priority")  # fmt: skip
    try:
        cpus = sorted(os.sched_getaffinity(0))
        chosen = cpus[cpu % len(cpus)]
        os.sched_setaffinity(0, {chosen})
        lines.append(f"real-time: pinned to CPU {chosen}")
    except (AttributeError, OSError) as exc:
        lines.append(f"real-time: CPU affinity not permitted ({exc})")
    return lines


@dataclass
class TimingRecord:
    """The sample and the four instants [s, monotonic] of each tick, and the grid (t0,
    period [s])."""

    t0: float
    period: float
    rows: list = field(default_factory=list)

    def deadline(self, k: int) -> float:
        return self.t0 + k * self.period

    def anchor(self, k: int, arrival: float) -> None:
        """Sample k arrived at ``arrival``: the grid moves earlier if it came before its
        deadline."""
        self.t0 = min(self.t0, arrival - k * self.period)

    def add(self, k: int, wake: float, read: float, compute: float, write: float) -> None:
        self.rows.append((k, wake, read, compute, write))

    def samples(self) -> np.ndarray:
        return np.asarray([r[0] for r in self.rows], int)

    def array(self) -> np.ndarray:
        """(ticks, 4): wake, after read, after compute, after write, each relative to its
        sample's deadline [s]."""
        rows = np.asarray(self.rows, float).reshape(-1, 5)
        return rows[:, 1:] - (self.t0 + rows[:, :1] * self.period)

    def stats(self) -> dict:
        """ticks, deadline_misses (and their fraction), jitter p50/p99/max [s], compute
        p50/p99/max [s] (the module docstring) and the period [s]."""
        a = self.array()
        ticks = a.shape[0]
        if ticks == 0:
            nan = float("nan")
            return {"ticks": 0, "deadline_misses": 0, "deadline_miss_fraction": nan,
                    "jitter_p50_s": nan, "jitter_p99_s": nan, "jitter_max_s": nan,
                    "compute_p50_s": nan, "compute_p99_s": nan, "compute_max_s": nan,
                    "period_s": self.period}  # fmt: skip
        jitter = np.maximum(a[:, WAKE], 0.0)
        compute = a[:, COMPUTE] - a[:, READ]
        misses = int(np.count_nonzero(a[:, WRITE] > self.period))
        q = np.percentile
        return {
            "ticks": ticks, "deadline_misses": misses, "deadline_miss_fraction": misses / ticks,
            "jitter_p50_s": float(q(jitter, 50)), "jitter_p99_s": float(q(jitter, 99)),
            "jitter_max_s": float(jitter.max()),
            "compute_p50_s": float(q(compute, 50)), "compute_p99_s": float(q(compute, 99)),
            "compute_max_s": float(compute.max()), "period_s": self.period,
        }  # fmt: skip

"""Lane refill: a lane whose run ends takes the chunk's next run at sample 0 while the other
lanes go on at their own samples; every run still equals the scalar loop's, bit for bit."""

import numpy as np
import pytest

from heli3dof.scenario.presets import PRESETS
from heli3dof.sim import lanes
from heli3dof.sim.engine import simulate_batch


def _batch(method, parallel, N):
    s = PRESETS["realistic"]  # its adaptive controller loses these runs at different times
    factors = np.random.default_rng(5).uniform(0.5, 3.0, N)
    plants = [s.plant.with_mass_factor(float(f)) for f in factors]
    return simulate_batch(plants, s.controller, s.reference, duration=3.0, x0=s.x0,
                          disturbances=s.disturbances, limits=s.limits,
                          extensions=s.extensions, sensors=s.sensors, seeds=list(range(N)),
                          keep_series=True, parallel=parallel, method=method)  # fmt: skip


@pytest.mark.parametrize("parallel", [False, True])
def test_runs_that_end_at_different_samples_refill_their_lanes(parallel):
    N = 3 * lanes.LANES + 5
    a, b = _batch("scalar", False, N), _batch("lanes", parallel, N)
    # runs end at many different samples, so lanes are refilled while others are mid-run
    assert len(set(a.samples.tolist())) >= 8 and a.samples.min() < a.samples.max()
    for name in ("status", "samples", "metrics", "x", "u", "signals", "aux"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)

"""Animation speed: heli3dof's blitted GIF writer against matplotlib's own (a script, not a test).

    python benchmarks/bench_animation.py [--duration 20] [--peer-duration 3] [--json]

Times, in one process, on the README tour's run (``disturbances``, ``adaptive-robust``):

1. **ours**: ``heli3dof.animate(result, "x.gif")`` at the default settings ("normal": 10 fps,
   80 dpi), the run ``--duration`` seconds long (the tour: 20 s, 201 frames);
2. **matplotlib**: the same frames through ``FuncAnimation.save(..., PillowWriter)``, which
   redraws the whole figure for every frame (heli3dof's writer before issue 26), on a
   ``--peer-duration`` run (its frames cost the same at any length; a 20 s run takes minutes).

Both are reported as wall and CPU seconds per frame and ours as seconds for the whole tour;
the ratio is matplotlib's CPU time per frame over ours. The machine's other load (2 cores)
makes wall times noisy; the load average is printed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
import warnings
from pathlib import Path


def _timed(func):
    wall, cpu = time.perf_counter(), time.process_time()
    func()
    return time.perf_counter() - wall, time.process_time() - cpu


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--peer-duration", type=float, default=3.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)

    from matplotlib.animation import PillowWriter

    import heli3dof
    from heli3dof.animation import QUALITY, Track, build, frame_times
    from heli3dof.controllers import make_controller
    from heli3dof.errors import Heli3dofWarning
    from heli3dof.scenario import preset

    fps, dpi = QUALITY["normal"]
    robust = make_controller("adaptive-robust")
    base = dataclasses.replace(preset("disturbances"), controller=robust)
    out: dict = {"load_before": os.getloadavg()[0], "fps": fps, "dpi": dpi}
    with tempfile.TemporaryDirectory() as tmp:
        result = dataclasses.replace(base, duration=args.duration).run()
        n = len(frame_times(args.duration, fps, 1.0))
        path = Path(tmp) / "ours.gif"
        wall, cpu = _timed(lambda: heli3dof.animate(result, path))
        out["ours"] = {"frames": n, "wall_s": wall, "cpu_s": cpu, "bytes": path.stat().st_size,
                       "cpu_per_frame": cpu / n}  # fmt: skip
        with warnings.catch_warnings():  # the jumps after a short run's end never act
            warnings.simplefilter("ignore", Heli3dofWarning)
            short = dataclasses.replace(base, duration=args.peer_duration).run()
        m = len(frame_times(args.peer_duration, fps, 1.0))
        _, anim = build(Track.from_result(short), fps=fps, dpi=dpi)
        peer = Path(tmp) / "peer.gif"
        wall, cpu = _timed(lambda: anim.save(peer, writer=PillowWriter(fps=fps), dpi=dpi))
        out["matplotlib"] = {"frames": m, "wall_s": wall, "cpu_s": cpu, "cpu_per_frame": cpu / m,
                             "tour_cpu_s_estimate": cpu / m * n}  # fmt: skip
    out["ratio_cpu_per_frame"] = out["matplotlib"]["cpu_per_frame"] / out["ours"]["cpu_per_frame"]
    out["load_after"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out))
    else:
        o, p = out["ours"], out["matplotlib"]
        print(f"load average {out['load_before']:.1f} -> {out['load_after']:.1f} (2 cores)")
        print(
            f"ours:       {o['frames']} frames ({args.duration:g} s run) in {o['wall_s']:.1f} s "
            f"wall, {o['cpu_s']:.1f} s CPU, {o['bytes'] / 1e6:.2f} MB"
        )
        print(
            f"matplotlib: {p['frames']} frames in {p['wall_s']:.1f} s wall, {p['cpu_s']:.1f} s "
            f"CPU ({p['tour_cpu_s_estimate']:.0f} s CPU for the {o['frames']} frames)"
        )
        print(f"CPU per frame: matplotlib / ours = {out['ratio_cpu_per_frame']:.1f}")
    return out


if __name__ == "__main__":
    main()

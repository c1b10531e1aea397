"""The rig's commands: ``heli3dof rig serve``, ``heli3dof hil`` and ``heli3dof replay``.

Exit status of ``hil``: 0 the run completed and kept control; 2 bad input (nothing ran);
3 a safety stop (lost control, the controller failed, the rig's watchdog or fault, the rig
link lost); 130 Ctrl-C; 143 SIGTERM. The record is saved in every case but 2.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import sys
from pathlib import Path

from ..io import atomic_write, file_stem, jsonable


def _scenario(args):
    """The scenario of ``args.scenario`` with ``--controller`` and ``--set`` applied."""
    from ..scenario.files import configured

    return configured(args.scenario, getattr(args, "controller", None), args.set)


def _serve(args) -> int:
    import signal

    from .base import Terminated, _terminate
    from .server import SimulatedRig

    scenario = _scenario(args)
    rig = SimulatedRig(scenario, args.host, args.port, args.realtime_factor, args.watchdog,
                       args.log)  # fmt: skip
    if args.realtime_priority:
        from .realtime import realtime_setup

        for line in realtime_setup(cpu=0):
            print(line, file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, _terminate)
    with contextlib.suppress(KeyboardInterrupt, Terminated):
        rig.serve()
    return 0


def save_run(run, scenario, out: Path) -> list[str]:
    """The rig run's CSV, JSON summary (with ``rig``, ``timing`` and ``drops``), response
    and timing figures in ``out``, named as ``heli3dof run --out`` names them."""
    from ..plots import response_figure, save_png
    from ..scenario import scenario_toml
    from .figures import timing_figure

    result = run.result
    stem = file_stem(scenario.name, scenario.controller.name)
    files = [str(result.to_csv(out / f"{stem}.csv"))]
    try:
        toml = scenario_toml(scenario)
    except Exception:  # noqa: BLE001 - a user controller that is not a dataclass
        toml = None
    summary = result.summary(scenario.events(), scenario_toml=toml)
    summary |= {"outcome": run.outcome, "rig": run.rig, "timing": run.timing,
                "drops": run.drops, "realtime": run.notes}  # fmt: skip
    with atomic_write(out / f"{stem}.json") as fh:
        json.dump(jsonable(summary, inf_as_string=True), fh, indent=2)
    files.append(str(out / f"{stem}.json"))
    jumps = [j.time for j in scenario.disturbances.jumps]
    files.append(str(save_png(response_figure(result, events=jumps), out / f"{stem}.png")))
    if run.record is not None and run.record.rows:
        figure = timing_figure(run.record, title=f"{scenario.name} [{scenario.controller.name}]")
        files.append(str(save_png(figure, out / f"{stem}-timing.png")))
    return files


def _hil(args) -> int:
    from ..analysis.rows import result_row
    from .base import Terminated, open_rig
    from .hil import run_hil

    rig = open_rig(args.rig)
    scenario = _scenario(args)
    if args.duration is not None:
        from ..validate import number

        duration = number(args.duration, "--duration [s]", positive=True)
        scenario = dataclasses.replace(scenario, duration=duration)
    import signal

    from .base import _terminate

    # SIGTERM raises Terminated from here on (the loop records it; before it nothing ran)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        run = run_hil(scenario, rig, realtime_priority=args.realtime_priority,
                      progress=lambda line: print(line, file=sys.stderr, flush=True))  # fmt: skip
    except Terminated:
        print("heli3dof: terminated (SIGTERM) before the run started", file=sys.stderr)
        return 143
    out = Path(args.out)
    interrupted, terminated = [], []  # a Ctrl-C now waits for the record, a SIGTERM to the end
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    signal.signal(signal.SIGTERM, lambda *_: terminated.append(True))
    try:
        files = save_run(run, scenario, out)
    finally:
        signal.signal(signal.SIGINT, previous)
    m = result_row(run.result, scenario.events())
    timing = run.timing
    if args.json:
        summary = {"scenario": scenario.name, "controller": scenario.controller.name,
                   "rig": args.rig, "outcome": run.outcome, "exit": run.exit_code,
                   **{k: m.pop(k) for k in ("success", "message", "t_fail")},
                   "sigma_e": m["sigma_e"], "sigma_c": m["sigma_c"], "metrics": m,
                   "timing": timing, "drops": run.drops, "files": files}  # fmt: skip
        print(json.dumps(jsonable(summary, inf_as_string=True)))
    else:
        state = {"completed": "ok", "lost": "STOPPED"}.get(run.outcome, run.outcome.upper())
        print(f"{scenario.name} [{scenario.controller.name}] on {args.rig} {state}: "
              f"{run.result.message}")  # fmt: skip
        print(f"  sigma_e = {m['sigma_e']:.4g}   sigma_c = {m['sigma_c']:.4g}")
        print(f"  {timing['ticks']} ticks, {timing['deadline_misses']} deadline misses, "
              f"jitter p50 {1e3 * timing['jitter_p50_s']:.3f} ms, p99 "
              f"{1e3 * timing['jitter_p99_s']:.3f} ms, max {1e3 * timing['jitter_max_s']:.3f} "
              f"ms, compute p99 {1e6 * timing['compute_p99_s']:.0f} µs")  # fmt: skip
        dropped = {k: v for k, v in run.drops.items() if v}
        if dropped:
            print(f"  frames dropped: {dropped}")
        for f in files:
            print(f"  wrote {f}")
    if run.exit_code == 0 and (interrupted or terminated):
        return 143 if terminated else 130
    return run.exit_code


def _replay(args) -> int:
    from .replay import replay

    outcome = replay(Path(args.run_dir), out=Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps(jsonable(outcome, inf_as_string=True)))
    else:
        print(f"{outcome['scenario']} [{outcome['controller']}] rig vs simulation: "
              f"sigma_e rig {outcome['sigma_e_rig']:.4g}, sim {outcome['sigma_e_sim']:.4g} "
              f"(ratio {outcome['sigma_e_ratio']:.3g})")  # fmt: skip
        nrmse = ", ".join(f"{a} {v:.3g}" for a, v in outcome["nrmse"].items())
        print(f"  trajectory NRMSE: {nrmse}")
        print(f"  wrote {outcome['figure']}")
    return 0


def add_parser(sub, parents) -> None:
    """Register ``rig serve``, ``hil`` and ``replay`` on the subparsers ``sub``; ``parents``:
    the shared parsers (``--set`` …) the run-like commands take."""
    rig = sub.add_parser("rig", help="the simulated rig (a scenario's plant over UDP)")
    rig_sub = rig.add_subparsers(dest="rig_command", required=True, metavar="COMMAND")
    serve = rig_sub.add_parser(
        "serve", parents=parents,
        help="serve the scenario's plant in real time on the rig protocol (docs/rig.md)",
    )  # fmt: skip
    serve.add_argument("scenario", metavar="PRESET_OR_FILE.toml")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (127.0.0.1)")
    serve.add_argument("--port", type=int, default=18950, help="UDP port (18950; 0: any free)")
    serve.add_argument("--realtime-factor", type=float, default=1.0, metavar="R",
                       help="rig seconds per wall second (1)")  # fmt: skip
    serve.add_argument("--watchdog", type=float, default=0.05, metavar="S",
                       help="no command for S wall seconds: motors zero (0.05)")  # fmt: skip
    serve.add_argument("--log", metavar="FILE", help="write the rig's events (JSON lines)")
    serve.add_argument("--realtime-priority", action="store_true",
                       help="SCHED_FIFO and one CPU where permitted")  # fmt: skip
    serve.set_defaults(func=_serve)

    hil = sub.add_parser("hil", parents=parents,
                         help="run a controller on a rig in real time (udp, quanser)")  # fmt: skip
    hil.add_argument("scenario", metavar="PRESET_OR_FILE.toml")
    hil.add_argument("--rig", required=True, metavar="URI",
                     help="udp://HOST:PORT or quanser://CARD/ID (docs/rig.md)")  # fmt: skip
    hil.add_argument(
        "--controller",
        metavar="NAME",
        help="a registry name (heli3dof list --controllers) or module:Class",
    )
    hil.add_argument("--duration", type=float, metavar="S", help="seconds (the scenario's)")
    hil.add_argument("--out", default="hil", metavar="DIR",
                     help="write the record: CSV, JSON, figures (hil/)")  # fmt: skip
    hil.add_argument("--json", action="store_true", help="print one JSON object")
    hil.add_argument("--realtime-priority", action="store_true",
                     help="SCHED_FIFO and one CPU where permitted")  # fmt: skip
    hil.set_defaults(func=_hil)

    rep = sub.add_parser("replay", help="a rig run against its simulation: overlay, σ_e, NRMSE")
    rep.add_argument("run_dir", metavar="RUN_DIR", help="the --out folder of heli3dof hil")
    rep.add_argument("--out", metavar="DIR", help="where the figure goes (RUN_DIR)")
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    rep.set_defaults(func=_replay)

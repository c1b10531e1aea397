"""The ``heli3dof`` command: list presets, run one scenario, reproduce the paper."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import sys
import warnings
from pathlib import Path
from typing import Any

# Only the standard library at the top: a Ctrl-C while the rest imports is caught by main().

#: Exit status of ``heli3dof run`` when the run lost control (its files are written all the same).
LOST_CONTROL = 3
EXIT_STATUS = (
    "exit status: 0 done (run: the run kept control), 2 bad input (one line "
    "'heli3dof: error: ...'), 3 run: the run lost control (its output is written all the "
    "same), 130 interrupted (Ctrl-C)"
)


def _list(args) -> int:
    from .controllers.registry import CONTROLLERS, describe

    if not args.controllers:
        from .scenario import PRESETS

        width = max(map(len, PRESETS))
        print("presets (heli3dof run NAME):")
        for name, s in PRESETS.items():
            print(f"  {name:<{width}}  {s.figure:<10}  {s.description}")
        print("controllers (--controller NAME, or module:Class for your own):")
    width = max(map(len, CONTROLLERS))
    for name in CONTROLLERS:
        print(f"  {name:<{width}}  {describe(name)}")
    return 0


def _scenario(args):
    """The scenario of ``args.scenario`` with ``--controller`` and ``--set`` applied."""
    from .scenario.files import configured

    return configured(args.scenario, getattr(args, "controller", None), args.set)


def _command_line(args) -> str:
    return " ".join(["heli3dof", *(sys.argv[1:] if args.argv is None else args.argv)])


def _toml(scenario) -> str | None:
    """The scenario file that rebuilds ``scenario`` (None, with a warning, if it cannot be
    written: e.g. a user controller that is not a dataclass)."""
    from .errors import Heli3dofError, Heli3dofWarning
    from .scenario import scenario_toml

    try:
        return scenario_toml(scenario)
    except Heli3dofError as exc:
        warnings.warn(f"the JSON summary holds no scenario_toml: {exc}", Heli3dofWarning,
                      stacklevel=2)  # fmt: skip
        return None


def _run(args) -> int:
    from .analysis.rows import result_row
    from .io import jsonable, out_file, out_folder

    out = out_folder(args.out)
    scenario = _scenario(args)
    if args.dump_toml:
        from .scenario import scenario_toml

        header = (
            f"Scenario {scenario.name!r}, controller {scenario.controller.name!r}, fully "
            f"resolved from: {_command_line(args)}\nRerun it: heli3dof run <this file>"
        )
        sys.stdout.write(scenario_toml(scenario, header))
        return 0
    result = scenario.run()
    events = scenario.events()
    m = result_row(result, events)
    summary = {
        "scenario": scenario.name,
        "controller": scenario.controller.name,
        **{k: m.pop(k) for k in ("success", "message", "t_fail", "tracked", "tracking")},
        "sigma_e": m["sigma_e"],
        "sigma_c": m["sigma_c"],
        "sigma_e_axes": {a: m[f"sigma_e_{a}"] for a in ("eps", "psi", "theta")},
        "sigma_c_parts": {a: m[f"sigma_c_{a}"] for a in ("v1", "v2", "u2")},
        "metrics": m,
    }
    names = (scenario.name, scenario.controller.name)
    if out is not None:
        summary["files"] = [
            str(result.to_csv(out_file(out, *names, suffix=".csv"))),
            str(result.to_json(out_file(out, *names, suffix=".json"), events,
                               scenario_toml=_toml(scenario))),
        ]  # fmt: skip
    if args.plot:
        from .plots import response_figure, save_png

        jumps = [j.time for j in scenario.disturbances.jumps]
        figure = response_figure(result, events=jumps)
        png = save_png(figure, out_file(out or ".", *names, suffix=".png"))
        summary.setdefault("files", []).append(str(png))
    if args.json:
        print(json.dumps(jsonable(summary, inf_as_string=True)))
    else:
        state = "ok" if summary["success"] else "LOST CONTROL"
        print(f"{scenario.name} [{scenario.controller.name}] {state}: {summary['message']}; "
              f"{summary['tracking']}")  # fmt: skip
        print(f"  sigma_e = {m['sigma_e']:.4g}   sigma_c = {m['sigma_c']:.4g}")
        if "actuator_saturated" in result.signals:  # realistic plant or sensors
            print(f"  controller saturated {100 * m['saturation_fraction']:.1f} %   "
                  f"motors clipped {100 * m['actuator_saturation']:.1f} %")  # fmt: skip
        for f in summary.get("files", []):
            print(f"  wrote {f}")
    return 0 if result.success else LOST_CONTROL


def _compare(args) -> int:
    from .controllers.registry import check_names
    from .io import jsonable, out_folder
    from .scenario import resolve
    from .studies.compare import DEFAULT_CONTROLLERS, run_comparison, write_comparison

    names = (
        DEFAULT_CONTROLLERS
        if args.controllers is None
        else check_names(n.strip() for n in args.controllers.split(",") if n.strip())
    )
    out = out_folder(args.out)
    scenarios = [resolve(s) for s in (args.scenarios or ["nominal"])]
    comparison = run_comparison(scenarios, names, overrides=args.set or ())
    files = [str(p) for p in write_comparison(comparison, out)] if out is not None else []
    if args.json:
        print(json.dumps(jsonable({"rows": comparison.rows, "files": files})))
    else:
        from .studies.compare import table_markdown

        print(table_markdown(comparison.rows), end="")
        for f in files:
            print(f"wrote {f}")
    return 0


def _animate(args) -> int:
    from .animation import animate

    if args.scenario.endswith(".csv"):
        if args.controller or args.set:
            from .errors import ConfigError

            raise ConfigError("--controller and --set go with a preset or scenario file, not a CSV")
        source = args.scenario
    else:
        source = _scenario(args).run()
    path = animate(source, args.out, fps=args.fps, speed=args.speed, dpi=args.dpi,
                   quality=args.quality, progress=sys.stderr)  # fmt: skip
    print(f"wrote {path}")
    return 0


def _reproduce(args) -> int:
    from .io import out_folder
    from .report import reproduce

    path = reproduce(out_folder(args.out), progress=lambda msg: print(msg, flush=True))
    print(f"report: {path}")
    return 0


def _sweep(args) -> int:
    from .api import sweep_spec
    from .errors import ConfigError
    from .io import out_file, out_folder

    out_folder(args.out)
    spec, spec_text = sweep_spec(args.spec, args.set or ())
    if args.runs is not None:
        spec = spec.with_runs(args.runs)
    if args.export_run is not None:
        from .io import atomic_write

        given = [f for f, on in (("--workers", args.workers is not None),
                                 ("--dask", args.dask is not None), ("--resume", args.resume),
                                 ("--no-figures", args.no_figures))
                 if on]  # fmt: skip
        if given:
            raise ConfigError(f"{', '.join(given)} go(es) with a sweep run, not --export-run")
        from .scenario import scenario_toml
        from .sweep.sampling import run_scenario

        name = args.controller or spec.controllers[0]
        scenario = run_scenario(spec, args.export_run, name)
        header = (
            f"Run {args.export_run} of sweep {spec.name!r} ({args.spec}, master seed "
            f"{spec.seed}), controller {name}.\nRerun it: heli3dof run <this file>"
        )
        text = scenario_toml(scenario, header)
        if args.out:
            with atomic_write(args.out) as fh:
                fh.write(text)
            print(f"wrote {args.out}")
        else:
            sys.stdout.write(text)
        return 0
    if args.controller:
        raise ConfigError("--controller goes with --export-run")
    from .sweep import run_sweep

    out = Path(args.out or out_file("sweeps", Path(args.spec).stem))
    outcome = run_sweep(
        spec, out, resume=args.resume, workers=args.workers, dask=args.dask,
        progress=None if args.quiet else sys.stderr, spec_text=spec_text,
        figures=not args.no_figures,
    )  # fmt: skip
    for row in outcome.summary:
        print(
            f"{row['controller']}: {row['successes']}/{row['runs']} kept control "
            f"({row['lost_control']} lost, {row['invalid_samples']} invalid), "
            f"sigma_e median {row['sigma_e_q50']:.4g} (q95 {row['sigma_e_q95']:.4g}), "
            f"sigma_c median {row['sigma_c_q50']:.4g}"
        )
    print(f"{outcome.rows} rows in {out / 'runs'} ({outcome.computed_chunks} chunks run now)")
    for f in outcome.files:
        print(f"wrote {f}")
    return 0


def parser() -> argparse.ArgumentParser:
    from .sim.checks import DEFAULT

    p = argparse.ArgumentParser(
        prog="heli3dof",
        description="Simulate the 3-DOF helicopter under the paper's adaptive controller.",
        epilog=EXIT_STATUS,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    lst = sub.add_parser("list", help="list the scenario presets and the controllers")
    lst.add_argument("--controllers", action="store_true", help="only the controllers")
    lst.set_defaults(func=_list)
    overrides = argparse.ArgumentParser(add_help=False)
    overrides.add_argument(
        "--set", action="append", metavar="PATH=VALUE",
        help="override one value by its dotted path (plant.M_h=1.6, controller.K[0]=30, "
             "x0.eps=0.1, reference.psi[0].levels[1]=-0.2, duration=5); VALUE is TOML; "
             "repeatable",
    )  # fmt: skip
    limits = argparse.ArgumentParser(add_help=False)
    limits.add_argument(
        "--max-memory",
        type=float,
        metavar="GIB",
        help=f"memory budget of one engine call (default {DEFAULT.max_memory / 2**30:g})",
    )
    limits.add_argument(
        "--max-steps",
        type=float,
        metavar="N",
        help=f"RK4 steps budget of one engine call (default {DEFAULT.max_steps:g})",
    )
    run = sub.add_parser("run", help="run one preset or scenario file",
                         parents=[limits, overrides], epilog=EXIT_STATUS)  # fmt: skip
    run.add_argument("scenario", metavar="PRESET_OR_FILE.toml")
    run.add_argument(
        "--controller",
        metavar="NAME",
        help="a registry name (heli3dof list --controllers) or module:Class",
    )
    run.add_argument("--out", metavar="DIR", help="write the time series (CSV) and summary (JSON)")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.add_argument(
        "--plot",
        action="store_true",
        help="write the Fig. 4-style figure (PNG) beside the CSV (--out, else .)",
    )
    run.add_argument(
        "--dump-toml",
        action="store_true",
        help="print the fully resolved scenario as a scenario file; do not run",
    )
    run.set_defaults(func=_run)
    cmp = sub.add_parser("compare", help="run several controllers side by side (Fig. 9)",
                         parents=[limits, overrides])  # fmt: skip
    cmp.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="presets or files (nominal)")
    cmp.add_argument(
        "--controllers",
        metavar="A,B,C",
        help="comma-separated registry names or module:Class (six built-in)",
    )
    cmp.add_argument("--out", metavar="DIR", help="write compare.csv, compare.md and figures")
    cmp.add_argument("--json", action="store_true", help="print one JSON object")
    cmp.set_defaults(func=_compare)
    swp = sub.add_parser("sweep", help="Monte Carlo / grid sweep from a sweep file (Parquet rows)",
                         parents=[limits, overrides])  # fmt: skip
    swp.add_argument("spec", metavar="SPEC.toml")
    swp.add_argument("--out", metavar="DIR", help="output folder (sweeps/<spec>/); a file with -e")
    swp.add_argument("--runs", type=int, metavar="N", help="override runs (draws per grid point)")
    swp.add_argument("--workers", type=int, metavar="N", help="threads (local) or Dask workers")
    swp.add_argument("--dask", metavar="ADDRESS|local", help="Dask: local or tcp://host:port")
    swp.add_argument("--resume", action="store_true", help="complete the sweep in --out")
    swp.add_argument("-e", "--export-run", type=int, metavar="I", help="print run I as a scenario")
    swp.add_argument("--controller", metavar="NAME", help="with --export-run (the first)")
    swp.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    swp.add_argument(
        "--no-figures",
        action="store_true",
        help="rows and summary only, no PNG figures (a headless or large sweep)",
    )
    swp.set_defaults(func=_sweep)
    ani = sub.add_parser("animate", help="animate a run: 3-D helicopter, errors, rotor forces",
                         parents=[limits, overrides])  # fmt: skip
    ani.add_argument("scenario", metavar="PRESET|FILE.toml|RUN.csv")
    ani.add_argument("--out", required=True, metavar="FILE", help=".gif, .mp4 (ffmpeg) or .html")
    ani.add_argument("--controller", metavar="NAME", help="a registry name or module:Class")
    ani.add_argument(
        "--quality", choices=("draft", "normal", "high"), default="normal",
        help="size against smoothness: draft (8 fps, 60 dpi), normal (10 fps, 80 dpi; the 20 "
             "s tour GIF ≈ 1.5 MB), high (25 fps, 110 dpi); --fps and --dpi override it",
    )  # fmt: skip
    ani.add_argument("--fps", type=float, help="frames per second (from --quality)")
    ani.add_argument("--speed", type=float, default=1.0, help="seconds of run per second (1)")
    ani.add_argument("--dpi", type=int, help="resolution, 10..400 (from --quality)")
    ani.set_defaults(func=_animate)
    rep = sub.add_parser("reproduce", help="run every experiment of Sec. 4 and write the report")
    rep.add_argument("--out", metavar="DIR", default="results", help="output folder (results/)")
    rep.set_defaults(func=_reproduce)
    from .rig.commands import add_parser as add_rig_commands

    add_rig_commands(sub, [limits, overrides])
    from .tune.commands import add_parser as add_tune

    add_tune(sub, [limits, overrides])
    from .report.study import add_parser as add_study_parser  # the comparative study

    add_study_parser(sub)
    from .identification.commands import add_parsers as identify_parsers

    identify_parsers(sub, {"overrides": overrides})
    return p


def _budget(args):
    """The engine budget with the command line's --max-memory / --max-steps."""
    from .sim.checks import DEFAULT
    from .validate import number

    changes: dict[str, Any] = {}
    if getattr(args, "max_memory", None) is not None:
        changes["max_memory"] = number(args.max_memory, "--max-memory [GiB]", positive=True) * 2**30
    if getattr(args, "max_steps", None) is not None:
        changes["max_steps"] = number(args.max_steps, "--max-steps", positive=True)
    return dataclasses.replace(DEFAULT, **changes)


def _warn(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"heli3dof: warning: {message}", file=sys.stderr)


@contextlib.contextmanager
def _compile_guards(args):
    """The line on stderr when numba compiles a kernel (``compiling.compile_notice``) and no
    Ctrl-C lost (``compiling.keep_interrupts``: one Python swallowed is raised again at the
    next compile or compiled call, or by the check it yields, called when the command
    returns); ``list`` simulates nothing and does not import numba."""
    if args.command == "list":
        yield lambda: None
        return
    from .compiling import compile_notice, keep_interrupts, raise_swallowed

    with compile_notice(sys.stderr), keep_interrupts():
        yield raise_swallowed


#: The exit status of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
INTERRUPTED = 130


def interrupted(exc: BaseException | None) -> bool:
    """Whether ``exc`` is a Ctrl-C: a ``KeyboardInterrupt``, or the ``SystemError`` numba's
    dispatcher raises when a compiled call returns with one pending ("returned a result with
    an exception set"), found through the exception's cause/context chain."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupt_advice(args) -> str:
    """The true next step after a Ctrl-C: resuming a sweep only when its folder holds one."""
    if getattr(args, "command", None) != "sweep" or getattr(args, "export_run", None) is not None:
        return ""
    from .sweep.store import MANIFEST

    out = Path(args.out or Path("sweeps") / Path(args.spec).stem)
    if (out / MANIFEST).is_file():
        return f"; complete it with --resume --out {out}"
    return f"; nothing was kept in {out}, run the command again to start over"


def main(argv=None) -> int:
    """The command line; returns the exit status (0 ok, 2 bad input, 3 a run lost control,
    130 interrupted)."""
    holder: list = []  # the parsed arguments, once there are some
    try:
        with _no_logs_of_the_interrupt():
            status = _main(argv, holder)
    except BaseException as exc:
        if not interrupted(exc):
            raise
        with contextlib.suppress(BaseException):
            advice = _interrupt_advice(holder[0]) if holder else ""
            print(f"heli3dof: interrupted{advice}", file=sys.stderr, flush=True)
        status = INTERRUPTED
    if status == INTERRUPTED:
        _interrupt_handled()
    return status


def _not_caused_by_interrupt(record: logging.LogRecord) -> bool:
    """False for a log record about an error a Ctrl-C caused: SQLAlchemy logs "Error closing
    cursor" with a traceback when the interrupt lands in a query of ``tune``'s study; the
    command's one line says what happened."""
    return not (record.exc_info and interrupted(record.exc_info[1]))


@contextlib.contextmanager
def _no_logs_of_the_interrupt():
    """``_not_caused_by_interrupt`` on the handlers a library's record reaches: the root
    logger's and Python's last resort (stderr, when logging is not configured)."""
    handlers = [h for h in (*logging.getLogger().handlers, logging.lastResort) if h is not None]
    for h in handlers:
        h.addFilter(_not_caused_by_interrupt)
    try:
        yield
    finally:
        for h in handlers:
            h.removeFilter(_not_caused_by_interrupt)


def _interrupt_handled() -> None:
    """Tell CPython that the Ctrl-C was handled. An interrupt that passed through ``exec`` or
    ``eval`` (dataclasses, namedtuple, numpy and scipy run code so while importing) stays
    marked unhandled however it was caught, and ``python -m heli3dof`` then dies by SIGINT
    instead of exiting with 130; evaluating any code clears the mark."""
    exec("")


def _main(argv, holder: list) -> int:
    from .errors import Heli3dofError, Heli3dofWarning
    from .sim.checks import budget_of

    args = parser().parse_args(argv)
    args.argv = None if argv is None else list(argv)
    holder.append(args)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("once", Heli3dofWarning)
            warnings.showwarning = _warn
            with budget_of(_budget(args)), _compile_guards(args) as raise_swallowed:
                status = args.func(args)
                if status != INTERRUPTED:
                    raise_swallowed()
            return status
    except (Heli3dofError, OSError) as exc:
        if interrupted(exc):
            raise
        if isinstance(exc, Heli3dofError):
            print(f"heli3dof: error: {exc}", file=sys.stderr)
            return 2
        print(
            f"heli3dof: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "),
            file=sys.stderr,
        )
        return 2


if __name__ == "__main__":
    sys.exit(main())

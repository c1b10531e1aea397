"""The ``heli3dof excite`` and ``heli3dof identify`` commands (registered by ``cli``)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import ConfigError
from ..io import atomic_write, jsonable


def _excite(args) -> int:
    import dataclasses

    from ..controllers import make_controller
    from ..scenario import resolve, scenario_toml
    from ..scenario.paths import override
    from .excite import dry_run, excitation

    base = resolve(args.base)
    controller = make_controller(args.controller) if args.controller else None
    scenario = excitation(base, duration=args.duration, seed=args.seed, controller=controller)
    if args.set:
        scenario = override(scenario, args.set)
    scenario = dataclasses.replace(scenario, name=scenario.name)
    check = dry_run(scenario)
    stops = (
        f"roll stop {check['roll_stop']:.3g}" if check["roll_stop"] else "no roll stop",
        f"pitch stop {check['pitch_stop']:.3g}" if check["pitch_stop"] else "no pitch stop",
    )
    line = (f"|eps| <= {check['max_abs_eps']:.3f} rad ({stops[0]}), |theta| <= "
            f"{check['max_abs_theta']:.3f} rad ({stops[1]}), motors clipped "
            f"{100 * check['motors_clipped']:.1f} %")  # fmt: skip
    if not check["success"]:
        raise ConfigError(
            f"the experiment loses control on {args.base}'s model ({check['message']}; {line});"
            f" nothing written: try another --controller or --seed"
        )
    header = (
        f"Excitation experiment for a rig like {args.base!r}: heli3dof excite "
        f"{' '.join(sys.argv[2:]) if args.argv is None else ' '.join(args.argv[1:])}\n"
        f"Run it: heli3dof run <this file> --out DIR (or on a rig: heli3dof hil), then "
        f"heli3dof identify DIR/*.csv"
    )
    with atomic_write(args.out) as fh:
        fh.write(scenario_toml(scenario, header))
    print(f"{scenario.name} [{scenario.controller.name}] {scenario.duration:g} s, seed "
          f"{scenario.seed}: dry run on {args.base}'s model kept control; {line}")  # fmt: skip
    print(f"  wrote {args.out}")
    return 0


def _floats(text: str, what: str, n: int) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}")
    return values


def _identify(args) -> int:
    from . import identify

    lengths = _floats(args.lengths, "--lengths", 3) if args.lengths else None
    result = identify(args.records, model=args.model, holdout=args.holdout, lengths=lengths,
                      clip=args.clip, delay=args.delay)  # fmt: skip
    doc = result.as_dict()
    if args.out:
        doc["files"] = [str(p) for p in result.write(Path(args.out))]
    if args.json:
        print(json.dumps(jsonable(doc)))
        return 0
    print(result.table(), end="")
    o = result.outcome
    print(f"{o.samples['train']} training and {o.samples['holdout']} held-out samples, "
          f"fitted in {o.seconds:.1f} s ({o.evaluations} evaluations)")  # fmt: skip
    for f in doc.get("files", []):
        print(f"  wrote {f}")
    return 0


def add_parsers(sub, parents) -> None:
    """Register ``excite`` and ``identify`` on the subparsers ``sub``; ``parents``: the
    shared option parsers ({"overrides": …})."""
    exc = sub.add_parser(
        "excite", help="write an excitation experiment (a scenario file) for identification",
        parents=[parents["overrides"]],
    )  # fmt: skip
    exc.add_argument("base", metavar="BASE", help="a preset or scenario file: the rig it is for")
    exc.add_argument("--duration", type=float, default=60.0, help="seconds (60)")
    exc.add_argument("--seed", type=int, default=0, help="draws the reference (0)")
    exc.add_argument("--controller", metavar="NAME",
                     help="the loop's controller (BASE's if adaptive-lab or LQR, else "
                          "adaptive-lab of BASE's motor family)")  # fmt: skip
    exc.add_argument("--out", required=True, metavar="EXP.toml", help="the scenario file")
    exc.set_defaults(func=_excite)
    idf = sub.add_parser("identify", help="fit the plant to recorded runs (CSV)")
    idf.add_argument("records", nargs="+", metavar="RECORD.csv")
    idf.add_argument(
        "--model",
        default="lab",
        choices=("ideal", "lab"),
        help="ideal: Eq. 1; lab: with friction, rotor lag, gyroscopic terms (lab)",
    )
    idf.add_argument(
        "--holdout",
        type=float,
        default=0.3,
        help="fraction of each record's end kept for validation (0.3)",
    )
    idf.add_argument(
        "--clip",
        type=float,
        default=3.0,
        help="seconds simulated from each fitted initial state (3)",
    )
    idf.add_argument("--delay", type=int, help="measurement delay [samples] if known")
    idf.add_argument(
        "--lengths",
        metavar="LA,LW,LH",
        help="the rig's arm lengths [m] for the plant file (Quanser's)",
    )
    idf.add_argument("--out", metavar="DIR", help="write plant.toml, identification.json, "
                                                  "identify.png")  # fmt: skip
    idf.add_argument("--json", action="store_true", help="print one JSON object")
    idf.set_defaults(func=_identify)

"""``nhpark``: the command line (contract in README.md and docs/architecture.md, "CLI").

::

    nhpark systems [--json]
    nhpark controllers [--system S] [--json]
    nhpark run --system S [--controller C] [--env kinematic|mujoco]
               [--case NAME | --x0 a,b,... | --scenario FILE.toml [--name NAME]]
               [--t-final SEC] [--tol TOL] [--param k=v ...] [--env-option k=v ...]
               [--record PATH.rrd] [--plot PATH.png] [--json] [--strict] [--max-wall SECONDS]
               [--quiet]
    nhpark validate --system S [--json]
    nhpark snapshot RUN.rrd OUT.png [--verbose]

Exit status: 0 when the command did its job (a run that ends without converging still did:
its status is in the output; ``--strict`` makes it exit 1 then; a recording that could not be
written or an operating-system error also gives 1), 2 for bad arguments or a bad
start (``bad_input``; the message names the valid choices), 130 when interrupted, 3 for an
internal error (one line; ``--debug`` shows the traceback). No command prints a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from pathlib import Path
from typing import Any, Sequence

from experiments.arguments import UsageError, parse_params, parse_x0

__all__ = ["main", "parse_params", "parse_x0"]

EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
EXIT_INTERNAL = 3


# -- commands -------------------------------------------------------------------------------


def _print_json(obj: Any) -> None:
    print(json.dumps(obj, indent=2, default=_json_default))


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return str(obj)


def _system_or_error(name: str):
    from envs import systems

    try:
        return systems.get(name)
    except systems.UnknownSystemError as exc:
        raise UsageError(str(exc)) from None


def _describe_system(system) -> dict:
    from controllers import lie
    from experiments import scenarios

    rank = lie.rank_condition(system, n_samples=100, seed=0)
    out = system.describe()
    out["rank_condition"] = {
        "holds": rank.holds,
        "fields": list(rank.field_names),
        "n_samples": rank.n_samples,
        "n_failures": rank.n_failures,
        "min_relative_singular_value": rank.min_relative_singular_value,
    }
    depth = system.nilpotent_depth
    out["nilpotent"] = "not nilpotent" if depth is None else f"nilpotent, depth {depth}"
    out["case_names"] = scenarios.case_names(system.name)
    return out


def cmd_systems(args: argparse.Namespace) -> int:
    from envs import systems

    described = [_describe_system(s) for s in systems.all_systems()]
    if args.json:
        _print_json(described)
        return EXIT_OK
    for d in described:
        rank = d["rank_condition"]
        print(f"{d['name']}: {d['title']}  (n={d['n']}, m={d['m']})")
        print(f"  states: {', '.join(s['name'] for s in d['states'])}")
        print(f"  inputs: {', '.join(s['name'] for s in d['inputs'])}")
        for k, g in enumerate(d["fields"], 1):
            print(f"  g{k} = ({', '.join(g)})")
        print(f"  rank condition ({', '.join(rank['fields'])}): "
              f"{'holds' if rank['holds'] else 'FAILS'} at {rank['n_samples']} sampled states")
        print(f"  {d['nilpotent']}; domain: {'; '.join(d['domain']) or 'all of R^n'}")
        print(f"  cases: {', '.join(d['case_names']) or 'none'}")
    return EXIT_OK


def cmd_controllers(args: argparse.Namespace) -> int:
    import controllers

    if args.system is not None:
        _system_or_error(args.system)
    entries = [e.describe() for e in controllers.pairs()
               if args.system is None or e.system == args.system]
    if args.json:
        _print_json(entries)
        return EXIT_OK
    if not entries:
        print("no controllers registered" + (f" for {args.system}" if args.system else ""))
    for e in entries:
        defaults = ", ".join(f"{k}={v}" for k, v in e["defaults"].items())
        print(f"{e['system']:<16} {e['controller']:<22} {e['family']:<12} {e['section']}")
        print(f"{'':16} {e['summary']}" + (f"  [{defaults}]" if defaults else ""))
    return EXIT_OK


def _scenario_from_args(args: argparse.Namespace):
    from experiments import scenarios

    given = [name for name, v in (("--case", args.case), ("--x0", args.x0),
                                  ("--scenario", args.scenario)) if v is not None]
    if len(given) > 1:
        raise UsageError(f"give at most one of --case, --x0, --scenario (got {', '.join(given)})")
    if args.name is not None and args.scenario is None:
        raise UsageError("--name selects a scenario of a --scenario file")
    overrides = {
        "controller": args.controller,
        "params": parse_params(args.param, "--param") or None,
        "backend": args.env,
        "backend_options": _backend_options(args),
        "t_final": args.t_final,
        "tol": args.tol,
    }
    try:
        if args.scenario is not None:
            return _from_file(args, overrides)
        if args.system is None:
            raise UsageError("--system is required (or --scenario FILE); valid systems: "
                             + ", ".join(_systems_names()))
        _system_or_error(args.system)
        x0 = parse_x0(args.x0) if args.x0 is not None else None
        return scenarios.resolve(args.system, case=args.case, x0=x0,
                                 **{k: v for k, v in overrides.items()})
    except scenarios.ScenarioError as exc:
        raise UsageError(str(exc)) from None


def _backend_options(args: argparse.Namespace) -> dict | None:
    """``--env-option`` values, with ``--sensing`` and ``--sensing-seed`` among them."""
    options = parse_params(args.env_option, "--env-option") or {}
    if getattr(args, "sensing", None) is not None:
        options["sensing"] = args.sensing
    if getattr(args, "sensing_seed", None) is not None:
        options["sensing_seed"] = args.sensing_seed
    if getattr(args, "scene", None) is not None:
        options["scene"] = args.scene
    from envs.scenes import SCENE_OPTIONS

    valid = [k for k in SCENE_OPTIONS if k != "scene"]
    for key, value in parse_params(getattr(args, "scene_option", None), "--scene-option").items():
        if key not in valid:
            raise UsageError(f"--scene-option: unknown option {key!r}; valid: "
                             f"{', '.join(valid)}")
        options[key] = value
    return options or None


def _systems_names() -> list[str]:
    from envs import systems

    return systems.names()


def _from_file(args: argparse.Namespace, overrides: dict):
    from experiments import scenarios

    found = scenarios.load_toml(args.scenario)
    if args.name is not None:
        chosen = [s for s in found if s.case == args.name]
        if not chosen:
            raise UsageError(f"no scenario named {args.name!r} in {args.scenario}; valid: "
                             f"{', '.join(s.case for s in found)}")
        scenario = chosen[0]
    elif len(found) == 1:
        scenario = found[0]
    else:
        raise UsageError(f"{args.scenario} holds {len(found)} scenarios; pick one with --name "
                         f"({', '.join(s.case for s in found)})")
    if args.system is not None and args.system != scenario.system:
        raise UsageError(f"--system {args.system} contradicts the scenario's system "
                         f"{scenario.system!r}")
    return scenarios.override(scenario, **overrides)


def _format_summary(s: dict) -> str:
    def num(v: Any, unit: str = "", fmt: str = ".4g") -> str:
        if v is None:
            return "n/a"
        return f"{v:{fmt}}{unit}" if isinstance(v, (int, float)) else str(v)

    final = ", ".join(f"{k}={v:.3g}" for k, v in (s["final_error_per_state"] or {}).items()
                      if v is not None)
    lines = [
        f"{s['system']} / {s['controller']} on {s['env']}, case {s['case']}, x0 = {s['x0']}",
        f"  status        {s['status']}: {s['reason']}",
        f"  final error   {num(s['final_error'])}  ({final})",
        f"  converged at  {num(s['t_converged'], ' s')}   (tol {s['tol']:g})",
        f"  phases        {s['n_switches']} switches, {s['cusps']} cusps",
        f"  path length   {num(s['path_length'], ' m')}   effort {num(s['effort'])}",
        f"  wheel slip    max {num(s['max_slip'], ' m/s')}, rms {num(s['slip_rms'], ' m/s')}",
    ]
    if s.get("interception_error_max") is not None:
        lines.append(f"  interception  max error {num(s['interception_error_max'])}")
    if s.get("collisions") is not None:
        lines.append(f"  scene         {s['scene']}: {s['collisions']} collisions, min clearance "
                     f"{num(s['min_clearance'], ' m')}")
    if s.get("sensing"):
        e = s["sensing"]
        lines.append(f"  sensing       {e['mode']}: estimate off by max {num(e.get('position_error_max'), ' m')}, "
                     f"{num(e.get('heading_error_max'), ' rad')}; fixes used {e['fixes_used']}, "
                     f"rejected {e['fixes_rejected']}")
    lines.append(f"  time          sim {num(s['sim_time'], ' s')}, wall {num(s['wall_time'], ' s')}"
                 f" ({s['n_samples']} samples)")
    if s.get("recording"):
        lines.append(f"  recording     {s['recording']}")
    if s.get("plot"):
        lines.append(f"  plot          {s['plot']}")
    if s.get("recording_error"):
        lines.append(f"  recording     FAILED: {s['recording_error']}")
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    from envs.trajectory import BAD_INPUT, CONVERGED, INTERRUPTED
    from experiments import runner

    scenario = _scenario_from_args(args)
    if args.record is not None:
        _check_writable(Path(args.record))
    if args.plot is not None:
        _check_plot_path(Path(args.plot))
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        result = runner.execute(scenario, record=args.record, max_wall=args.max_wall,
                                progress=not args.quiet)
    except runner.BuildError as exc:  # an unknown controller parameter or env option
        raise UsageError(str(exc)) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = result.summary()
    if args.plot is not None and len(result.trajectory):
        from experiments import plot

        plot.plot_run(result.trajectory, _system_or_error(scenario.system), args.plot,
                      title=plot.title_of(summary))
        summary["plot"] = str(args.plot)
    if args.json:
        _print_json(summary)
    else:
        print(_format_summary(summary))
    if result.status == BAD_INPUT:
        if not args.json:
            print(f"nhpark: error: {result.reason}", file=sys.stderr)
        return EXIT_USAGE
    if summary.get("recording_error"):
        print(f"nhpark: error: {summary['recording_error']}", file=sys.stderr)
        return EXIT_RUN_FAILED
    if result.status == INTERRUPTED:
        return EXIT_INTERRUPTED
    if args.strict and result.status != CONVERGED:
        return EXIT_RUN_FAILED
    return EXIT_OK


def _check_writable(path: Path) -> None:
    """Fail before the run, not after it, when the recording cannot be written."""
    if path.suffix != ".rrd":
        raise UsageError(f"--record: {str(path)!r} must end in .rrd")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"--record: cannot write {str(path)!r}: {exc.strerror}") from None


def _check_plot_path(path: Path) -> None:
    """Fail before the run when the figure cannot be written."""
    from experiments.plot import PLOT_SUFFIXES

    if path.suffix.lower() not in PLOT_SUFFIXES:
        raise UsageError(f"--plot: {str(path)!r} must end in one of {', '.join(PLOT_SUFFIXES)}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"--plot: cannot write {str(path)!r}: {exc.strerror}") from None
def _wall_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number of seconds > 0")
    return value


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt("SIGTERM")


def cmd_validate(args: argparse.Namespace) -> int:
    from envs.vehicles import VEHICLES

    _system_or_error(args.system)
    if args.system not in VEHICLES:
        raise UsageError(f"validate compares a MuJoCo vehicle with its ideal model; valid "
                         f"systems: {', '.join(VEHICLES)}")
    from envs import validate

    result = validate.validate_system(args.system)
    if args.json:
        _print_json(_as_dict(result))
    else:
        print(validate.format_report(result))
    return EXIT_OK


def _as_dict(obj: Any) -> Any:
    import dataclasses

    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    for name in ("to_dict", "as_dict", "summary"):
        if callable(getattr(obj, name, None)):
            return getattr(obj, name)()
    return obj


def cmd_snapshot(args: argparse.Namespace) -> int:
    from experiments import viewer

    try:
        viewer.snapshot(args.recording, args.output, timeout=args.timeout,
                        verbose=args.verbose)
    except viewer.SnapshotError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {args.output}")
    return EXIT_OK


# -- parser ---------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # same format and exit status, no usage spam
        self.print_usage(sys.stderr)
        raise UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="nhpark", description="Parking nonholonomic vehicles by feedback "
                     "(Rehman 1997) on ideal kinematic models and on MuJoCo vehicles.")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error (anywhere on the line)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("systems", help="the catalogue: n, m, fields, rank condition, "
                                       "nilpotency, cases")
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.set_defaults(func=cmd_systems)

    p = sub.add_parser("controllers", help="valid (system, controller) pairs and their "
                                           "thesis sections")
    p.add_argument("--system", help="only this system's controllers")
    p.add_argument("--json", action="store_true", help="print one JSON array")
    p.set_defaults(func=cmd_controllers)

    p = sub.add_parser("run", help="park a system once and print the summary",
                       description="Park a system once (ideal model or MuJoCo) and print the "
                       "summary; --record writes a Rerun recording.")
    p.add_argument("--system", help="catalogue name (see `nhpark systems`)")
    p.add_argument("--controller", help="controller name (default: the system's main one; "
                                        "see `nhpark controllers`), or a user's factory "
                                        "FILE.py:make or package.module:make, called as "
                                        "make(system, backend, **params), or an installed "
                                        "plugin (entry points nhpark.controllers)")
    p.add_argument("--env", choices=("kinematic", "mujoco"), default=None,
                   help="ideal model (default) or MuJoCo physics")
    p.add_argument("--case", help="a thesis case or a parking case (parallel, parallel-right)")
    p.add_argument("--x0", help="custom start, comma-separated in the system's state order "
                                "(write --x0=-1,0,0 when it starts with a minus)")
    p.add_argument("--scenario", help="a TOML scenario file")
    p.add_argument("--name", help="which scenario of the --scenario file")
    p.add_argument("--t-final", type=float, dest="t_final", help="horizon [s] (default 30)")
    p.add_argument("--tol", type=float, help="convergence tolerance on ||x|| "
                                             "(default 1e-6 ideal model, 0.02 MuJoCo)")
    p.add_argument("--param", action="append", metavar="K=V", help="controller parameter")
    p.add_argument("--env-option", action="append", metavar="K=V", dest="env_option",
                   help="option for envs.make (e.g. sample_dt=0.01)")
    p.add_argument("--sensing", choices=("ideal", "odometry", "fused"), default=None,
                   help="what the controller sees on MuJoCo: the true state (default), "
                        "dead reckoning, or an EKF of odometry and pose fixes")
    p.add_argument("--sensing-seed", type=int, dest="sensing_seed", default=None,
                   help="seed of the sensors' noise (default 0)")
    from envs.scenes import SCENES

    p.add_argument("--scene", choices=SCENES, default=None,
                   help="obstacles on MuJoCo: none (default), a parallel slot between two "
                        "parked vehicles with a curb, or a perpendicular bay between two "
                        "parked vehicles with a wall behind")
    p.add_argument("--scene-option", action="append", metavar="K=V", dest="scene_option",
                   help="scene option: length (the slot's, m), width (the bay's, m), "
                        "curb_gap (m)")
    p.add_argument("--record", metavar="PATH.rrd", help="write a Rerun recording")
    p.add_argument("--plot", metavar="PATH.png", help="write a figure of the run (path from "
                   "above with the vehicle's outline, states, inputs, guiding functions; "
                   ".png, .pdf or .svg), no viewer needed")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--strict", action="store_true", help="exit 1 unless the run converged")
    p.add_argument("--max-wall", type=_wall_seconds, dest="max_wall", metavar="SECONDS",
                   help="end the run with status wall_limit after this much wall time")
    p.add_argument("--quiet", action="store_true",
                   help="no progress lines on stderr (shown for runs longer than a few s)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("validate", help="MuJoCo vehicle vs ideal model, open loop: gap, slip")
    p.add_argument("--system", required=True, help="a vehicle")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("snapshot", help="a PNG of a recording, rendered headless by the "
                                        "Rerun viewer")
    p.add_argument("recording", metavar="RUN.rrd")
    p.add_argument("output", metavar="OUT.png")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the viewer")
    p.add_argument("--verbose", action="store_true", help="show the viewer's log lines")
    p.set_defaults(func=cmd_snapshot)

    # Many runs and their report: the subcommands live with their machinery.
    from experiments.atlas import add_atlas_parser
    from experiments.bench.suite import add_bench_parser
    from experiments.report import add_report_parser
    from experiments.slot import add_slot_parser
    from experiments.sweep import add_sweep_parser

    add_sweep_parser(sub)
    add_slot_parser(sub)
    add_report_parser(sub)
    add_bench_parser(sub)
    add_atlas_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``nhpark`` console script; returns the exit status.

    No exception leaves as a traceback: bad input is one ``nhpark: error:`` line (exit 2), an
    operating-system error (a full disk, a missing permission) one line naming the file
    (exit 1), anything else an internal error with the exception's one-line summary and the
    command (exit 3); ``--debug`` (anywhere on the line) prints the traceback instead.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    # The Rerun SDK's own warnings (e.g. after a failed write) would add lines to the one that
    # reports the failure; its errors still show. A RUST_LOG the user set is kept.
    os.environ.setdefault("RUST_LOG", "error")
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "func", None) is None:
            parser.print_help(sys.stderr)
            raise UsageError("give a command: systems, controllers, run, validate, snapshot, "
                             "sweep, report, bench, atlas")
        return args.func(args)
    except UsageError as exc:
        print(f"nhpark: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("nhpark: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # `nhpark systems | head`
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - the one place that turns any failure into a line
        if debug:
            raise
        return _report_failure(exc, argv)


def _report_failure(exc: Exception, argv: Sequence[str]) -> int:
    """One line for an exception no command handled (see :func:`main`)."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f" {exc.filename!s}" if exc.filename else ""
        print(f"nhpark: error:{where}: {exc.strerror}", file=sys.stderr)
        return EXIT_RUN_FAILED
    text = str(exc).strip()
    summary = f"{type(exc).__name__}: {text.splitlines()[0] if text else 'no message'}"
    print(f"nhpark: internal error: {summary} (command: nhpark {' '.join(argv)}); rerun with "
          f"--debug for the traceback", file=sys.stderr)
    return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())

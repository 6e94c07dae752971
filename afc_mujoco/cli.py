"""``afc-mujoco``: the command line, a thin layer over :func:`simulate`.

Exit codes: 0 success; 2 bad input (scenario, override, MJCF, output folder) --
one line per problem naming file and key, found before anything runs, nothing
written; 3 a run diverged -- the complete runs are written, the diverged one is
listed with its error; 4 an output could not be written (full disk, I/O error)
-- one line naming the path, the output folder as it was; 130 interrupted
(Ctrl-C or SIGTERM) -- the output folder as it was, no temporary file left.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
from pathlib import Path

__all__ = ["main"]


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser; a study command's own arguments only for ``command`` (the one
    being run): the others are listed by name and help without importing their modules."""
    from . import __version__
    from .commands import STUDY_COMMANDS
    p = argparse.ArgumentParser(
        prog="afc-mujoco", description="Active Force Control of a quarter-car suspension rig in MuJoCo: "
        "run scenarios, studies and frequency responses.",
        epilog="A scenario is a shipped name (passive_step, seed/...), a path relative to the working "
               "directory, or an absolute path; paths inside a scenario are relative to its file.")
    p.add_argument("--version", action="version", version=f"afc-mujoco {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario headless and write its outputs")
    run.add_argument("scenario", help="scenario TOML file (see `afc-mujoco list`)")
    run.add_argument("--out", type=Path, help="output folder [runs/<scenario name>/]")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario key, e.g. --set rig.sprung_mass=320 (repeatable)")
    run.add_argument("--no-record", action="store_true", help="skip recording.rrd")

    val = sub.add_parser("validate", help="check a scenario without running it")
    val.add_argument("scenario")
    val.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")

    tune = sub.add_parser("tune-force", help="relay auto-tuning of the force loop (writes a [force_loop] fragment)")
    tune.add_argument("scenario", help="scenario with a hydraulic or pneumatic [actuator]")
    tune.add_argument("--out", type=Path, help="fragment file [runs/<scenario name>.force_loop.toml]; beside, not inside, the run folder that a run replaces whole")
    tune.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    tune.add_argument("--relay", type=float, default=0.1, help="relay amplitude d, fraction of the command range [0.1]")
    tune.add_argument("--hysteresis", type=float, default=0.005, help="relay hysteresis, fraction of F_ref [0.005]")
    tune.add_argument("--duration", type=float, default=2.0, help="experiment length [s] [2]")

    # Studies built on simulate(): each adds its own subcommand, when it is the one being run.
    import importlib
    for name, study in STUDY_COMMANDS.items():
        if name == command:
            importlib.import_module(study.module).add_cli(sub)
        else:
            sub.add_parser(name, help=study.help, add_help=False)

    lst = sub.add_parser("list", help="shipped scenarios, road kinds, controllers, actuators, parameter sets")
    lst.add_argument("--rig", metavar="NAME", help="print the compiled values (SI, with units) of the parameter "
                     "set NAME ([rig] param_set, quarter or half car; mjcf: the scenes' own values)")
    sub.add_parser("schema", help="print the scenario JSON schema")
    return p


def _resolve_scenario(name: str) -> Path:
    from .paths import find_scenario
    return find_scenario(name)


def _print_table(result) -> None:
    from .summary import summary_table
    print(summary_table(result))


def _cmd_run(args) -> int:
    from .scenario import load_scenario
    from .simulation import simulate
    from .outputs import write_outputs
    from .staging import check_out_dir

    sc = load_scenario(_resolve_scenario(args.scenario), args.overrides)
    for note in sc.notes:
        print(note, file=sys.stderr)
    out = args.out if args.out is not None else Path("runs") / sc.name
    check_out_dir(out)
    result = simulate(sc, progress=sys.stderr.isatty(), keep_going=True)
    if result.runs:
        files = write_outputs(result, out, record=not args.no_record)
        _print_table(result)
        tables = "comparison.md, comparison.csv, metrics.json" if result.comparison is not None else "metrics.json"
        import shutil
        import textwrap
        print("\n" + textwrap.fill(f"wrote {len(files)} files to {out}/ (simulated in {result.wall_time:.2f} s of wall-clock time); "
                                   f"full tables: {tables}", width=shutil.get_terminal_size((100, 24)).columns,
                                   break_long_words=False, break_on_hyphens=False))
    for failure in result.failed.values():
        print(f"error: {_one_line(failure['error'])}", file=sys.stderr)
    if result.failed:
        kept = f"; the {len(result.runs)} complete run(s) are in {out}/" if result.runs else "; nothing written"
        print(f"error: {len(result.failed)} run(s) diverged{kept}", file=sys.stderr)
        return 3
    return 0


def _cmd_validate(args) -> int:
    from .scenario import load_scenario
    sc = load_scenario(_resolve_scenario(args.scenario), args.overrides)
    for note in sc.notes:
        print(note, file=sys.stderr)
    print(f"{args.scenario}: ok ({sc.name}: {len(sc.controllers)} run(s), {sc.duration} s, "
          f"road {sc.road.kind}, {sc.n_control_steps} control steps)")
    return 0


def _cmd_tune_force(args) -> int:
    from .scenario import ScenarioError, load_scenario
    from .tuning import fragment, relay_experiment
    from .staging import check_out_file, write_file
    path = _resolve_scenario(args.scenario)
    sc = load_scenario(path, args.overrides)
    if not (0 < args.relay <= 1) or not (0 <= args.hysteresis < 1) or not 0 < args.duration <= 600:
        raise ScenarioError([f"{path}: --relay must be in (0, 1], --hysteresis in [0, 1), --duration in (0, 600] s"])
    out = args.out if args.out is not None else Path("runs") / f"{sc.name}.force_loop.toml"
    check_out_file(out)
    try:
        res = relay_experiment(sc, d=args.relay, eps=args.hysteresis, duration=args.duration)
    except ValueError as exc:
        raise ScenarioError([f"{path}: actuator: {exc}"]) from None
    text = fragment(res, sc.name)
    write_file(out, text)
    print(text)
    print(f"wrote {out}")
    return 0


def _cmd_list(args) -> int:
    if getattr(args, "rig", None) is not None:   # one parameter set's compiled values
        from .build import describe_param_set
        print(describe_param_set(args.rig))
        return 0
    import shutil
    import textwrap
    import tomllib
    from . import assets, roads, rig, actuation
    from .controllers import CONTROLLERS
    from .plugins import load_entry_points
    load_entry_points()   # installed user controllers are listed too
    width = shutil.get_terminal_size((100, 24)).columns

    def entry(name: str, text: str, pad: int = 16) -> None:
        # One entry: the name, then its description wrapped to the terminal.
        head = f"  {name:<{pad}} "
        lines = textwrap.wrap(text, width=max(30, width - len(head)), break_long_words=False) or [""]
        print(head + lines[0])
        for line in lines[1:]:
            print(" " * len(head) + line)

    def first_line(obj) -> str:
        doc = (obj.__doc__ or "").strip().splitlines()
        return doc[0] if doc else ""

    root = assets.scenarios_dir()
    print("Scenarios (afc-mujoco run <name or path>):")
    for p in assets.shipped_scenarios():
        with p.open("rb") as f:
            desc = tomllib.load(f).get("description", "")
        print(f"  {p.relative_to(root)}")
        if desc:
            print(textwrap.fill(desc, width=width, initial_indent="      ", subsequent_indent="      "))
    print("\nRoad kinds ([road] kind = ...):")
    for line in roads.describe().splitlines():
        indent = "  " + line[:len(line) - len(line.lstrip())]
        print(textwrap.fill(line.strip(), width=width, initial_indent=indent,
                            subsequent_indent=indent + "    ", break_long_words=False))
    print("\nControllers ([[controllers]] kind = ...):")
    for k, c in CONTROLLERS.items():
        entry(k, first_line(c))
    print("\nActuators ([actuator] kind = ...):")
    for k, c in actuation.ADAPTERS.items():
        entry(k, first_line(c))
    print("\nRig parameter sets ([rig] param_set = ...):")
    for name in rig.param_sets():
        vals = rig.load_param_set(name)
        entry(name, ", ".join(f"{k}={v:g}" for k, v in vals.items()))
    from .halfcar import model as half_car
    print('\nHalf-car parameter sets ([rig] kind = "half_car", param_set = ...):')
    for name in half_car.param_sets():
        vals = half_car.load_param_set(name)
        entry(name, ", ".join(f"{k}={v:g}" for k, v in vals.items()))
    return 0


def _cmd_schema(args) -> int:
    from .scenario import scenario_schema
    print(json.dumps(scenario_schema(), indent=2))
    return 0


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


_interrupted = []


def _interrupt(signum, frame):
    # Ctrl-C and SIGTERM unwind alike, so the staging folder is removed; a second
    # signal would interrupt that clean-up, so it is ignored from here on.
    _interrupted.append(signum)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def _interrupt_again(signum, frame):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    raise KeyboardInterrupt


def _unraisable(args, previous=sys.unraisablehook):
    """An interrupt that landed inside a callback Python cannot raise from (a weakref's, a
    ``__del__``) is not lost, nor printed as a traceback: it is raised again in the main flow."""
    if _interrupted and args.exc_type is not None and issubclass(args.exc_type, KeyboardInterrupt):
        import _thread
        signal.signal(signal.SIGINT, _interrupt_again)
        # From another thread a moment later, so that it lands after this hook (within it, it would
        # be lost again).
        timer = threading.Timer(0.002, _thread.interrupt_main, args=(signal.SIGINT,))
        timer.daemon = True
        timer.start()
        return
    previous(args)


def main(argv: list[str] | None = None) -> int:
    """The command line (``argv``: its words; None: ``sys.argv``, as the program, which exits)."""
    main_thread = threading.current_thread() is threading.main_thread()
    previous: dict = {}
    hook = sys.unraisablehook
    try:
        # Inside the try: an interrupt that lands while the handlers are put in place (the
        # program's early ones raise KeyboardInterrupt too) exits 130 like any other.
        if main_thread:
            previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
            sys.unraisablehook = _unraisable
        for s in previous:
            signal.signal(s, _interrupt)
        try:
            return _main(argv)
        except Exception:
            if _interrupted:    # an extension module turned the interrupt into its own error
                raise KeyboardInterrupt from None
            raise
    except KeyboardInterrupt:
        for s in (signal.SIGINT, signal.SIGTERM) if main_thread else ():
            signal.signal(s, signal.SIG_IGN)
        print("interrupted: the output folder is as it was, no temporary file left", file=sys.stderr)
    finally:
        # As the program, a signal after the work is done is ignored (the exit
        # code stands); called from Python, the caller's handlers come back.
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_IGN if argv is None else handler)
        if main_thread:
            sys.unraisablehook = hook
    if argv is None:
        # As the program: exit now.  An interrupt that landed inside an import would otherwise
        # make the interpreter end itself by SIGINT at exit.  What a normal exit would do for
        # multiprocessing is done first: a stopped pool's or Dask cluster's semaphores released
        # (else the resource tracker warns of leaked ones after the exit).
        mp_util = sys.modules.get("multiprocessing.util")
        if mp_util is not None:
            with contextlib.suppress(Exception):
                mp_util._exit_function()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return 130


def _main(argv: list[str] | None) -> int:
    os.environ.setdefault("MUJOCO_GL", "disable")
    # The recorder's own log lines would repeat, over several lines, a write error
    # that is reported here in one.
    os.environ.setdefault("RUST_LOG", "off")
    words = sys.argv[1:] if argv is None else argv
    args = _parser(next((w for w in words if not w.startswith("-")), None)).parse_args(argv)
    from .envvars import problems
    bad_env = problems()
    if bad_env:
        for line in bad_env:
            print(f"error: {line}", file=sys.stderr)
        return 2
    from .scenario import ScenarioError
    from .rig import RigError
    from .staging import OutputError
    try:
        commands = {"run": _cmd_run, "validate": _cmd_validate, "list": _cmd_list, "schema": _cmd_schema,
                    "tune-force": _cmd_tune_force}
        if args.command in commands:
            return commands[args.command](args)
        return args.func(args)
    except ScenarioError as exc:
        for line in exc.messages:
            print(f"error: {_one_line(line)}", file=sys.stderr)
        return 2
    except RigError as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` & co.
        sys.stderr.close()
        return 0
    except OutputError as exc:
        print(f"error: {_one_line(exc.strerror or exc)} (nothing written)", file=sys.stderr)
        return 4
    except OSError as exc:   # a study's or tune-force's file: the same one line, the same code
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {_one_line(where + (exc.strerror or str(exc)))}", file=sys.stderr)
        return 4
    except Exception as exc:
        from .simulation import SimulationError
        if isinstance(exc, SimulationError):
            print(f"error: {_one_line(exc)}", file=sys.stderr)
            return 3
        raise


if __name__ == "__main__":
    sys.exit(main())

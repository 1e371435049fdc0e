"""The ``dpct`` command line (docs/design.md §6).

Every error prints one line, ``dpct: error: <what> (<where>); <how to fix>``, and exits with
2 (invalid input), 3 (infeasible problem) or 1 (a bug). ``--debug`` adds the traceback.
A failed run writes no output file: outputs are written to temporary files first and moved
into place only when all of them are complete. ``dpct sweep`` is the exception by design: its
table grows row by row so that an interrupted sweep resumes, and it exits 0 when every point
was planned, whatever their status (infeasible points are results).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import math
import os
import re
import signal
import sys
import traceback
import warnings
from collections.abc import Callable
from functools import partial
from pathlib import Path

from dpct import interrupts
from dpct._version import __version__
from dpct.atomic import target as output_target
from dpct.atomic import unusable as unusable_path
from dpct.atomic import write_all as _write_all
from dpct.errors import DpctError, InvalidArgument, InvalidInput

#: The options that name an output file: its directory must exist.
FILE_OPTIONS = ("json", "csv", "html", "ros")


def _check_outputs(args) -> None:
    """Before any work: every output can be written where it is asked for.

    An output file's directory exists and it is no directory, block device or socket (see
    :func:`dpct.atomic.target`; a link is followed); ``--plots DIR`` (and
    ``dpct demo --out DIR``) is no file, and where it is missing (:func:`_write` makes it),
    its nearest existing ancestor is a directory. Each such directory must be writable.
    """
    for name in FILE_OPTIONS:
        path = getattr(args, name, None)
        if not path:
            continue
        where = f"--{name} {path}"
        place, in_place = output_target(path, where)
        if not in_place:
            _check_writable(place.parent, where)
    for name in ("plots", "out"):
        path = getattr(args, name, None)
        if not isinstance(path, str):  # the sweep's --plots is a flag
            continue
        where = f"--{name} {path}"
        try:
            existing = next(p for p in (Path(path), *Path(path).parents) if p.exists())
        except OSError as e:  # a name too long for the file system
            raise unusable_path(e, where) from e
        if not existing.is_dir():
            what = "is a file" if existing == Path(path) else f"holds a file, {existing}"
            raise InvalidInput(f"{what}, not a directory", where, "give a directory")
        _check_writable(existing, where)


def _check_writable(directory: Path, where: str) -> None:
    if not os.access(directory, os.W_OK | os.X_OK):
        raise InvalidInput(
            f"the directory {directory} is not writable",
            where,
            "choose another path or change its permissions",
        )


def _write(outputs: dict[Path, Callable[[Path], object]], directory=None) -> None:
    """Write the outputs all or none, making ``directory`` (``--plots DIR``) if it is missing.

    A write that fails leaves no directory it made behind, as it leaves no file.
    """
    made = []
    if directory:
        directory = Path(directory)
        made = [p for p in (directory, *directory.parents) if not p.exists()]
    interrupts.check()  # one that a library swallowed: write nothing
    try:
        if directory:
            try:
                directory.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise InvalidInput(
                    f"cannot make the directory: {e.strerror or e}",
                    str(directory),
                    "check the path and its permissions",
                ) from e
        _write_all(outputs)
    except BaseException:
        for path in made:  # the deepest first
            with contextlib.suppress(OSError):
                path.rmdir()
        raise


def _plan_outputs(
    result, json_path=None, csv_path=None, plots_dir=None, prefix="", html_path=None
) -> dict:
    outputs: dict[Path, Callable[[Path], object]] = {}
    if json_path:
        outputs[Path(json_path)] = result.to_json
    if csv_path:
        outputs[Path(csv_path)] = result.to_csv
    if plots_dir:
        from dpct.output import plots

        for name in plots.FIGURES:
            outputs[Path(plots_dir) / f"{prefix}{name}.png"] = partial(plots.render, name, result)
    if html_path:
        from dpct.output.replay import replay

        outputs[Path(html_path)] = partial(replay, result)
    return outputs


def _check_geometry(scenario, html) -> None:
    """Before planning, warn once when the replay cannot draw the robot's own visuals."""
    if not html:
        return
    from dpct.output.meshes import robot_geometry

    _, warning = robot_geometry(scenario.robot)
    if warning:
        print(f"dpct: warning: {warning}", file=sys.stderr)
        warnings.filterwarnings("ignore", message=re.escape(f"dpct.replay: {warning}"))


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print dpct's own warnings as one line, ``dpct: warning: ...``, without a source."""
    text = str(message)
    if text.startswith("dpct."):
        print(f"dpct: warning: {text.split(': ', 1)[-1]}", file=sys.stderr)
    else:
        _default_show_warning(message, category, filename, lineno, file, line)


_default_show_warning = warnings.showwarning


def _report(result) -> None:
    from dpct.planning.verification import verify

    print(result.summary())
    report = verify(result)
    status = "passed" if report.ok else "FAILED: " + ", ".join(c.name for c in report.failures)
    print(f"verify          {status}")
    if not report.ok:
        print(report)
        raise DpctError(
            "the plan fails its own verification",
            result.scenario.source,
            "this is a bug in dpct; please report it with the scenario",
        )


def _cmd_plan(args) -> int:
    from dpct.model.scenario import Scenario
    from dpct.planning.planner import plan

    scenario = Scenario.from_toml(args.scenario)
    if args.rate is not None:
        if not (math.isfinite(args.rate) and args.rate > 0):
            raise InvalidInput(
                f"--rate must be a positive number of samples per second, got {args.rate}",
                "--rate",
                "give e.g. --rate 500 (or 125 for UR's servoj)",
            )
        scenario = scenario.replace(rate=args.rate)
    _check_geometry(scenario, args.html)
    result = plan(scenario)
    _report(result)
    outputs = _plan_outputs(result, args.json, args.csv, args.plots, html_path=args.html)
    if args.ros:
        outputs[Path(args.ros)] = result.to_ros
    _write(outputs, args.plots)
    return 0


def _cmd_simulate(args) -> int:
    from dpct.model.scenario import Scenario
    from dpct.planning.planner import plan
    from dpct.simulation.run import simulate

    scenario = Scenario.from_toml(args.scenario)
    _check_geometry(scenario, args.html)
    result = plan(scenario)
    _report(result)
    simulation = simulate(result)
    print()
    print(simulation.summary())
    outputs: dict[Path, Callable[[Path], object]] = {}
    if args.json:
        document = result.to_dict() | {"simulation": simulation.to_dict()}
        text = json.dumps(document, allow_nan=False)
        outputs[Path(args.json)] = lambda path: Path(path).write_text(text)
    if args.html:
        from dpct.output.replay import replay

        outputs[Path(args.html)] = partial(replay, simulation)
    _write(outputs)
    return 0


def _cmd_track(args) -> int:
    from dpct.model.scenario import Scenario
    from dpct.simulation.tracking import track

    scenario = Scenario.from_toml(args.scenario)
    _check_geometry(scenario, args.html)
    try:
        run = track(
            scenario,
            encoder_rate=args.encoder_rate,
            noise=args.noise,
            latency=args.latency,
            seed=args.seed,
        )
    except InvalidArgument as error:  # name the flags the user gave, not track()'s arguments
        flags = ", ".join("--" + name.replace("_", "-") for name in error.arguments)
        raise InvalidInput(error.what, flags, error.fix) from None
    print(run.summary())
    outputs: dict[Path, Callable[[Path], object]] = {}
    if args.json:
        outputs[Path(args.json)] = run.to_json
    if args.csv:
        outputs[Path(args.csv)] = run.to_csv
    if args.plots:
        from dpct.output.plots import render_tracking

        outputs[Path(args.plots) / "tracking.png"] = partial(render_tracking, run)
    if args.html:
        from dpct.output.replay import replay

        outputs[Path(args.html)] = partial(replay, run.replay_view())
    _write(outputs, args.plots)
    return 0


def _cmd_check(args) -> int:
    from dpct.model.scenario import Scenario
    from dpct.planning.analysis import analyze

    result = analyze(Scenario.from_toml(args.scenario))
    print(result.summary())
    problem = result.problem()
    if problem is not None:  # the full report first, then the one-line error (exit 3)
        raise problem
    outputs: dict[Path, Callable[[Path], object]] = {}
    if args.plots:
        from dpct.output import plots

        outputs[Path(args.plots) / "analysis.png"] = partial(plots.render, "analysis", result)
    _write(outputs, args.plots)
    return 0


def _cmd_demo(args) -> int:
    from dpct.model.scenario import Scenario
    from dpct.planning.planner import plan
    from dpct.resources import shipped

    out = Path(args.out)
    results = {}
    for case in ("paper_case1", "paper_case2", "paper_case2_samples"):
        print(
            f"== {case}: Park and Lee, Section V, on robots/planar2.urdf"
            + (
                " (every limit on the samples, the part 5 cm upstream)"
                if case.endswith("samples")
                else ""
            )
        )
        results[case] = plan(Scenario.from_toml(shipped("examples", f"{case}.toml")))
        _report(results[case])
        print()
    outputs: dict[Path, Callable[[Path], object]] = {}
    for case, result in results.items():
        outputs |= _plan_outputs(
            result,
            out / f"{case}.json",
            out / f"{case}.csv",
            out,
            f"{case}_",
            out / f"{case}.html",
        )
    from dpct.output import plots

    for case in ("paper_case1", "paper_case2"):
        catch = plan(results[case].scenario.replace(objective="catch"))
        print(
            f'== {case}, kind = "catch": settles at {catch.settling_time:.3f} s, '
            f"tracking at {results[case].settling_time:.3f} s"
        )
        outputs[out / f"{case}_phase_plane_catch.png"] = partial(
            plots.render, "phase_plane", (results[case], {"catch": catch})
        )
    labels = {
        "case 1: torque limits": results["paper_case1"],
        "case 2: all limits, on the nodes": results["paper_case2"],
        "case 2 on the samples, 5 cm upstream": results["paper_case2_samples"],
    }
    for quantity in plots.COMPARISONS:
        name = f"compare_{quantity}"
        outputs[out / f"{name}.png"] = partial(plots.render, name, labels)
    _write(outputs, out)
    print(f"wrote {len(outputs)} files to {out}/: " + ", ".join(sorted(p.name for p in outputs)))
    return 0


def _cmd_sweep(args) -> int:
    from dpct.sweeps.run import sweep
    from dpct.sweeps.spec import SweepSpec

    spec = SweepSpec.from_toml(args.sweep)
    x = y = None
    if args.plots:
        from dpct.output.plots import sweep_axes

        try:
            x, y = sweep_axes(spec, args.x, args.y)
        except ValueError as e:
            raise InvalidInput(
                str(e),
                f"--x/--y for {args.sweep}",
                "name one axis of the sweep, or two different ones",
            ) from e
    elif args.x or args.y:
        raise InvalidInput("--x and --y choose the axes of the maps", "--x/--y", "add --plots")
    if args.workers is not None and args.workers < 1:
        raise InvalidInput(f"--workers is {args.workers}", "--workers", "give 1 or more processes")
    if args.workers is not None and args.scheduler is not None:
        raise InvalidInput(
            "--workers and --scheduler were both given",
            "--workers",
            "drop --workers: the Dask cluster sets its own",
        )
    out = Path(args.out)
    try:
        result = sweep(
            spec, out, workers=args.workers, scheduler=args.scheduler, simulate=args.simulate
        )
        interrupts.check()  # one that a library swallowed: the maps are not drawn
    except KeyboardInterrupt as e:
        with interrupts.held():  # a second Ctrl-C now would print a second line
            what, code = interrupts.describe(e)
            print(
                f"dpct: error: {what} ({out / 'results.csv'} keeps the points done); rerun "
                "the same command to resume",
                file=sys.stderr,
            )
        return code
    print(result.summary())
    files = [out / "results.csv", out / "sweep.json"]
    if args.plots:
        from dpct.output import plots

        maps = {
            out / f"map_{name}.png": partial(plots.render_sweep, name, result, x=x, y=y)
            for name in plots.SWEEP_MAPS
        }
        _write_all(maps)
        files += list(maps)
    print("wrote           " + ", ".join(str(path) for path in files))
    errors = result.counts().get("error", 0)
    if errors:
        raise DpctError(
            f"{errors} of {spec.size} points failed with an internal error",
            f"status 'error' in {out / 'results.csv'}",
            "this is a bug: report it with the error column; a rerun retries these points",
        )
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dpct",
        description="Plan how a robot arm catches and tracks a part on a conveyor belt.",
    )
    parser.add_argument("--version", action="version", version=f"dpct {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    sub = commands.add_parser("plan", help="plan a scenario and print a summary")
    sub.add_argument("scenario", help="scenario file (TOML)")
    sub.add_argument("--json", metavar="F", help="write the result JSON to F")
    sub.add_argument("--csv", metavar="F", help="write the dense trajectory CSV to F")
    sub.add_argument("--plots", metavar="DIR", help="write the figures as PNG into DIR")
    sub.add_argument("--html", metavar="F", help="write the replay as one offline HTML page to F")
    sub.add_argument(
        "--rate",
        metavar="HZ",
        type=float,
        help="resample the written outputs (overrides [output] rate)",
    )
    sub.add_argument(
        "--ros", metavar="F", help="write a trajectory_msgs/JointTrajectory as YAML to F"
    )
    sub.set_defaults(run=_cmd_plan)

    sub = commands.add_parser("check", help="analyse a scenario along its line, without planning")
    sub.add_argument("scenario", help="scenario file (TOML)")
    sub.add_argument("--plots", metavar="DIR", help="write the analysis curves as PNG into DIR")
    sub.set_defaults(run=_cmd_check)

    sub = commands.add_parser("simulate", help="plan, then simulate the arm tracking the plan")
    sub.add_argument("scenario", help="scenario file (TOML)")
    sub.add_argument("--json", metavar="F", help="write the plan's JSON plus 'simulation' to F")
    sub.add_argument("--html", metavar="F", help="write the replay of the simulated motion to F")
    sub.set_defaults(run=_cmd_simulate)

    sub = commands.add_parser(
        "track", help="track a part on a belt whose speed changes: encoder, re-plans, the arm"
    )
    sub.add_argument("scenario", help="scenario file (TOML); [conveyor] profile is the belt")
    sub.add_argument(
        "--encoder-rate",
        metavar="HZ",
        type=float,
        default=100.0,
        help="encoder updates per second (default: %(default)s)",
    )
    sub.add_argument(
        "--noise",
        metavar="M",
        type=float,
        default=1e-4,
        help="the encoder's noise σ [m] (default: %(default)s)",
    )
    sub.add_argument(
        "--latency",
        metavar="S",
        type=float,
        default=0.005,
        help="from an update to its re-plan [s] (default: %(default)s)",
    )
    sub.add_argument(
        "--seed",
        metavar="N",
        type=int,
        default=0,
        help="seed of the encoder's noise (default: %(default)s)",
    )
    sub.add_argument("--json", metavar="F", help="write the report (key 'tracking') to F")
    sub.add_argument("--csv", metavar="F", help="write part, hand and error along the line to F")
    sub.add_argument("--html", metavar="F", help="write the replay, the part on its belt, to F")
    sub.add_argument("--plots", metavar="DIR", help="write tracking.png into DIR")
    sub.set_defaults(run=_cmd_track)

    sub = commands.add_parser("sweep", help="plan every point of a design sweep into a table")
    sub.add_argument("sweep", help="sweep file (TOML): a base scenario and the axes to vary")
    sub.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="results directory: results.csv, sweep.json, maps; a rerun resumes",
    )
    sub.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="local worker processes (default: all cores; 1: in this process)",
    )
    sub.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster of this scheduler, e.g. tcp://host:8786",
    )
    sub.add_argument("--simulate", action="store_true", help="also simulate every plan")
    sub.add_argument(
        "--plots",
        action="store_true",
        help="draw heat maps of settling time, cost and feasibility into DIR",
    )
    sub.add_argument("--x", metavar="AXIS", help="the maps' x axis (default: the first axis)")
    sub.add_argument("--y", metavar="AXIS", help="the maps' y axis (default: the second)")
    sub.set_defaults(run=_cmd_sweep)

    sub = commands.add_parser("demo", help="plan the paper's two cases on the shipped arm")
    sub.add_argument("--out", default="dpct-demo", help="output directory (default: %(default)s)")
    sub.set_defaults(run=_cmd_demo)
    return parser


#: The first-use notice, once per process, on a terminal only.
COMPILE_NOTICE = (
    "dpct: compiling the numba kernels on first use (once, then cached; this takes a while)..."
)
_announced: list[bool] = []


def _announce_compiles() -> None:
    """Say once on stderr, when it is a terminal, that numba is compiling kernels.

    numba's ``numba:compile`` event fires for real compiles only, not for loads from its
    cache, so a warm run says nothing. Output that is not a terminal (a pipe, a file, a
    test's capture) is left as it was.
    """
    if _announced or not sys.stderr.isatty():
        return
    _announced.append(True)
    from numba.core import event

    class Notice(event.Listener):
        said = False

        def on_start(self, ev) -> None:
            if not self.said:
                self.said = True
                print(COMPILE_NOTICE, file=sys.stderr, flush=True)

        def on_end(self, ev) -> None:
            pass

    event.register("numba:compile", Notice())


#: Allocations of container objects between two collections of the young generation in the
#: command's process (Python's default: 700, 2000 from 3.13); see :func:`run`.
YOUNG_COLLECTION = 50_000


def _interrupted(error: KeyboardInterrupt) -> int:
    what, code = interrupts.describe(error)
    print(f"dpct: error: {what} (no output written); rerun the command", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return its exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    warnings.showwarning = _show_warning
    if args.command is None:
        parser.print_help()
        return 0
    _announce_compiles()
    try:
        with interrupts.handled():
            _check_outputs(args)
            code = args.run(args)
            if code == 0:  # an interrupt that a library swallowed: the run is not done
                interrupts.check()
            return code
    except DpctError as e:
        if args.debug:
            traceback.print_exc()
        print(f"dpct: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt as e:
        return _interrupted(e)
    except BrokenPipeError:
        # The reader closed the pipe (`dpct plan ... | head -1`): stop quietly with the
        # status of a process ended by SIGPIPE, as other command-line tools do.
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except Exception as e:  # a bug, unless an interrupt that a library swallowed caused it
        interrupt = interrupts.received()
        if interrupt is not None:
            return _interrupted(interrupt)
        if args.debug:
            traceback.print_exc()
        print(
            f"dpct: error: internal error: {type(e).__name__}: {e} (dpct); this is a bug: "
            "rerun with --debug and report it",
            file=sys.stderr,
        )
        return 1


def run() -> None:
    """The ``dpct`` command: exit with :func:`main`'s code.

    After an interrupt, every clean-up has run by the time :func:`main` returns, and the
    process ends at once with 130 or 143: CPython itself would end it by SIGINT instead, when
    the KeyboardInterrupt passed through a native call on its way to :func:`main`'s handler
    (a PyRun_* call in an extension), however cleanly it was handled.

    The command's process makes some 10^5 objects as it starts, the modules and numba's typing
    and lowering tables, nearly all of them kept to its end, and little garbage; Python's
    collector would scan them over and over. So the young generation is collected every
    :data:`YOUNG_COLLECTION` allocations rather than every 700, and the objects still alive
    at the end are frozen (:func:`gc.freeze`) before the interpreter's shutdown, which would
    scan them for cycles several times over; they are freed as before, less the cycles among
    them, which the process's end takes back. Together that is 0.2 s of a warm 1.1 s
    ``dpct plan`` (``benchmarks/first_run.py``).
    """
    gc.set_threshold(YOUNG_COLLECTION)  # the older generations keep their thresholds
    code = main()
    if interrupts.received() is not None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    run()

"""The ``uniplan`` command (also ``python -m uniplan``).

Subcommands: ``plan``, ``rollout``, ``serve``, ``bench`` (``generate``, ``run``,
``summary``) and ``demo``; ``uniplan COMMAND --help`` describes each.

Exit codes: 0 success; 1 a plan was made but is not safe (status ``infeasible``, ``timeout``
or ``failed``; it is still written); 2 invalid input, with the bad field named on stderr;
130 a batch stopped by Ctrl-C (what finished is kept).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn, TypeAlias

from planner.errors import InvalidProblem
from planner.planning import plan
from planner.problem import Problem
from planner.schema import MAX_TIME, TIMEOUT
from planner.tracking import RolloutRequest, rollout
from uniplan.batch import (
    METHODS,
    DaskBackend,
    OutputInUse,
    ProcessBackend,
    RecordsFileError,
    RecordsMismatch,
    ServiceBackend,
    plan_of,
    read_records,
    record_order,
    run_batch,
    summarise,
    summary_table,
    tasks_for,
)
from uniplan.export import FORMATS, render
from uniplan.suites import Scenario, SuiteFormatError, generate, read_suite

EXIT_UNSAFE = 1
#: The least deadline a request may ask for, s (the contract's timeout_s).
MIN_TIMEOUT_S = TIMEOUT.ge
EXIT_INVALID = 2
EXIT_INTERRUPTED = 130
#: As a Unix tool killed by SIGPIPE: 128 + 13.
EXIT_BROKEN_PIPE = 141


class UsageError(Exception):
    """Bad input to the command line; the message names the field or flag."""


def _fail(message: str) -> NoReturn:
    raise UsageError(message)


def _require(extra: str, what: str, *modules: str) -> None:
    """Fail naming the extra to install when ``what`` needs a module that is missing.

    Parameters
    ----------
    extra
        The optional extra that installs the modules (``service``, ``batch``).
    what
        What needs them, for the message (``serve``, ``--scheduler``).
    *modules
        Top-level modules to look for, without importing them.
    """
    for module in modules:
        if importlib.util.find_spec(module) is None:
            _fail(f"{what} needs {module}, an optional extra: pip install 'uniplan[{extra}]'")


# --- input ---------------------------------------------------------------------------------


def _read_json(source: str, what: str) -> Any:
    """JSON from a file path, or from stdin for ``-``."""
    try:
        text = sys.stdin.read() if source == "-" else Path(source).read_text()
    except OSError as exc:
        _fail(f"{what}: cannot read {source}: {exc.strerror}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        _fail(f"{what}: {source} is not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})")


def _numbers(text: str, flag: str, names: Sequence[str], required: int) -> dict[str, float]:
    """``"1,2.5,0"`` -> ``{"x": 1.0, "y": 2.5, "theta": 0.0}`` for ``names``."""
    parts = [p.strip() for p in text.split(",")]
    if not required <= len(parts) <= len(names):
        count = str(required) if required == len(names) else f"{required} to {len(names)}"
        _fail(f"{flag}: expected {count} comma-separated numbers ({','.join(names)}), got {text!r}")
    values: dict[str, float] = {}
    for name, part in zip(names, parts, strict=False):
        try:
            value = float(part)
        except ValueError:
            _fail(f"{flag}: {name} must be a number, got {part!r}")
        if not math.isfinite(value):
            _fail(f"{flag}: {name} must be finite, got {part!r}")
        values[name] = value
    return values


def _positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _pose(text: str, flag: str) -> dict[str, float]:
    return _numbers(text, flag, ("x", "y", "theta", "v"), 2)


def _problem_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The Problem JSON of ``plan``: a file or stdin, with flags overriding its fields."""
    flags_given = args.start is not None or args.goal is not None
    if args.problem is not None:
        data = _read_json(args.problem, "problem")
    elif flags_given:
        data = {}
    elif not sys.stdin.isatty():
        data = _read_json("-", "problem")
    else:
        _fail("problem: give PROBLEM.json, '-' for stdin, or --start and --goal")
    if not isinstance(data, dict):
        _fail("problem: the JSON must be an object")
    if args.start is not None:
        data["start"] = _pose(args.start, "--start")
    if args.goal is not None:
        data["goal"] = _pose(args.goal, "--goal")
    if args.obstacle:
        if not isinstance(data.get("obstacles", []), list):
            _fail("obstacles: must be a list (to add --obstacle to it)")
        data["obstacles"] = [
            *data.get("obstacles", []),
            *(_numbers(o, "--obstacle", ("x", "y", "radius"), 3) for o in args.obstacle),
        ]
    for flag, key in (
        ("method", "method"),
        ("robot_radius", "robot_radius"),
        ("final_time", "final_time"),
        ("samples", "samples"),
    ):
        value = getattr(args, flag)
        if value is not None:
            data[key] = value
    _limits_and_weights(args, data)
    return data


def _limits_and_weights(args: argparse.Namespace, data: dict[str, Any]) -> None:
    """The limit and weight flags, over the file's ``limits`` and ``weights``."""
    for section, given in (
        ("limits", {k: getattr(args, k) for k in LIMIT_FLAGS}),
        ("weights", {"omega": args.omega_weight, "time": args.time_weight}),
    ):
        given = {k: v for k, v in given.items() if v is not None}
        if given:
            if not isinstance(data.get(section, {}), dict):
                _fail(f"{section}: must be an object (to set its flags)")
            data[section] = {**data.get(section, {}), **given}


def _write(text: str, output: str | None) -> None:
    if output is None or output == "-":
        sys.stdout.write(text)
        return
    try:
        Path(output).write_text(text)
    except OSError as exc:
        _fail(f"--output: cannot write {output}: {exc.strerror or exc}")


# --- plan ----------------------------------------------------------------------------------


def _save(figure: Any, path: str | Path) -> None:
    """Write a figure made by :mod:`uniplan.plot` and free it."""
    from matplotlib import pyplot

    from uniplan import plot

    plot.save(figure, path)
    pyplot.close(figure)


def cmd_plan(args: argparse.Namespace) -> int:
    data = _problem_from_args(args)
    problem = Problem.from_dict(data)
    result = plan(problem)
    document = result.to_dict()
    _write(render(document, args.format, args.frame_id), args.output)
    if args.plot:
        from uniplan import plot

        _save(plot.plan_figure(document, problem), args.plot)
    if result.status in ("optimal", "feasible"):
        return 0
    violations = ", ".join(
        f"{v.constraint} by {v.amount:.3g} {v.unit}".rstrip() for v in result.violations
    )
    print(
        f"uniplan: the plan is {result.status}" + (f": {violations}" if violations else ""),
        file=sys.stderr,
    )
    if result.infeasible_reason is not None:
        print(f"uniplan: {result.infeasible_reason.message}", file=sys.stderr)
    return EXIT_UNSAFE


# --- rollout -------------------------------------------------------------------------------


def _rollout_request(args: argparse.Namespace) -> dict[str, Any]:
    plan_json = _read_json(args.plan, "plan")
    if not isinstance(plan_json, dict):
        _fail("plan: the JSON must be an object (a Plan)")
    is_problem = "start" in plan_json and "goal" in plan_json
    if is_problem and "flat_outputs" not in plan_json and "phases" not in plan_json:
        _fail(
            f"plan: {args.plan} is a Problem, not a Plan: make the plan first, "
            f"`uniplan plan {args.plan} --output plan.json`, then `uniplan rollout plan.json`"
        )
    request: dict[str, Any] = {
        "plan": plan_json,
        "controller": {"epsilon": args.epsilon, "gain": args.gain},
        "initial_error": _numbers(args.initial_error, "--initial-error", ("x", "y", "theta"), 3),
        "dt": args.dt,
        "sample_time": args.sample_time,
        "duration": args.duration,
        "noise": {
            "position_std": args.position_noise,
            "heading_std": args.heading_noise,
            "seed": args.seed,
        },
        "limits": {"v_max": args.v_max, "omega_max": args.omega_max},
    }
    if args.problem is not None:
        problem = _read_json(args.problem, "problem")
        if not isinstance(problem, dict):
            _fail("problem: the JSON must be an object")
        request["obstacles"] = problem.get("obstacles", [])
        request["robot_radius"] = problem.get("robot_radius", 0.0)
    return request


def cmd_rollout(args: argparse.Namespace) -> int:
    request = _rollout_request(args)
    run = rollout(RolloutRequest.from_dict(request))
    document = run.to_dict()
    # The metrics go to stdout, unless the run itself does (--output -).
    metrics_out = sys.stderr if args.output == "-" else sys.stdout
    print(json.dumps(document["metrics"], indent=2), file=metrics_out)
    if args.output:
        _write(render(document, args.format), args.output)
    if args.plot:
        from uniplan import plot

        epsilon = request["controller"]["epsilon"]
        _save(plot.plot_rollout(run, problem=request, epsilon=epsilon)[0].figure, args.plot)
    return 0


# --- serve ---------------------------------------------------------------------------------


def cmd_serve(args: argparse.Namespace) -> int:
    for flag in ("host", "port", "workers"):
        value = getattr(args, flag)
        if value is not None:
            os.environ[f"UNIPLAN_{flag.upper()}"] = str(value)
    _require("service", "serve", "fastapi", "uvicorn", "pydantic_settings")
    import uvicorn

    from api.settings import get_settings

    try:
        settings = get_settings()
    except ValueError as exc:  # pydantic's ValidationError names the variable
        _fail(f"settings: {exc}")
    if args.open:
        threading.Thread(
            target=_open_when_ready, args=(f"http://{settings.host}:{settings.port}/",), daemon=True
        ).start()
    uvicorn.run("api.main:app", log_level="info", **settings.uvicorn_options())
    return 0


def _open_when_ready(url: str, timeout: float = 300.0) -> None:
    """Open the planning page in a browser once ``/readyz`` answers 200."""
    import urllib.request
    import webbrowser

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url + "readyz", timeout=2) as response:
                if response.status == 200:
                    if not webbrowser.open(url):
                        print(f"uniplan: no browser to open; the page is at {url}", file=sys.stderr)
                    return
        except OSError:  # refused while starting, or 503 until the solvers are warm
            pass
        time.sleep(0.5)


# --- bench ---------------------------------------------------------------------------------


def _suites_flag(value: str | None) -> list[str] | None:
    if value is None:
        return None
    names = [s.strip() for s in value.split(",") if s.strip()]
    if not names:
        _fail("--suites: name at least one suite")
    return names


def _scenarios(args: argparse.Namespace) -> list[Scenario]:
    if args.suite is not None:
        try:
            return read_suite(Path(args.suite))
        except OSError as exc:
            _fail(f"suite: cannot read {args.suite}: {exc.strerror}")
        except SuiteFormatError as exc:
            _fail(str(exc))
    try:
        return generate(_suites_flag(args.suites), args.seed, args.count)
    except ValueError as exc:
        _fail(f"--suites: {exc}")


def cmd_bench_generate(args: argparse.Namespace) -> int:
    try:
        scenarios = generate(_suites_flag(args.suites), args.seed, args.count)
    except ValueError as exc:
        _fail(f"--suites: {exc}")
    _write("".join(s.to_json() + "\n" for s in scenarios), args.output)
    if args.output not in (None, "-"):
        print(f"wrote {len(scenarios)} scenarios to {args.output}", file=sys.stderr)
    return 0


def _backend(args: argparse.Namespace) -> DaskBackend | ProcessBackend | ServiceBackend:
    chosen = [flag for flag in ("scheduler", "url") if getattr(args, flag)]
    if len(chosen) > 1:
        _fail("--scheduler and --url: choose one backend")
    if args.timeout is not None:
        # Only the service has a deadline to set: local processes and Dask run a plan to its
        # end (the problem's own options.max_wall_time bounds it there).
        if not args.url:
            _fail("--timeout: only with --url (local processes and Dask have no deadline)")
        if not MIN_TIMEOUT_S <= args.timeout <= MAX_TIME:
            _fail(
                f"--timeout: must be >= {MIN_TIMEOUT_S:g} s and <= {MAX_TIME:g} s, "
                f"got {args.timeout:g}"
            )
    if args.scheduler:
        _require("batch", "--scheduler", "distributed")
        return DaskBackend(args.scheduler)
    if args.url:
        _require("batch", "--url", "httpx", "pydantic")
        return ServiceBackend(
            args.url, jobs=args.jobs, api_key=args.api_key, request_timeout=args.timeout
        )
    return ProcessBackend(args.workers)


def _write_batch_plots(records: list[dict[str, Any]], folder: str) -> None:
    from uniplan import plot

    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _fail(f"--plots: cannot write to {folder}: {exc.strerror or exc}")
    records = sorted(records, key=record_order)  # suites and methods in a fixed order
    _save(plot.plot_distributions(records), out / "distributions.png")
    drawable = [
        r
        for r in records
        if r["method"] == "optimal" and (r.get("flat_outputs") or r.get("phases"))
    ]
    by_suite: dict[str, list[dict[str, Any]]] = {}
    for record in drawable:
        by_suite.setdefault(record["suite"], []).append(record)
    # The first plan of every suite, then the rest: the grid shows each kind of scene.
    firsts = [group[0] for group in by_suite.values()][:12]
    taken = {id(r) for r in firsts}
    chosen = firsts + [r for r in drawable if id(r) not in taken][: 12 - len(firsts)]
    pairs = [(r["problem"], plan_of(r)) for r in chosen]
    _save(plot.plot_plan_grid(pairs, titles=[r["scenario"] for r in chosen]), out / "plans.png")
    print(f"plots: {out / 'distributions.png'}, {out / 'plans.png'}", file=sys.stderr)


def cmd_bench_run(args: argparse.Namespace) -> int:
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        _fail(
            f"--methods: {unknown[0] if unknown else '(none)'!r} is not one of {', '.join(METHODS)}"
        )
    scenarios = _scenarios(args)
    tasks = tasks_for(scenarios, methods)
    output = Path(args.output)
    backend = _backend(args)
    try:
        outcome = run_batch(tasks, output, backend, progress=not args.no_progress)
    except (RecordsMismatch, RecordsFileError, OutputInUse) as exc:
        _fail(f"--output: {exc}")
    except OSError as exc:
        _fail(f"--output: cannot write {output}: {exc.strerror or exc}")
    except Exception as exc:  # a backend broke down (a worker died, the cluster went away)
        print(
            f"uniplan: the batch stopped: {type(exc).__name__}: {exc}; the finished records "
            f"are kept in {output}, rerun to resume",
            file=sys.stderr,
        )
        return EXIT_UNSAFE
    keys = {task.key for task in tasks}
    records = [r for r in outcome.records if (r["scenario"], r["method"]) in keys]
    print(
        f"{len(outcome.written)} plans run, {outcome.skipped} already in {output}"
        + (" (interrupted; rerun to resume)" if outcome.interrupted else ""),
        file=sys.stderr,
    )
    print(summary_table(summarise(records)))
    if args.plots and records:
        _write_batch_plots(records, args.plots)
    return EXIT_INTERRUPTED if outcome.interrupted else 0


def cmd_bench_summary(args: argparse.Namespace) -> int:
    path = Path(args.records)
    if not path.is_file():
        _fail(f"records: {path} is not a file")
    try:
        records = read_records(path)
    except RecordsFileError as exc:
        _fail(f"records: {exc}")
    if not records:
        _fail(f"records: {path} holds no records")
    print(summary_table(summarise(records)))
    if args.plots:
        _write_batch_plots(records, args.plots)
    return 0


# --- demo ----------------------------------------------------------------------------------


def cmd_demo(args: argparse.Namespace) -> int:
    from uniplan.demo import run_demo

    run_demo(args.output)
    return 0


# --- the parser ----------------------------------------------------------------------------


#: The limits ``uniplan plan`` takes as flags, with their units.
LIMIT_FLAGS = {
    "v_max": "m/s",
    "omega_max": "rad/s",
    "a_max": "m/s^2",
    "wheel_speed_max": "m/s (with --track-width)",
    "track_width": "m",
}


def _add_problem_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "problem",
        nargs="?",
        help="Problem JSON file, or '-' for stdin (default: stdin if piped and no --start or "
        "--goal is given; flags override the file's fields)",
    )
    parser.add_argument(
        "--start", help="start pose x,y[,theta[,v]] (m, m, rad, m/s; theta and v default to 0)"
    )
    parser.add_argument("--goal", help="goal pose x,y[,theta[,v]]; negatives work: --goal -1,2")
    parser.add_argument(
        "--obstacle", action="append", metavar="X,Y,R", help="a disc (m); repeat for more"
    )
    parser.add_argument("--robot-radius", type=float, help="m, inflates every disc")
    parser.add_argument("--final-time", type=float, help="fix T_f (s); the cubic needs it")
    parser.add_argument("--samples", type=int, help="points of the returned trajectory")
    parser.add_argument("--method", choices=("optimal", "cubic", "seed"))
    for flag, unit in LIMIT_FLAGS.items():
        parser.add_argument(f"--{flag.replace('_', '-')}", type=float, help=f"limit, {unit}")
    parser.add_argument("--omega-weight", type=float, help="cost weight on omega^2 (0.1)")
    parser.add_argument("--time-weight", type=float, help="cost weight on T_f (1.0)")


def _add_suite_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--suites", help="comma-separated suites to generate (default: all)")
    parser.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    parser.add_argument(
        "--count", type=_positive_int, default=8, help="scenarios per suite (default 8)"
    )


#: What ``add_subparsers`` returns; argparse does not export its class.
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


def _add_plan_parser(commands: Subparsers) -> None:
    p = commands.add_parser("plan", help="plan one problem", description="Plan one problem.")
    _add_problem_flags(p)
    p.add_argument("--format", choices=FORMATS, default="json", help="output format")
    p.add_argument("--output", "-o", help="write here instead of stdout")
    p.add_argument("--frame-id", default="map", help="frame_id of the ros format (default map)")
    p.add_argument("--plot", metavar="FILE.png", help="draw the plan and its profiles")
    p.set_defaults(handler=cmd_plan)


def _add_rollout_parser(commands: Subparsers) -> None:
    r = commands.add_parser(
        "rollout", help="simulate tracking a plan", description="Simulate tracking a plan."
    )
    r.add_argument("plan", help="Plan JSON file (as `uniplan plan` prints), or '-'")
    r.add_argument("--epsilon", type=float, default=0.1, help="point P ahead of the axle, m")
    r.add_argument("--gain", type=float, default=2.0, help="error decay rate K, 1/s")
    r.add_argument(
        "--initial-error", default="0,0,0", metavar="X,Y,THETA", help="world-frame offset, m,m,rad"
    )
    r.add_argument("--dt", type=float, default=0.01, help="RK4 step, s")
    r.add_argument("--sample-time", type=float, help="digital controller period, s")
    r.add_argument("--duration", type=float, help="simulated time, s")
    r.add_argument("--v-max", type=float, help="saturate |v|, m/s")
    r.add_argument("--omega-max", type=float, help="saturate |omega|, rad/s")
    r.add_argument("--position-noise", type=float, default=0.0, help="measurement std, m")
    r.add_argument("--heading-noise", type=float, default=0.0, help="measurement std, rad")
    r.add_argument("--seed", type=int, default=0, help="noise seed")
    r.add_argument("--problem", help="Problem JSON whose discs the tracked path is checked against")
    r.add_argument("--output", "-o", help="write the rollout here")
    r.add_argument("--format", choices=("json", "csv"), default="json", help="of --output")
    r.add_argument("--plot", metavar="FILE.png", help="draw the run over its reference")
    r.set_defaults(handler=cmd_rollout)


def _add_serve_parser(commands: Subparsers) -> None:
    s = commands.add_parser(
        "serve",
        help="start the HTTP service",
        description="Start the HTTP service (flags override UNIPLAN_HOST/PORT/WORKERS).",
    )
    s.add_argument("--host")
    s.add_argument("--port", type=int)
    s.add_argument("--workers", type=_positive_int, help="solver processes")
    s.add_argument("--open", action="store_true", help="open the planning page once ready")
    s.set_defaults(handler=cmd_serve)


def _add_bench_parser(commands: Subparsers) -> None:
    b = commands.add_parser("bench", help="batch studies", description="Batch studies.")
    bench = b.add_subparsers(dest="bench_command", required=True, metavar="STEP")
    g = bench.add_parser("generate", help="write a scenario suite (JSON Lines)")
    _add_suite_flags(g)
    g.add_argument("--output", "-o", help="suite file (default stdout)")
    g.set_defaults(handler=cmd_bench_generate)
    _add_bench_run_parser(bench)
    summary = bench.add_parser("summary", help="summarise a records file")
    summary.add_argument("records", help="records file (JSON Lines)")
    summary.add_argument("--plots", metavar="DIR", help="write distributions.png and plans.png")
    summary.set_defaults(handler=cmd_bench_summary)


def _add_bench_run_parser(bench: Subparsers) -> None:
    run = bench.add_parser(
        "run",
        help="run a suite, resumably",
        description="Plan every scenario with every method; a record a line in --output. "
        "A rerun with the same --output skips what is done.",
    )
    run.add_argument("suite", nargs="?", help="suite file (default: generate one)")
    _add_suite_flags(run)
    run.add_argument("--output", "-o", required=True, help="records file (JSON Lines)")
    run.add_argument("--methods", default="optimal,seed", help="comma-separated (optimal,seed)")
    run.add_argument(
        "--workers", type=_positive_int, help="local processes (default: one per core)"
    )
    run.add_argument("--scheduler", help="Dask scheduler, tcp://host:port, or 'local'")
    run.add_argument("--url", help="a running uniplan service")
    run.add_argument("--jobs", type=_positive_int, default=2, help="concurrent requests with --url")
    run.add_argument("--api-key", default=os.environ.get("UNIPLAN_API_KEY"), help="with --url")
    run.add_argument(
        "--timeout",
        type=float,
        metavar="SECONDS",
        help="with --url: each request's deadline (timeout_s; the service caps it at its "
        "UNIPLAN_MAX_TIMEOUT_S), default the service's own (UNIPLAN_DEADLINE_S, 10 s)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--plots", metavar="DIR", help="write distributions.png and plans.png")
    run.set_defaults(handler=cmd_bench_run)


def _add_demo_parser(commands: Subparsers) -> None:
    d = commands.add_parser(
        "demo", help="the exam's exercise end to end", description="The exam's exercise."
    )
    d.add_argument("--output", "-o", default="uniplan-demo.png", help="picture to write")
    d.set_defaults(handler=cmd_demo)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uniplan",
        description="Optimal, provably collision-free trajectories for unicycle robots.",
        epilog="Exit codes: 0 ok; 1 plan not safe (still written); 2 invalid input; "
        "130 interrupted batch; 141 output pipe closed.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_plan_parser(commands)
    _add_rollout_parser(commands)
    _add_serve_parser(commands)
    _add_bench_parser(commands)
    _add_demo_parser(commands)
    return parser


#: Flags whose value may start with a minus sign (``--goal -1,0,0``).
NUMBER_LIST_FLAGS = ("--start", "--goal", "--obstacle", "--initial-error")


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--goal -1,0,0`` -> ``--goal=-1,0,0``: argparse would take ``-1,0,0`` for a flag."""
    joined: list[str] = []
    items = list(argv)
    k = 0
    while k < len(items):
        item = items[k]
        following = items[k + 1] if k + 1 < len(items) else ""
        if item in NUMBER_LIST_FLAGS and following[:2] in {f"-{d}" for d in "0123456789."}:
            joined.append(f"{item}={following}")
            k += 2
        else:
            joined.append(item)
            k += 1
    return joined


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(_join_negative_values(argv))
    try:
        return int(args.handler(args))
    except UsageError as exc:
        print(f"uniplan: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except InvalidProblem as exc:
        for error in exc.errors:
            print(f"uniplan: {error.field}: {error.message}", file=sys.stderr)
        return EXIT_INVALID
    except ImportError as exc:
        print(f"uniplan: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except BrokenPipeError:
        # The reader went away (`| head`): end quietly, as Unix tools do, with no traceback
        # when the interpreter flushes stdout on exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except OSError as exc:  # a file that cannot be read or written
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"uniplan: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())

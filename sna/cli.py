"""The command line: ``sna run | validate | schema | aircraft | plot | inspect | campaign``.

Thin shell: parses arguments, calls the library, maps errors to exit codes
(0 done, 1 internal error, 2 bad input) and one-line messages (``--debug`` for tracebacks).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

from sna import __version__, outputs
from sna.errors import InputError
from sna.registry import DYNAMICS
from sna.terminal import EscapingStream

__all__ = ["main"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INPUT = 2


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sna",
        description="sna: a sense-and-avoid testbed for small fixed-wing UAVs (the P 200).",
    )
    parser.add_argument("--version", action="version", version=f"sna {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logs")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = commands.add_parser("run", help="fly a scenario headless and write its result")
    run.add_argument("scenario", type=Path, help="scenario TOML file")
    run.add_argument("--seed", type=_non_negative_int, help="override the scenario's seed")
    run.add_argument("--out", type=Path, help="output folder (default logs/<scenario stem>/)")
    run.add_argument("--duration", type=_positive_float, metavar="S", help="simulated seconds")
    run.add_argument("--dynamics", choices=DYNAMICS.kinds(), help="override the scenario's backend")
    run.add_argument("--no-log", action="store_true", help="do not write DIR/run.mcap")
    run.add_argument(
        "--force", action="store_true", help="move another run's outputs in DIR to DIR/previous/"
    )
    run.add_argument(
        "--campaign-run",
        type=_non_negative_int,
        metavar="I",
        help="replay run I of the scenario's [campaign] exactly (its seed and overrides)",
    )
    run.add_argument(
        "--strategy", help="with --campaign-run: the strategy (default: the scenario's)"
    )
    _add_live_arguments(run)
    run.set_defaults(handler=_cmd_run)

    campaign = commands.add_parser("campaign", help="Monte Carlo campaign over a scenario")
    campaign.add_argument("scenario", type=Path, help="scenario TOML with a [campaign] section")
    campaign.add_argument("--runs", type=_positive_int, metavar="N", help="number of runs")
    campaign.add_argument(
        "--workers", type=_positive_int, metavar="K", help="local processes (default: cores)"
    )
    campaign.add_argument(
        "--strategies",
        metavar="a,b,...",
        help="strategies flown on every run (default: [campaign])",
    )
    campaign.add_argument("--out", type=Path, help="folder (default logs/<stem>-campaign/)")
    campaign.add_argument("--resume", action="store_true", help="finish a campaign in --out")
    campaign.add_argument("--keep-logs", action="store_true", help="keep every run's run.mcap")
    campaign.add_argument(
        "--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786"
    )
    campaign.add_argument("--no-progress", action="store_true", help="no progress bar")
    campaign.set_defaults(handler=_cmd_campaign)

    validate = commands.add_parser("validate", help="check scenario files without flying them")
    validate.add_argument("files", type=Path, nargs="+", metavar="FILE")
    validate.set_defaults(handler=_cmd_validate)

    schema = commands.add_parser("schema", help="print the JSON Schema of the scenario format")
    schema.set_defaults(handler=_cmd_schema)

    inspect = commands.add_parser("inspect", help="summarize a run log (MCAP), or recover one")
    inspect.add_argument("log", nargs="?", type=Path, help="the run.mcap to summarize")
    inspect.add_argument(
        "--recover", nargs=2, type=Path, metavar=("BROKEN", "FIXED"), help="rebuild a cut log"
    )
    inspect.add_argument("--force", action="store_true", help="--recover: replace FIXED")
    inspect.set_defaults(handler=_cmd_inspect)

    plot = commands.add_parser("plot", help="draw a scenario file or a flown run folder (PNG)")
    plot.add_argument("target", type=Path, help="SCENARIO.toml, or a RUN_DIR with run.mcap")
    plot.add_argument("--out", type=Path, metavar="FILE.png", help="where to write the picture")
    plot.set_defaults(handler=_cmd_plot)

    aircraft = commands.add_parser("aircraft", help="print the P 200 datasheet, computed live")
    aircraft.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the trim envelope")
    aircraft.set_defaults(handler=_cmd_aircraft)
    return parser


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _add_live_arguments(run: argparse.ArgumentParser) -> None:
    run.add_argument(
        "--live",
        nargs="?",
        const="127.0.0.1:8765",
        metavar="[HOST:]PORT",
        help="stream the run to Foxglove over WebSocket while it flies (default 127.0.0.1:8765)",
    )
    run.add_argument(
        "--speed",
        type=_speed,
        metavar="N|max",
        help="with --live: N times real time (default 1), or max: as fast as it runs",
    )


def _speed(text: str) -> float:
    return math.inf if text == "max" else _positive_float(text)


def _open_live(args: argparse.Namespace) -> Any:
    """The live stream of ``--live`` (or None); errors are one-line input errors."""
    if args.live is None:
        if args.speed is not None:
            raise InputError("--speed goes with --live")
        return None
    if args.no_log:
        raise InputError("--live streams what the log writes: drop --no-log")
    from sna.telemetry.live import LiveStream, parse_address

    try:
        host, port = parse_address(args.live)
    except ValueError as error:
        raise InputError(f"--live: {error}") from None
    speed = 1.0 if args.speed is None else args.speed
    stream = LiveStream(host, port, speed=None if math.isinf(speed) else speed)
    print(f"sna: streaming live on {stream.url} (open it in Foxglove)", file=sys.stderr)
    return stream


def _cmd_run(args: argparse.Namespace) -> int:
    from sna.api import run
    from sna.scenario import load_scenario
    from sna.summary import format_run_summary

    loaded = load_scenario(args.scenario)
    seed = args.seed
    if args.campaign_run is not None:
        from sna.campaign.flights import loaded_for_task, task_for_run

        if args.seed is not None:
            raise InputError("--seed and --campaign-run exclude each other (the run has a seed)")
        task = task_for_run(loaded, args.campaign_run, args.strategy)
        loaded = loaded_for_task(loaded.text, str(loaded.path), task)
        seed = task.seed
    elif args.strategy is not None:
        raise InputError("--strategy goes with --campaign-run")
    out_dir = args.out if args.out is not None else Path("logs") / loaded.stem
    live = _open_live(args)
    try:
        done = run(  # every check before anything is written, then the flight and its files
            loaded, seed=seed, duration_s=args.duration, dynamics=args.dynamics, out=out_dir,
            log=not args.no_log, live=live, force=args.force,
        )  # fmt: skip
    finally:
        if live is not None:
            live.close()
    if done.moved:
        print(f"moved {', '.join(done.moved)} of another run to {out_dir / 'previous'}/")
    result = done.result
    print(format_run_summary(result, out_dir))
    return EXIT_OK


def _cmd_campaign(args: argparse.Namespace) -> int:
    import functools

    from sna.campaign import run_campaign
    from sna.campaign.flights import campaign_definition, campaign_inputs_sha256, campaign_run
    from sna.campaign.report import format_summary
    from sna.errors import CampaignError
    from sna.scenario import load_scenario
    from sna.sim import prepare

    loaded = load_scenario(args.scenario)
    prepare(loaded)
    definition = campaign_definition(loaded)
    runs = args.runs if args.runs is not None else definition.runs
    if runs is None:
        raise CampaignError(f"{loaded.path}: give --runs N (the [campaign] section has no runs)")
    if args.strategies is not None:
        strategies = tuple(s.strip() for s in args.strategies.split(",") if s.strip())
    else:
        strategies = definition.strategies or (loaded.scenario.avoidance.strategy,)
    from sna.registry import STRATEGIES

    unknown = [s for s in strategies if s not in STRATEGIES]
    if unknown or not strategies:
        raise CampaignError(
            f"--strategies: must be among {', '.join(STRATEGIES.kinds())}, got {args.strategies!r}"
        )
    out_dir = args.out if args.out is not None else Path("logs") / f"{loaded.stem}-campaign"
    if args.scheduler is None:  # local workers fork from here with the kernels compiled
        from sna.campaign.flights import compile_kernels

        compile_kernels()
    result = run_campaign(
        definition.spec,
        functools.partial(campaign_run, loaded.text, str(loaded.path)),
        out_dir,
        runs=runs,
        strategies=strategies,
        scenario_text=loaded.text,
        workers=args.workers,
        resume=args.resume,
        scheduler=args.scheduler,
        keep_logs=args.keep_logs,
        progress=not args.no_progress,
        fields=(
            ("min_separation_m", "minimum separation [m]"),
            ("detection_range_m", "first detection range [m]"),
            ("extra_path_m", "extra path length [m]"),
        ),
        title=f"Campaign: {loaded.scenario.name} ({runs} runs)",
        mp_context="fork",
        inputs_sha256=campaign_inputs_sha256(loaded),
    )
    print(format_summary(result.summary))
    print(f"results   {out_dir / 'results.jsonl'}")
    print(f"report    {out_dir / 'report.md'}")
    if result.rows and result.errors == len(result.rows):
        first = next((row.get("error") for row in result.rows if row.get("error")), "")
        print(
            f"sna: error: every run of the campaign failed ({result.errors} error rows); "
            f"the first: {first}",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    return EXIT_OK


def _cmd_validate(args: argparse.Namespace) -> int:
    from sna.errors import ScenarioError
    from sna.scenario import load_scenario, upgrade_hint
    from sna.sim import prepare

    failed = False
    for path in args.files:
        try:
            loaded = load_scenario(path)
            prepare(loaded)
        except ScenarioError as error:
            failed = True
            for line in error.problems:
                print(f"sna: error: {line}", file=sys.stderr)
        else:
            print(f"{path}: ok")
            hint = upgrade_hint(loaded)
            if hint is not None:
                print(f"sna: note: {hint}", file=sys.stderr)
    return EXIT_INPUT if failed else EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    from sna.scenario import json_schema

    print(json.dumps(json_schema(), indent=2, sort_keys=True))
    return EXIT_OK


def _cmd_inspect(args: argparse.Namespace) -> int:
    from sna.telemetry.inspect import main_inspect

    if args.recover is None and args.log is None:
        raise InputError("sna inspect: give a LOG.mcap, or --recover BROKEN FIXED")
    return main_inspect(args)


def _cmd_plot(args: argparse.Namespace) -> int:
    from sna import plots

    target: Path = args.target
    if target.is_dir():
        log = target / outputs.LOG_NAME
        if not log.exists():
            part = log.with_name("run.mcap.part")
            hint = (
                f" (an unfinished {part.name} is there: sna inspect --recover)"
                if part.exists()
                else ""
            )
            raise InputError(f"{log}: no such file; sna plot RUN_DIR needs the run's log{hint}")
        out = args.out if args.out is not None else target / "plot.png"
        outputs.check_same_run(log)
        written = plots.plot_run(log, out)
    else:
        from sna.paths.bezier import BezierPath
        from sna.scenario import load_scenario

        loaded = load_scenario(target)
        scenario = loaded.scenario
        path = BezierPath.from_points(scenario.path.waypoints_m, scenario.path.construction)
        out = args.out if args.out is not None else Path("logs") / loaded.stem / "scenario.png"
        proposals = plots.proposed_curves(scenario) if scenario.avoidance.strategy != "none" else ()
        written = plots.plot_path(
            path,
            scenario.path.waypoints_m,
            out,
            obstacles=plots.world_obstacles(loaded),
            title=scenario.name,
            proposals=proposals,
        )
        if scenario.map.obstacle_matrix is not None:  # the paper's Fig. 9 of the known map
            from sna.mapping.figures import plot_fig9
            from sna.mapping.occupancy import load_obstacle_matrix

            matrix = Path(scenario.map.obstacle_matrix)
            matrix = matrix if matrix.is_absolute() else loaded.path.parent / matrix
            fig9 = out.with_name(out.stem + "_fig9.png")
            plot_fig9(
                load_obstacle_matrix(matrix), scenario.map.cell_m, scenario.map.saturation_m, fig9
            )
            print(f"wrote {fig9}")
    print(f"wrote {written}")
    return EXIT_OK


def _cmd_aircraft(args: argparse.Namespace) -> int:
    from sna.datasheet import main_aircraft

    return main_aircraft(args)


def main(argv: list[str] | None = None) -> int:
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = EscapingStream(sys.stdout), EscapingStream(sys.stderr)
    try:
        return _main(argv)
    finally:
        sys.stdout, sys.stderr = saved


def _main(argv: list[str] | None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.handler(args) or EXIT_OK)
    except InputError as error:
        if args.debug:
            raise
        problems = getattr(error, "problems", None) or [str(error)]
        for line in problems:
            print(f"sna: error: {line}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`)
        sys.stderr.close()
        return EXIT_OK
    except Exception as error:  # an internal error: one line unless --debug
        if args.debug:
            raise
        print(f"sna: internal error: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_INTERNAL

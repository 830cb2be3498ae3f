"""Command line of lasertwin.

    lasertwin study [--rig FILE.toml] [--tissue T ...] [--trials N] [--controller SPEC [--controller-params FILE|K=V ...]]
                    [--seed S] [--out DIR]
    lasertwin run   [--tissue T] [--controller C] [--seed S] [--save F.rrd | --spawn | --connect [URL]]
    lasertwin sweep CONFIG.toml [--backend ray|process|serial] [--address ADDR] [--out DIR]
    lasertwin region   [--tissue T ...] [--power W] [--radius-mm R] [--out DIR]   (region-of-interest heating)
    lasertwin bench NAME [--quick] [--json] | report [--out docs/benchmarks.md]
    lasertwin sensitivity CONFIG.toml | calibrate CONFIG.toml [--logs F.csv ...]   (the reality gap)
    lasertwin --debug COMMAND ...   (or LASERTWIN_DEBUG=1): a traceback with any error

Every flag, path and input file is checked before work starts.  Every error is one line on
stderr (``lasertwin: error: ...``) and a distinct exit code (:data:`EXIT_CODES`, docs/cli.md):

    0 ok; 1 a trial or a check failed; 2 usage (argparse); 3 input (a bad value, path, config
    file or output folder); 4 system (the OS or environment refused: disk full, permission, I/O,
    no Rerun viewer or display); 5 internal
    error (a bug: rerun with --debug for the traceback); 128 + N stopped by signal N (130
    SIGINT / Ctrl-C, 143 SIGTERM); 141 stdout closed (broken pipe).

Adding a command: a ``_add_<name>(sub)`` that defines its arguments and sets ``handler`` (a
function of the parsed arguments returning the exit code), called from :func:`build_parser`.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import traceback
from typing import Any

from lasertwin.common import validate as check
from lasertwin.common.files import check_output_dir
from lasertwin.exceptions import ParameterError
from .exits import (EXIT_BROKEN_PIPE, EXIT_CODES, EXIT_FAILED, EXIT_INPUT, EXIT_INTERNAL, EXIT_OK, EXIT_SYSTEM, EXIT_USAGE,
                    exit_code_of, one_line, quiet_stdout, report_error, signals_as_interrupts)

__all__ = ["main", "build_parser", "EXIT_CODES", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INPUT", "EXIT_SYSTEM",
           "EXIT_INTERNAL", "EXIT_BROKEN_PIPE"]

#: Longest simulated protocol phase a flag may ask for [s] (the paper's trial is 90 s).
MAX_PHASE_S = 3600.0
#: Most specimens per tissue a study may ask for (the paper has 5; more is a sweep's job).
MAX_STUDY_TRIALS = 10_000


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line (the usage itself is in --help)."""

    def error(self, message: str) -> Any:  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: usage error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="lasertwin", description="Digital twin of robotic laser tissue heating.",
                     epilog="exit codes: 0 ok, 1 trial/check failed, 2 usage, 3 input, 4 system, 5 internal, "
                            "130/143 interrupted (SIGINT/SIGTERM), 141 stdout closed (docs/cli.md)")
    from lasertwin import __version__

    parser.add_argument("--version", action="version", version=f"lasertwin {__version__}")
    parser.add_argument("--debug", action="store_true", help="print the traceback of any error (also LASERTWIN_DEBUG=1)")
    parser.add_argument("--verbose", action="store_true",
                        help="let third-party libraries log (pyabc, Ray, numba, ...); by default only their warnings show")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_study(sub)
    _add_run(sub)
    _add_sweep(sub)
    _add_region(sub)
    _add_bench(sub)
    from . import calibrate, sensitivity

    for name, mod, text in (("sensitivity", sensitivity, "Sobol indices of RMSE, overshoot, hold error to the unknowns"),
                            ("calibrate", calibrate, "ABC-SMC of unknowns against the paper's RMSE or a lab's trial logs")):
        getattr(mod, f"add_{name}_arguments")(command := sub.add_parser(name, help=text))
        command.set_defaults(handler=getattr(mod, f"run_{name}_from_args"))
    return parser


# ------------------------------------------------------------------------------------ commands
def _add_study(sub: Any) -> None:
    from lasertwin.physics.tissue import TISSUE_NAMES

    study = sub.add_parser("study", help="the paper's four-tissue study (the main job)")
    study.add_argument("--tissue", action="append", choices=TISSUE_NAMES, help="tissue (repeat for several; default all four)")
    study.add_argument("--rig", default=None, metavar="FILE.toml",
                       help="the rig the study runs on (default: the paper's, lasertwin/apps/study/rigs/paper.toml; "
                            "docs/rigs.md); the options below override it where given")
    study.add_argument("--trials", type=int, default=None, help="specimens per tissue (default the rig's: 5, as the paper)")
    _add_controller_args(study)
    study.set_defaults(controller=None)  # the rig's law unless given
    study.add_argument("--seed", type=int, default=None, help="the study's seed (default the rig's: 0)")
    study.add_argument("--out", default="results/study", help="output folder (default results/study)")
    study.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    study.add_argument("--no-progress", action="store_true", help="no progress bar")
    study.add_argument("--fidelity", choices=("full", "fast"), default=None,
                       help="full twin (default, unless the rig says) or the fast reduced one (normal beam on the axis)")
    study.add_argument("--fresh", action="store_true",
                       help="clean --out of an earlier study first (by default the same study resumes, another is refused)")
    study.add_argument("--record", choices=("none", "median", "all"), default="median",
                       help="Rerun recordings: each tissue's median trial (default), every trial, or none")
    study.add_argument("--trial-timeout", type=float, default=None, metavar="S",
                       help="wall-clock limit of one trial [s] (default 3600): a stuck trial ends as 'timeout'")
    study.add_argument("--max-rmse", type=float, default=None,
                       help="exit 1 if any tissue's mean RMSE [K] exceeds this, or a trial runs away or trips the interlock (CI)")
    study.set_defaults(handler=_study)


def _controller_spec(text: str) -> str:
    """--controller's syntax (a usage error); loading it is checked before work (an input error)."""
    from lasertwin.control.plugins import parse_spec

    try:
        parse_spec(text)
    except ParameterError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def _add_controller_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--controller", default="adaptive", metavar="SPEC", type=_controller_spec,
                        help="adaptive (default), pi, fixed, or your own: path/to/file.py:ClassName or "
                             "package.module:ClassName (checked before any trial; its file's SHA-256 is recorded)")
    parser.add_argument("--controller-params", action="extend", nargs="+", default=[], metavar="FILE.toml|KEY=VALUE",
                        help="the controller's parameters: a TOML file and/or key=value pairs (values read as TOML)")


def _add_run(sub: Any) -> None:
    from . import viz
    from lasertwin.physics.tissue import TISSUE_NAMES

    run = sub.add_parser("run", help="one closed-loop trial, optionally shown in Rerun")
    run.add_argument("--tissue", choices=TISSUE_NAMES, default="gelatin")
    _add_controller_args(run)
    run.add_argument("--seed", type=int, default=0, help="study seed: the specimen is trial 0 of this tissue")
    run.add_argument("--nominal", action="store_true", help="the tissue's default properties instead of a drawn specimen")
    run.add_argument("--fidelity", choices=("full", "fast"), default="full", help="full twin (default) or the fast reduced one")
    viz.add_viewer_args(run)
    run.set_defaults(handler=_run)


def _add_sweep(sub: Any) -> None:
    from .sweep import add_sweep_arguments

    sweep = sub.add_parser("sweep", help="parameter sweep from a TOML file (Ray, process pool or serial)")
    add_sweep_arguments(sweep)
    sweep.set_defaults(handler=_sweep)


def _add_region(sub: Any) -> None:
    from .region.cli import add_region_arguments

    region = sub.add_parser("region", help="heat a region of interest by scanning the fibre (the paper's future work)")
    add_region_arguments(region)
    region.set_defaults(handler=_region)


def _add_bench(sub: Any) -> None:
    from .perf import BENCHMARKS

    bench = sub.add_parser("bench", help="print speed figures of a part of the twin, or write docs/benchmarks.md",
                           description="lasertwin bench NAME prints one benchmark's figures; lasertwin bench report "
                                       "runs every benchmark's quick form and writes them, with the machine they "
                                       "ran on, to a markdown file (docs/benchmarks.md)")
    bench.add_argument("name", choices=[*sorted(BENCHMARKS), "report"],
                       help="what to benchmark, or report: all of them (quick) into --out")
    bench.add_argument("--json", action="store_true", help="also print the figures as JSON")
    bench.add_argument("--quick", action="store_true", help="a shorter run (smoke check; report always runs these)")
    bench.add_argument("--out", default=None, metavar="FILE.md",
                       help="report only: the markdown file to write (default docs/benchmarks.md)")
    bench.set_defaults(handler=_bench)


# ------------------------------------------------------------------------------- input checks
def _at_least(flag: str, value: int | None, low: int, detail: str = "") -> None:
    if value is not None and value < low:
        raise ParameterError(flag, value, f"an integer >= {low}", detail)


def _check_workers(args: argparse.Namespace) -> None:
    from .sweep.run import max_workers

    _at_least("--workers", args.workers, 1, "leave --workers out for all cores")
    if args.workers is not None and args.workers > max_workers():
        raise ParameterError("--workers", args.workers, f"an integer in [1, {max_workers()}]",
                             f"{max_workers() // (os.cpu_count() or 1)} processes per core at most")


def _check_study(args: argparse.Namespace) -> None:
    _at_least("--trials", args.trials, 1)
    if args.trials is not None and args.trials > MAX_STUDY_TRIALS:
        raise ParameterError("--trials", args.trials, f"an integer in [1, {MAX_STUDY_TRIALS}]",
                             "specimens per tissue; for more, write a sweep")
    _check_workers(args)
    _at_least("--seed", args.seed, 0)
    if args.max_rmse is not None:
        check.non_negative("--max-rmse", args.max_rmse, "K")
    if args.trial_timeout is not None:
        check.in_range("--trial-timeout", args.trial_timeout, 0.0, 7 * 86400.0, "s", lo_open=True)
    check_output_dir(args.out, "--out")


def _check_run(args: argparse.Namespace) -> None:
    _at_least("--seed", args.seed, 0)
    if getattr(args, "save", None):
        from pathlib import Path

        from lasertwin.common.files import check_output_file

        save = Path(args.save)
        if save.is_dir():
            raise ParameterError("--save", args.save, "a .rrd file path", "it is a directory")
        check_output_file(save, "--save")  # never a device, FIFO or socket


def _check_region(args: argparse.Namespace) -> None:
    for power in args.power or ():
        check.positive("--power", power, "W")
    check.positive("--radius-mm", args.radius_mm, "mm")
    check.non_negative("--margin-mm", args.margin_mm, "mm")
    check.finite("--target", args.target, "degC")
    check.in_range("--ramp", args.ramp, 0.0, MAX_PHASE_S, "s", lo_open=True)
    check.in_range("--hold", args.hold, 0.0, MAX_PHASE_S, "s")
    check_output_dir(args.out, "--out")


def _study(args: argparse.Namespace) -> int:
    _check_study(args)
    from .study import PAPER_RIG, format_table, load_rig, run_study
    from .study.run import TRIAL_TIMEOUT_S, failed_trials

    from lasertwin.control.plugins import parse_params

    rig = load_rig(PAPER_RIG if args.rig is None else args.rig)
    params = parse_params(args.controller_params) if args.controller_params else None
    config = rig.study_config(tissues=tuple(args.tissue) if args.tissue else None, trials=args.trials, seed=args.seed,
                              controller=args.controller, controller_params=params, fidelity=args.fidelity)
    t0 = time.perf_counter()
    outcome = run_study(config, args.out, workers=args.workers, progress=not args.no_progress, record=args.record,
                        fresh=args.fresh, trial_timeout_s=args.trial_timeout or TRIAL_TIMEOUT_S)
    summary = outcome.summary
    print(format_table(summary))
    cpu = summary["cpu_time_by_part_s"]
    total_cpu = sum(cpu.values()) or 1.0
    parts = ", ".join(f"{k} {100 * v / total_cpu:.0f} %" for k, v in sorted(cpu.items(), key=lambda kv: -kv[1]))
    n = sum(len(t["trials"]) for t in summary["tissues"].values())
    print(f"{n} trials of {config.template.task.profile.duration_s:g} s in {time.perf_counter() - t0:.1f} s wall "
          f"({summary['wall_time_s']:.1f} s running trials); loop CPU time: {parts}")
    rec = summary.get("recordings", {})
    extra = f", {len(rec)} Rerun recordings ({args.out}/<tissue>_median.rrd; view with `rerun FILE`)" if rec else ""
    print(f"wrote {args.out}/summary.json, {args.out}/fig3.png, {args.out}/trials/*.csv|json{extra}")
    failed = failed_trials(outcome.results)
    if failed:  # the others ran and are written; these are named, each with its reason in its JSON
        report_error(f"error: {len(failed)} of {len(outcome.results)} trials failed: "
                     + "; ".join(f"{label} ({status}: {why})" for label, status, why in failed))
        return EXIT_FAILED
    if args.max_rmse is not None:
        bad = [k for k, t in summary["tissues"].items()
               if not t["rmse_measured_k"]["mean"] <= args.max_rmse or t["runaways"] or t["interlocks"]]
        if bad:
            print(f"FAIL: mean RMSE above {args.max_rmse} K, a runaway or an interlock trip in: {', '.join(bad)}", file=sys.stderr)
            return 1
        print(f"OK: every tissue's mean RMSE is at most {args.max_rmse} K; no trial ran away or tripped the interlock")
    return 0


def _run(args: argparse.Namespace) -> int:
    _check_run(args)
    from dataclasses import replace

    from tqdm import tqdm

    from . import viz
    from .study import StudyConfig, plan_trials, run_recorded
    from lasertwin.physics.tissue import get_tissue

    from lasertwin.control.plugins import parse_params

    spec = plan_trials(StudyConfig(tissues=(args.tissue,), trials=1, controller=args.controller, seed=args.seed,
                                   controller_params=parse_params(args.controller_params)))[0]
    bench = spec.config.bench
    bench = replace(bench, specimen=get_tissue(args.tissue)) if args.nominal else bench
    config = replace(spec.config, bench=replace(bench, fidelity=args.fidelity))
    options = viz.viewer_options(args)
    bar = tqdm(total=100, desc=f"{args.tissue} trial", unit="%", file=sys.stderr)

    def progress(fraction: float) -> None:
        bar.update(int(round(100 * fraction)) - bar.n)

    try:
        result, path = run_recorded(config, options, progress=progress)
        if result.failure is None:
            bar.update(100 - bar.n)
    finally:
        bar.close()  # also on an error: the bar's line ends before the error's line
    m = result.metrics
    print(f"{args.tissue} ({args.controller}): RMSE {m['rmse_measured_k']:.2f} K measured, {m['rmse_true_k']:.2f} K true; "
          f"max {m['max_true_c']:.1f} degC; d_f {100 * m['d_f_min_m']:.1f}-{100 * m['d_f_max_m']:.1f} cm; "
          f"status {result.status}{' (' + result.interlock['reason'] + ')' if result.interlock else ''}; "
          f"{result.wall_time_s:.1f} s wall")
    if path is not None:
        print(f"wrote {path} (view with `rerun {path}`)")
    if result.failure is not None:  # its controller failed or its watchdog fired
        report_error(f"error: the trial {result.status}: {result.failure['detail']}")
        return EXIT_FAILED
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep_from_args

    return run_sweep_from_args(args)


def _region(args: argparse.Namespace) -> int:
    _check_region(args)
    from .region.cli import run_region_from_args

    return run_region_from_args(args)


def _check_bench(args: argparse.Namespace) -> None:
    if args.out is None:
        return
    if args.name != "report":
        raise ParameterError("out", args.out, "only with `lasertwin bench report`")
    if not str(args.out) or os.path.isdir(args.out):
        raise ParameterError("out", args.out, "a file path (FILE.md), not a folder")
    from lasertwin.common.files import check_output_file

    check_output_file(args.out, "out")  # never a device, FIFO or socket


def _bench(args: argparse.Namespace) -> int:
    _check_bench(args)
    if args.name == "report":
        import shlex

        from .perf import dump
        from .perf.report import DEFAULT_OUT, write_report

        command = "lasertwin bench report" + (f" --out {shlex.quote(args.out)}" if args.out is not None else "")
        path, runs = write_report(args.out if args.out is not None else DEFAULT_OUT, command)
        failed = [run.name for run in runs if run.error is not None]
        if args.json:
            print(dump({run.name: run.figures for run in runs}))
        note = f"; failed: {', '.join(failed)}" if failed else ""
        print(f"wrote {path} ({len(runs)} benchmarks{note})")
        return EXIT_FAILED if failed else EXIT_OK
    from .perf import dump, get_benchmark

    figures = get_benchmark(args.name)(quick=args.quick)
    if args.json:
        print(dump(figures))
    return 0


# ---------------------------------------------------------------------------------------- main
#: Loggers of the libraries a command may load, kept to warnings unless ``--verbose``.
LIBRARY_LOGGERS = ("ABC", "pyabc", "ray", "numba", "matplotlib", "PIL", "rerun", "urllib3", "jax", "absl", "gymnasium")


def quiet_libraries(verbose: bool) -> None:
    """Third-party logging at WARNING (or, with ``verbose``, INFO, with a handler on stderr)."""
    import logging

    level = logging.INFO if verbose else logging.WARNING
    for name in LIBRARY_LOGGERS:
        logging.getLogger(name).setLevel(level)
    if verbose and not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(name)s %(levelname)s: %(message)s")


def main(argv: list[str] | None = None) -> int:
    """Run one command; return its exit code (see the module docstring and docs/cli.md)."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    head = args_in[: args_in.index("--")] if "--" in args_in else args_in
    debug = "--debug" in head or os.environ.get("LASERTWIN_DEBUG", "") not in ("", "0")
    if "--debug" in head:  # accepted anywhere before "--", not only before the command
        args_in = [a for a in head if a != "--debug"] + args_in[len(head):]
    code: int
    try:
        with signals_as_interrupts():
            args = build_parser().parse_args(args_in)
            quiet_libraries(args.verbose)
            code = args.handler(args)
            if sys.stdout is not None:
                sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
    except SystemExit:
        raise
    except BaseException as err:  # noqa: BLE001 - every error ends as one line and an exit code
        code, line = exit_code_of(err)
        if isinstance(err, BrokenPipeError):
            quiet_stdout()
        if debug:
            traceback.print_exc()
        report_error(line)
    return code


if __name__ == "__main__":
    sys.exit(main())

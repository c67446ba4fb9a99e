"""The ``lfteach`` command: run a scenario, print its metrics, write its figures.

::

    lfteach run                          # the embedded default scenario
    lfteach run my.toml --seed 3 --out results/ --no-plots
    lfteach montecarlo --runs 200 --seed 1 --out mc/   # many runs at once: NEES/NIS verdicts
    lfteach scenario > my.toml           # start a scenario of your own from the default
    lfteach lab                          # copy the course to ./lfteach-course, open it in JupyterLab
    lfteach site --out site/             # the course as a static HTML site (executes every notebook)
    lfteach course export --nbgrader DIR # the course as an nbgrader course (pip install lfteach[instructor])
    lfteach progress                     # your exercises passed, notebook by notebook, and the next one
    lfteach info                         # versions, the course folder: what to paste into a question

Errors in what you give it (a bad scenario file, a bad seed, an output folder it
cannot write) are one line on stderr and exit code 2; there is no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import os
import sys
from pathlib import Path

from lfteach import __version__
from lfteach._io import atomic_file, check_writable_folder, write_text_atomic
from lfteach.coursefolder import DEFAULT_FOLDER as DEFAULT_COURSE_FOLDER
from lfteach.scenario import ScenarioError

__all__ = ["consistency_table", "main"]

#: Runs with at least this many steps show a progress bar (when stderr is a terminal).
PROGRESS_MIN_STEPS = 3000


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse prints usage + message; we want one line
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed must be a non-negative integer, got {text!r}")
    return value


def _runs(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--runs must be a whole number >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"--runs must be a whole number >= 1, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``lfteach`` command (also used for ``--help``)."""
    parser = _Parser(
        prog="lfteach",
        description="lfteach: a leader and its followers, each estimating its pose with an EKF "
        "(GPS, wheel encoders, camera), through GPS outages and lost radio links.",
    )
    parser.add_argument("--version", action="version", version=f"lfteach {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    run = sub.add_parser(
        "run",
        help="run a scenario: print a summary, write metrics.json, result.npz and figures",
        description="Run one simulation of the leader and its followers. Prints a summary table and "
        "writes metrics.json (per-robot errors, distance keeping, events), result.npz "
        "(every time series; load it with lfteach.load_result) and the figures into DIR.",
    )
    run.add_argument(
        "scenario",
        nargs="?",
        metavar="SCENARIO",
        help="scenario file (.toml). Default: the embedded default scenario "
        "(print it with `lfteach scenario`).",
    )
    run.add_argument(
        "--seed",
        type=_seed,
        metavar="N",
        help="seed of every random draw (a non-negative integer). Default: the "
        "scenario's [simulation] seed. The same seed gives the same run.",
    )
    run.add_argument(
        "--out",
        metavar="DIR",
        default="lfteach-output",
        help="folder to write into, created if missing (default: %(default)s)",
    )
    run.add_argument(
        "--no-plots",
        action="store_true",
        help="do not draw the figures (faster; metrics.json and result.npz are still written)",
    )
    run.add_argument(
        "--quiet",
        action="store_true",
        help="do not print the run's messages (persistent GPS outage, link lost, ...) as they happen",
    )
    prog = run.add_mutually_exclusive_group()
    prog.add_argument("--progress", action="store_true", help="always show a progress bar")
    prog.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    mc = sub.add_parser(
        "montecarlo",
        help="run a scenario many times at once: NEES/NIS consistency verdicts, montecarlo.json, a figure",
        description="Run a scenario N times as one batch (run i seeded with SeedSequence(S).spawn(N)[i], so "
        "`lfteach.montecarlo.run(...).run(i)` replays it alone). Prints the filters' consistency verdicts "
        "and writes montecarlo.json (verdicts, ANEES/ANIS, per fault phase, event counts) and nees_nis.png "
        "(NEES per robot and NIS per sensor with their chi-square bands) into DIR.",
    )
    mc.add_argument(
        "scenario",
        nargs="?",
        metavar="SCENARIO",
        help="scenario file (.toml). Default: the embedded default scenario "
        "(print it with `lfteach scenario`). Its encoder_design must be \"input\".",
    )
    mc.add_argument(
        "--runs",
        type=_runs,
        metavar="N",
        default=100,
        help="number of runs (a whole number >= 1; default: %(default)s). Memory grows with it: "
        "under 1 GiB for 1000 runs of the default scenario.",
    )
    mc.add_argument(
        "--seed",
        type=_seed,
        metavar="S",
        help="seed of the batch (a non-negative integer). Default: the scenario's [simulation] seed. "
        "The same seed gives the same batch.",
    )
    mc.add_argument(
        "--out",
        metavar="DIR",
        default="lfteach-montecarlo",
        help="folder to write into, created if missing (default: %(default)s)",
    )
    mc.add_argument("--no-plots", action="store_true",
                    help="do not draw nees_nis.png (montecarlo.json is still written)")
    mprog = mc.add_mutually_exclusive_group()
    mprog.add_argument("--progress", action="store_true", help="always show a progress bar")
    mprog.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    scen = sub.add_parser(
        "scenario",
        help="print the default scenario file (every parameter, its unit and default)",
        description="Print the embedded default scenario: every parameter with its unit and default. "
        "Save it, change what you want (or delete the keys you keep), and pass it to "
        "`lfteach run`.",
    )
    scen.add_argument("--out", metavar="FILE", help="write to FILE instead of standard output")
    lab = sub.add_parser(
        "lab",
        help="copy the course into a folder of yours and open it in JupyterLab",
        description="Copy the course (exercises/, solutions/, data/) into DIR and start JupyterLab there: "
        "work in exercises/, compare with solutions/. Run it again at any time: a notebook you changed is "
        "never overwritten; if the installed lfteach has a newer version of it, lfteach says so and "
        "--update takes the new one (keeping yours in DIR/backups/). Extra arguments after -- go to "
        "JupyterLab.",
    )
    lab.add_argument(
        "--dir",
        metavar="DIR",
        default=DEFAULT_COURSE_FOLDER,
        help="the course folder, created if missing (default: ./%(default)s)",
    )
    lab.add_argument(
        "--update", action="store_true",
        help="take the installed version of notebooks you changed too (yours go to DIR/backups/<time>/)",
    )  # fmt: skip
    lab.add_argument(
        "--dry-run", action="store_true",
        help="copy or update the course folder, then print the JupyterLab command instead of running it",
    )  # fmt: skip
    lab.add_argument("jupyter_args", nargs=argparse.REMAINDER, metavar="...", help="passed on to JupyterLab")
    site = sub.add_parser(
        "site",
        help="execute the course and write it as a static HTML site",
        description="Execute every worked notebook of the installed course (solutions/) in a fresh kernel "
        "and write a static site into DIR: index.html with the course map, one page per notebook with "
        "its figures and animations and previous/next links, and the notebooks to download. The pages "
        "load nothing from the network: formulas show as TeX, each widget as the figure it drew.",
    )
    site.add_argument(
        "--out", metavar="DIR", default="lfteach-site",
        help="folder to write into, created if missing (default: %(default)s)",
    )  # fmt: skip
    site.add_argument(
        "--notebooks", nargs="+", metavar="N",
        help="build only these notebooks (numbers such as 03 or file stems); the links skip the others",
    )  # fmt: skip
    site.add_argument(
        "--source", metavar="DIR", help="the notebooks' folder (default: the installed course's solutions/)"
    )
    from lfteach._coursecmd import add_course_parser

    add_course_parser(sub)  # lfteach course export --nbgrader DIR (lfteach/grading.py)
    prog_cmd = sub.add_parser(
        "progress",
        help="your progress in the course: exercises passed per notebook, the last mistake, what next",
        description="Print a table per notebook of the course folder: exercises passed / all, the last "
        "mistake a check named for each unfinished one, and the next notebook to open (the first, in "
        "course order, with an unfinished exercise). Every exercise check you run in a notebook of the "
        "course folder records its outcome in DIR/.lfteach-progress.jsonl; nothing leaves your machine.",
    )
    prog_cmd.add_argument(
        "--dir", metavar="DIR",
        help="the course folder (default: the one the current folder is in, else ./lfteach-course)",
    )  # fmt: skip
    shown = prog_cmd.add_mutually_exclusive_group()
    shown.add_argument("--json", action="store_true",
                       help="print the progress as JSON (for instructors' scripts) instead of the table")
    shown.add_argument("--reset", action="store_true",
                       help="forget the progress: remove DIR/.lfteach-progress.jsonl (asks first)")
    prog_cmd.add_argument("--yes", action="store_true", help="with --reset: do not ask for confirmation")
    info = sub.add_parser(
        "info",
        help="print the setup: versions of lfteach, Python and the course's packages; the course folder",
        description="Print what an instructor asks for first when something breaks: the versions of "
        "lfteach, Python, numpy, matplotlib, ipywidgets, jupyterlab, filterpy and nbval (\"not installed\" "
        "for a missing one), the course folder, and whether the course copy is older than the installed "
        "lfteach.",
    )
    info.add_argument(
        "--dir", metavar="DIR",
        help="the course folder (default: the one the current folder is in, else ./lfteach-course)",
    )  # fmt: skip
    info.add_argument("--json", action="store_true", help="print the setup as JSON instead of lines")
    return parser


@contextlib.contextmanager
def _messages_to_stderr(enabled: bool):
    """Print the library's log messages (the monitors of §VII-VIII) as ``lfteach: ...`` lines.

    For the run, the command's handler is the logger's only one (a notebook's
    :func:`lfteach.show_messages` does not print each line a second time); the
    handlers it had before (the library's NullHandler among them) are put back.
    """
    logger = logging.getLogger("lfteach")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("lfteach: %(message)s"))
    saved = logger.level, logger.propagate, list(logger.handlers)
    if enabled:
        logger.handlers = [handler]
        logger.setLevel(logging.INFO)
    else:
        logger.handlers = [logging.NullHandler()]
        logger.setLevel(logging.CRITICAL + 1)
    logger.propagate = False
    try:
        yield
    finally:
        logger.handlers = saved[2]
        logger.setLevel(saved[0])
        logger.propagate = saved[1]


def _out_folder(name: str) -> Path:
    """The --out folder, created if missing and checked writable before any work starts."""
    out = Path(name)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: not a folder")
    try:
        check_writable_folder(out)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write into the folder ({exc.strerror or exc})") from None
    return out


def _run(args) -> int:
    from lfteach.result import summary_table
    from lfteach.scenario import load_scenario
    from lfteach.sim import simulate

    scenario = load_scenario(args.scenario)
    out = _out_folder(args.out)
    n_steps = scenario.simulation.n_steps
    show = args.progress or (not args.no_progress and n_steps >= PROGRESS_MIN_STEPS and sys.stderr.isatty())
    with _messages_to_stderr(not args.quiet):
        if show:
            from tqdm import tqdm

            with tqdm(total=n_steps, unit="step", desc="simulating", leave=False, file=sys.stderr) as bar:
                result = simulate(scenario, seed=args.seed, progress=bar.update)
        else:
            result = simulate(scenario, seed=args.seed)
    metrics = result.metrics()
    written = []
    try:
        write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2) + "\n")
        written.append(out / "metrics.json")
        result.save(out / "result.npz")
        written.append(out / "result.npz")
        if not args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
            from lfteach.plotting import save_figures

            written += save_figures(result, out)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    except ValueError as exc:  # SimResult.save names the file it could not write
        raise UsageError(f"--out {out}: {exc}") from None
    print(
        f"lfteach run: {scenario.source}, seed {result.seed}, {result.duration:g} s, "
        f"{len(result.robots)} robots"
    )
    print(summary_table(metrics))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _verdict_cell(report: dict) -> str:
    mean = report["time_mean"]
    share = report["share_in_band"]
    mean_text = "-" if mean is None else format(mean, ".2f")
    share_text = "-" if share is None else format(share, ".0%")
    return f"{mean_text:>8}  {share_text:>7}  {'pass' if report['passed'] else 'FAIL'}"


def consistency_table(report: dict) -> str:
    """The short table ``lfteach montecarlo`` prints: one line per NEES and NIS verdict.

    Parameters
    ----------
    report : dict
        From :meth:`lfteach.montecarlo.MonteCarloResult.consistency`.

    Returns
    -------
    str
        Lines joined by ``"\\n"``, no trailing newline.

    Examples
    --------
    >>> v = {"time_mean": 3.1, "share_in_band": 0.8, "passed": True}
    >>> print(consistency_table({"n_runs": 50, "nees": {"leader": v}, "nis": {"gps": {"leader": v}}}))
    consistency over 50 runs (time-mean of the run average; share of steps in the 95% band)
    test    robot         mean  in band  verdict
    NEES    leader        3.10      80%  pass
    NIS gps leader        3.10      80%  pass
    """
    rows = [("NEES", name, rep) for name, rep in report["nees"].items()]
    for sensor, per_robot in report["nis"].items():
        rows += [(f"NIS {sensor}", name, rep) for name, rep in per_robot.items()]
    w_test = max(len("test"), *(len(r[0]) for r in rows))
    w_name = max(len("robot"), *(len(r[1]) for r in rows))
    lines = [
        f"consistency over {report['n_runs']} runs "
        "(time-mean of the run average; share of steps in the 95% band)",
        f"{'test'.ljust(w_test)} {'robot'.ljust(w_name)}  {'mean':>8}  {'in band':>7}  verdict",
    ]
    lines += [f"{test.ljust(w_test)} {name.ljust(w_name)}  {_verdict_cell(rep)}" for test, name, rep in rows]
    return "\n".join(lines)


def _montecarlo(args) -> int:
    from lfteach.montecarlo import run as montecarlo_run
    from lfteach.result import EVENT_KINDS
    from lfteach.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if scenario.estimator.encoder_design != "input":
        raise UsageError(
            f"montecarlo: {scenario.source}: [estimator] encoder_design must be \"input\" for a batch, "
            f"got {scenario.estimator.encoder_design!r} (run design b with `lfteach run`)"
        )
    out = _out_folder(args.out)
    progress = True if args.progress else (False if args.no_progress else None)
    result = montecarlo_run(scenario, n_runs=args.runs, seed=args.seed, progress=progress)
    report = result.consistency()
    counts = result.event_counts
    summary = {
        "scenario": str(scenario.source),
        "seed": result.seed,
        "n_runs": result.n_runs,
        "duration_s": float(result.t[-1]),
        "dt_s": result.dt,
        "robots": list(result.robots),
        **report,
        "event_counts_mean_per_run": {k: float(counts[:, i].mean()) for i, k in enumerate(EVENT_KINDS)},
        "runs_with_event": {k: int((counts[:, i] > 0).sum()) for i, k in enumerate(EVENT_KINDS)},
    }
    written = []
    try:
        write_text_atomic(out / "montecarlo.json", json.dumps(summary, indent=2) + "\n")
        written.append(out / "montecarlo.json")
        if not args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            from lfteach.plotting import plot_consistency

            fig = plot_consistency(result)
            try:
                with atomic_file(out / "nees_nis.png") as f:
                    fig.savefig(f, dpi=120, format="png")
            finally:
                plt.close(fig)
            written.append(out / "nees_nis.png")
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    print(
        f"lfteach montecarlo: {scenario.source}, seed {result.seed}, {result.n_runs} runs of "
        f"{float(result.t[-1]):g} s, {len(result.robots)} robots"
    )
    print(consistency_table(report))
    print("wrote " + ", ".join(str(p) for p in written))
    return 0


def _scenario(args) -> int:
    from lfteach.scenario import default_scenario_text

    text = default_scenario_text()
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        write_text_atomic(args.out, text)
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot write ({exc.strerror or exc})") from None
    print(f"wrote {args.out}")
    return 0


def _lab(args) -> int:
    import os
    import shlex

    from lfteach.coursefolder import COURSE_ENV, lab_environment, prepare_course

    folder = Path(args.dir)
    try:
        report = prepare_course(folder, update=args.update)
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(f"lab: --dir {folder}: {exc}") from None
    except OSError as exc:
        why = exc.strerror or exc
        raise UsageError(f"lab: --dir {folder}: cannot write the course there ({why})") from None
    for line in report.lines():
        print(f"lfteach lab: {line}")
    extra = [a for a in args.jupyter_args if a != "--"]
    cmd = [sys.executable, "-m", "jupyterlab", f"--notebook-dir={folder}", *extra]
    env = lab_environment(folder=folder)  # COURSE_ENV: the kernels record progress in the folder
    if args.dry_run:
        print(f"JUPYTER_CONFIG_PATH={shlex.quote(env['JUPYTER_CONFIG_PATH'])} "
              f"{COURSE_ENV}={shlex.quote(env[COURSE_ENV])} {shlex.join(cmd)}")
        return 0
    os.execve(sys.executable, cmd, env)  # pragma: no cover - replaces this process with JupyterLab
    return 0  # pragma: no cover


def _site(args) -> int:
    from lfteach.course import lesson
    from lfteach.site import SiteError, build_site

    try:
        for number in args.notebooks or ():
            lesson(number)  # before anything is written
    except ValueError as exc:
        raise UsageError(f"site: --notebooks: {exc}") from None
    out = _out_folder(args.out)
    try:
        index = build_site(
            out,
            notebooks=args.notebooks,
            source=args.source,
            progress=lambda line: print(f"lfteach site: wrote {line}", file=sys.stderr),
        )
    except (SiteError, ValueError) as exc:
        raise UsageError(f"site: {exc}") from None
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write ({exc.strerror or exc})") from None
    print(f"wrote {index} (open it in a browser)")
    return 0


def _print_text(text: str, stream=None) -> None:
    """Print ``text``; characters the terminal's encoding lacks (a σ in a mistake) become ``?``."""
    stream = stream or sys.stdout
    try:
        print(text, file=stream)
    except UnicodeEncodeError:
        encoding = getattr(stream, "encoding", None) or "ascii"
        print(text.encode(encoding, errors="replace").decode(encoding), file=stream)


def _course_folder_arg(args, command: str, *, required: bool) -> Path | None:
    """The --dir course folder, or the one the current folder is in, or ./lfteach-course; checked."""
    from lfteach.coursefolder import RECORD
    from lfteach.progress import MAX_LEVELS_UP, find_course_folder

    if args.dir is not None:
        folder = Path(args.dir)
        if not folder.is_dir():
            raise UsageError(f"{command}: --dir {folder}: no such folder")
        if not (folder / RECORD).is_file():
            raise UsageError(f"{command}: --dir {folder}: not a course folder (it has no {RECORD}; "
                             f"`lfteach lab --dir {folder}` makes one)")
        return folder
    folder = find_course_folder()
    if folder is None and (Path(DEFAULT_COURSE_FOLDER) / RECORD).is_file():
        folder = Path(DEFAULT_COURSE_FOLDER)
    if folder is None and required:
        raise UsageError(
            f"{command}: no course folder here (none of the current folder, the {MAX_LEVELS_UP} above it "
            f"and ./{DEFAULT_COURSE_FOLDER} holds {RECORD}); give --dir DIR, the folder `lfteach lab` made"
        )
    return folder


def _progress(args) -> int:
    from lfteach.progress import PROGRESS_FILE, progress_report, progress_table, reset_progress

    if args.yes and not args.reset:
        raise UsageError("progress: --yes goes with --reset (see lfteach progress --help)")
    folder = _course_folder_arg(args, "progress", required=True)
    path = folder / PROGRESS_FILE
    if args.reset:
        if not path.exists() and not path.is_symlink():
            print(f"lfteach progress: nothing to reset: no progress recorded in {folder}")
            return 0
        if not args.yes:
            try:
                answer = input(f"Forget your progress in {folder} (remove {path})? This cannot be undone. "
                               "[y/N] ")
            except EOFError:  # no one to answer (stdin is not a terminal): not confirmed
                print()
                answer = ""
            if answer.strip().lower() not in ("y", "yes"):
                print("lfteach progress: not reset (answer y to reset, or give --yes)", file=sys.stderr)
                return 1
        try:
            n = reset_progress(folder)
        except OSError as exc:
            raise UsageError(f"progress --reset: cannot remove {path} ({exc.strerror or exc})") from None
        print(f"lfteach progress: removed {path} ({n} checks recorded)")
        return 0
    try:
        report = progress_report(folder)
    except OSError as exc:
        raise UsageError(f"progress: cannot read {path} ({exc.strerror or exc})") from None
    for line in report["warnings"]:
        _print_text(f"lfteach: {line}", sys.stderr)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        _print_text(progress_table(report))
    return 0


def _info(args) -> int:
    from lfteach.progress import setup_report, setup_table

    folder = _course_folder_arg(args, "info", required=False)
    report = setup_report(folder.resolve() if folder is not None else None)
    if args.json:
        print(json.dumps(report, indent=1))
    else:
        _print_text(setup_table(report))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lfteach`` command; returns the exit code.

    Examples
    --------
    A bad seed is reported on stderr as one line
    (``lfteach run: argument --seed: --seed must be a non-negative integer, got '-1' ...``),
    and the exit code is 2:

    >>> main(["run", "--seed", "-1"])
    2
    """
    try:
        args = build_parser().parse_args(argv)
        from lfteach._coursecmd import run_course

        commands = {"run": _run, "montecarlo": _montecarlo, "scenario": _scenario, "lab": _lab, "site": _site,
                    "course": run_course, "progress": _progress, "info": _info}
        return commands[args.command](args)
    except (UsageError, ScenarioError) as exc:
        message = " ".join(str(exc).split())  # one line, whatever the message
        if not message.startswith("lfteach"):
            message = f"lfteach: {message}"
        print(message, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lfteach: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``lfteach progress --json | head``): stop quietly. As the Python docs
        # advise (the note on SIGPIPE in the signal module), point stdout at devnull, so that the
        # interpreter's final flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

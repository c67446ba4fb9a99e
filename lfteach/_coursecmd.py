"""``lfteach course export --nbgrader DIR``: the sub-command's parser and handler.

Standard library only, so that building the ``lfteach`` parser stays quick: the
handler imports :mod:`lfteach.grading` (and checks for nbgrader) when it runs.
"""

from __future__ import annotations

__all__ = ["add_course_parser", "run_course"]


def add_course_parser(sub) -> None:
    """Add ``course`` (with its ``export`` action) to the ``lfteach`` sub-parsers ``sub``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser(prog="lfteach")
    >>> add_course_parser(parser.add_subparsers(dest="command"))
    >>> args = parser.parse_args(["course", "export", "--nbgrader", "course/"])
    >>> args.command, args.course_command, args.nbgrader, args.force
    ('course', 'export', 'course/', False)
    """
    course = sub.add_parser(
        "course",
        help="the course for instructors: export it as an nbgrader course",
        description="The course for instructors. `lfteach course export --nbgrader DIR` writes DIR as an "
        "nbgrader course (see the README, 'Instructors: grading the course with nbgrader').",
    )
    actions = course.add_subparsers(dest="course_command", metavar="ACTION")
    actions.required = True
    export = actions.add_parser(
        "export",
        help="write the course as an nbgrader course folder",
        description="Write DIR/nbgrader_config.py and DIR/source/<assignment>/<assignment>.ipynb, one "
        "assignment per notebook with exercises (01-13), 1 point per exercise. Then, in DIR, "
        "`nbgrader generate_assignment 01-kinematics` gives the exercise version of the notebook "
        "(the same as notebooks/exercises/) and `nbgrader autograde 01-kinematics` grades the "
        "submissions. Needs nbgrader: pip install 'lfteach[instructor]'.",
    )
    export.add_argument("--nbgrader", metavar="DIR", required=True,
                        help="the nbgrader course folder to write (created if missing)")
    export.add_argument(
        "--force", action="store_true",
        help="write into DIR although it is not empty: rewrite nbgrader_config.py and the source "
        "notebooks, keep the rest (gradebook, release/, submitted/, autograded/, feedback/)",
    )  # fmt: skip
    export.add_argument("--source", metavar="DIR",
                        help="the solution notebooks (default: the installed course's solutions/)")


def run_course(args) -> int:
    """Run ``lfteach course ...``; bad input raises the CLI's one-line usage error (exit code 2)."""
    import importlib.util

    from lfteach.cli import UsageError

    if importlib.util.find_spec("nbgrader") is None:
        raise UsageError("course export: nbgrader is not installed (pip install 'lfteach[instructor]')")
    from lfteach.grading import export_nbgrader

    try:
        course = export_nbgrader(args.nbgrader, source=args.source, force=args.force)
    except ValueError as exc:
        raise UsageError(f"course export: {exc}") from None
    except OSError as exc:
        reason = exc.strerror or exc
        raise UsageError(f"course export: --nbgrader {args.nbgrader}: cannot write ({reason})") from None
    points = sum(a.points for a in course)
    print(
        f"lfteach course export: {len(course)} assignments ({course[0].name} ... {course[-1].name}), "
        f"{points:g} points, in {args.nbgrader}"
    )
    print(f"next: cd {args.nbgrader} && nbgrader generate_assignment {course[0].name}")
    return 0

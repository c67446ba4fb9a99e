"""The course map: which notebook teaches which idea, with which equations and modules.

One source of truth for the README's course map, ``lfteach lab`` and the test
that each notebook imports only library modules it or an earlier notebook has
taught (:data:`ALWAYS_ALLOWED` are the course's tools, usable from the start).

Examples
--------
>>> [lesson.slug for lesson in COURSE][:3]
['00-start-here', '01-kinematics', '02-dead-reckoning']
>>> lesson("06").modules
('lfteach.testing',)
>>> "lfteach.ekf" in taught_before("05")
True
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["ALWAYS_ALLOWED", "COURSE", "Lesson", "course_map_markdown", "lesson", "taught_before"]


class Lesson(NamedTuple):
    """One notebook of the course.

    Attributes
    ----------
    number : str
        Two digits, and a letter for a notebook inserted later (``"02b"``, between
        ``"02"`` and ``"03"``: the course is never renumbered); the notebook files
        start with it.
    slug : str
        File stem, e.g. ``"01-kinematics"`` (``notebooks/solutions/01-kinematics.ipynb``).
    title : str
        The notebook's title.
    idea : str
        The one idea it teaches.
    paper : str
        The paper's equations and sections it covers.
    modules : tuple of str
        The library modules it introduces (after it, later notebooks may import them).
    """

    number: str
    slug: str
    title: str
    idea: str
    paper: str
    modules: tuple[str, ...]


#: Modules every notebook may import: the course's tools, not lessons.
ALWAYS_ALLOWED = (
    "lfteach",
    "lfteach.angles",
    "lfteach.course",
    "lfteach.exercises",
    "lfteach.lessons",
    "lfteach.plotting",
    "lfteach.progress",
    "lfteach.widgets",
)

COURSE: tuple[Lesson, ...] = (
    Lesson(
        "00",
        "00-start-here",
        "Start here",
        "what the course covers, how notebooks, exercises and checks work",
        "the whole paper",
        (),
    ),
    Lesson(
        "01",
        "01-kinematics",
        "Kinematics of a differential drive",
        "wheel speeds to body velocities, and the Euler step of the motion model",
        "Eqs. (1)-(2)",
        ("lfteach.kinematics",),
    ),
    Lesson(
        "02",
        "02-dead-reckoning",
        "Dead reckoning",
        "integrating noisy encoders drifts, and the uncertainty grows",
        "Sec. II, Eqs. (1)-(2), (6)",
        ("lfteach.dead_reckoning",),
    ),
    Lesson(
        "02b",
        "02b-kalman-in-one-dimension",
        "The Kalman filter in one dimension",
        "two Gaussians multiplied: the gain that minimises the variance; what Q and R mean",
        "Eqs. (3)-(4), (9)-(13) in one dimension",
        (),
    ),
    Lesson(
        "03",
        "03-ekf-prediction",
        "EKF prediction",
        "pushing a mean and a covariance through the motion model",
        "Eqs. (3)-(4)",
        ("lfteach.ekf",),
    ),
    Lesson(
        "04",
        "04-gps-update",
        "The GPS update",
        "correcting the prediction with a fix; the Joseph form",
        "Eqs. (5), (7), (9)-(13)",
        ("lfteach.sensors", "lfteach.errata"),
    ),
    Lesson(
        "05",
        "05-wheel-encoders",
        "Wheel encoders, two ways",
        "encoders as the prediction's input or as a measurement (erratum 2)",
        "Eqs. (6), (8)",
        (),
    ),
    Lesson(
        "06",
        "06-camera",
        "The camera: range and bearing",
        "a nonlinear measurement of the robot ahead; the sign erratum of Eq. (18)",
        "Eqs. (14)-(21)",
        ("lfteach.testing",),
    ),
    Lesson(
        "07",
        "07-low-pass-filter",
        "Low-pass filter",
        "smoothing against lag; a heading filtered on the circle",
        "Eq. (22)",
        ("lfteach.lowpass",),
    ),
    Lesson(
        "08",
        "08-pid-distance-keeping",
        "PID distance keeping",
        "the sign of the error, feedforward and integral windup",
        "Eqs. (23)-(25)",
        ("lfteach.pid",),
    ),
    Lesson(
        "09",
        "09-pure-pursuit",
        "Pure pursuit",
        "steering along a path; the differential-drive curvature law",
        "Eq. (26)",
        ("lfteach.pure_pursuit", "lfteach.paths"),
    ),
    Lesson(
        "10",
        "10-gps-outages",
        "Sensors and GPS outages",
        "why independent outages never become persistent; bursty outages and recovery",
        "Eqs. (27)-(33), Sec. VII",
        ("lfteach.outages",),
    ),
    Lesson(
        "11",
        "11-follower-signal-shortage",
        "Follower signal shortage",
        "link timeout, dead reckoning and the stale-predecessor trap",
        "Sec. VIII",
        ("lfteach.outages",),
    ),
    Lesson(
        "11b",
        "11b-safety",
        "Followers never collide",
        "the paper's fallback runs into a stopped predecessor; the camera and a safety layer keep the gap",
        "Sec. VIII, Eqs. (23)-(25)",
        (),
    ),
    Lesson(
        "12",
        "12-full-simulation",
        "The full three-robot simulation",
        "everything together: scenario files, figures, animation, a playground",
        "Sec. VI-VIII",
        ("lfteach.scenario", "lfteach.sim", "lfteach.result", "lfteach.cli"),
    ),
    Lesson(
        "12b",
        "12b-the-chain",
        "The chain: string stability",
        "how a change of the leader's speed travels down 1-10 followers; feeding forward the command",
        "Eqs. (23)-(25), Sec. VIII",
        (),
    ),
    Lesson(
        "13",
        "13-is-the-filter-honest",
        "Is the filter honest?",
        "NEES and NIS: checking the uncertainty a filter reports, over many runs, with a chi-square test",
        "Eqs. (9)-(21)",
        ("lfteach.consistency",),
    ),
    Lesson(
        "13b",
        "13b-correlated-errors",
        "Correlated errors down the chain",
        "the full system on trial: a follower's error shares its predecessor's; the consider update",
        "Eqs. (14)-(21), Sec. VI-VIII, erratum 6",
        ("lfteach.montecarlo", "lfteach.crosscov"),
    ),
)


def lesson(number: str) -> Lesson:
    """The lesson with this two-digit number (``"06"``) or slug."""
    for les in COURSE:
        if number in (les.number, les.slug):
            return les
    raise ValueError(f"lesson must be one of {', '.join(les.number for les in COURSE)}, got {number!r}")


def taught_before(number: str) -> set[str]:
    """Library modules a notebook may import: :data:`ALWAYS_ALLOWED`, its own and every earlier one's."""
    target = lesson(number)
    allowed = set(ALWAYS_ALLOWED)
    for les in COURSE:
        allowed.update(les.modules)
        if les is target:
            break
    return allowed


def course_map_markdown() -> str:
    """The course map as a Markdown table (the README's, kept in sync by a test).

    >>> print(course_map_markdown().splitlines()[0])
    | notebook | idea | paper | introduces |
    """
    rows = ["| notebook | idea | paper | introduces |", "|---|---|---|---|"]
    for les in COURSE:
        link = f"[{les.number} {les.title}](notebooks/solutions/{les.slug}.ipynb)"
        modules = ", ".join(f"`{m}`" for m in les.modules) or "—"
        rows.append(f"| {link} | {les.idea} | {les.paper} | {modules} |")
    return "\n".join(rows)

"""Sensor models with their Jacobians beside them, and noisy readers.

Three sensors feed the robots' filters (paper §III.B and §VII):

* **GPS** measures the position, Eqs. (5) and (7): ``h(x) = [x, y]``.
* **Wheel encoders** measure the two wheel speeds, Eq. (6). With the state
  ``[x, y, theta]`` the wheel speeds are *not* a function of the state, so the
  printed Jacobian of Eq. (8) cannot be right (erratum 2). Two consistent designs
  exist and both are here:

  (a) the encoders are the **input** of the prediction: convert them to
      ``[v, omega]`` (:func:`encoder_to_body`) and let their noise enter the
      prediction as ``V M V^T`` (:func:`encoder_input_jacobian`,
      :func:`encoder_process_noise`);
  (b) the state is augmented to ``[x, y, theta, v, omega]`` and the encoders are
      a **measurement** of it (:func:`encoder_model`, :func:`encoder_jacobian`).

* **Camera** measures range and bearing to the robot ahead, Eq. (14):
  ``h(x) = [d, alpha]`` with ``alpha = wrap(atan2(dy, dx) - theta)``. Its
  Jacobian, Eqs. (15)-(20), has a sign error in the printed ``d alpha / d x``
  (Eq. 18, erratum 1); :func:`camera_jacobian` is the corrected one.

Readers (``read_*``) sample a *true* state with an explicit
``numpy.random.Generator``; estimators only ever see what they return. A reader
returns NaN where there is no measurement (an outage, a robot out of view), so
a batch of robots is one array. Each reader draws its noise whether or not the
measurement is available, so switching an outage on or off does not shift the
random stream of everything after it.

Every model broadcasts over leading batch axes, and every Jacobian accepts a
state longer than the pose (the augmented state of design b), returning zero
columns for the extra entries.
"""

from __future__ import annotations

import numpy as np

from lfteach._validate import bool_or_array, check_nonnegative, check_positive, check_rng, check_vector
from lfteach.angles import angle_diff, wrap_angle
from lfteach.kinematics import unicycle_jacobian_u, wheel_jacobian, wheel_to_body

__all__ = [
    "ABSURD_POSITION_M",
    "camera_effective_noise",
    "camera_jacobian",
    "camera_jacobian_leader",
    "camera_model",
    "camera_reading_valid",
    "camera_residual",
    "encoder_input_jacobian",
    "encoder_jacobian",
    "encoder_model",
    "encoder_process_noise",
    "encoder_reading_valid",
    "encoder_to_body",
    "gps_fix_to_fuse",
    "gps_fix_valid",
    "gps_jacobian",
    "gps_model",
    "noise_covariance",
    "read_camera",
    "read_encoders",
    "read_gps",
]

#: A GPS coordinate farther than this from the origin (m) is absurd, not noisy.
ABSURD_POSITION_M = 1e6


def noise_covariance(*stds) -> np.ndarray:
    """Diagonal noise covariance from standard deviations.

    Parameters
    ----------
    *stds : float
        One standard deviation per measurement component (its unit), each >= 0.

    Returns
    -------
    ndarray, shape (m, m)
        ``diag(std_1**2, ..., std_m**2)``.

    Examples
    --------
    >>> noise_covariance(0.5, 0.5)
    array([[0.25, 0.  ],
           [0.  , 0.25]])
    """
    if not stds:
        raise ValueError("stds must name at least one standard deviation")
    vals = [check_nonnegative(f"stds[{i}]", s) for i, s in enumerate(stds)]
    return np.diag(np.square(vals))


# ---------------------------------------------------------------------- noise


def _draws(name: str, rng, noise, shape: tuple) -> np.ndarray:
    """The standard normal draws of a reader: from ``rng``, or the ``noise`` supplied instead.

    ``noise`` lets a batch (:mod:`lfteach.montecarlo`) draw every run's noise from
    that run's own generator up front and pass it in: the reading is the same as
    with a generator that would have drawn exactly these numbers.
    """
    if noise is None:
        return check_rng(rng).standard_normal(shape)
    if rng is not None:
        raise ValueError(f"{name}: give either rng or noise, not both")
    n = np.asarray(noise, dtype=float)
    if n.shape != shape:
        raise ValueError(f"noise must have the shape of the reading {shape}, got {n.shape}")
    if not np.isfinite(n).all():
        raise ValueError("noise must be finite (standard normal draws)")
    return n


# --------------------------------------------------------------------------- GPS


def gps_model(x) -> np.ndarray:
    """GPS measurement function ``h(x) = [x, y]``.

    Implements Eq. (5) (its noise-free part).

    Parameters
    ----------
    x : array_like, shape (..., n)
        State with the position first: ``[x, y, theta, ...]`` (m, m, rad, ...).

    Returns
    -------
    ndarray, shape (..., 2)
        Predicted fix in metres.

    Examples
    --------
    >>> gps_model([3.0, 4.0, 0.5])
    array([3., 4.])
    """
    return np.array(np.asarray(x, dtype=float)[..., :2])


def gps_jacobian(x) -> np.ndarray:
    """Jacobian of :func:`gps_model`: ``H = [[1, 0, 0], [0, 1, 0]]``.

    Implements Eq. (7) (correct as printed).

    Parameters
    ----------
    x : array_like, shape (..., n)
        State (n >= 2); only its shape is used.

    Returns
    -------
    ndarray, shape (..., 2, n)

    Examples
    --------
    >>> gps_jacobian([0.0, 0.0, 0.0])
    array([[1., 0., 0.],
           [0., 1., 0.]])
    """
    x = np.asarray(x, dtype=float)
    H = np.zeros(x.shape[:-1] + (2, x.shape[-1]))
    H[..., 0, 0] = H[..., 1, 1] = 1.0
    return H


def read_gps(
    xy_true,
    rng: np.random.Generator | None = None,
    *,
    noise_std: float = 0.5,
    map_size: float | None = None,
    available=True,
    noise=None,
) -> np.ndarray:
    """A noisy GPS fix of the true position, or NaN during an outage.

    Implements Eqs. (31)-(33): NaN during an outage, ``xy + 0.5 randn`` otherwise,
    clamped to the map.

    Clamping to ``[0, map_size]`` (Eq. 33) keeps a fix on the map, but it biases
    the fixes of a robot near an edge inward: the clipped noise no longer has zero
    mean. Pass ``map_size=None`` to switch it off.

    Parameters
    ----------
    xy_true : array_like, shape (..., 2) or (..., n)
        True position in metres (only the first two entries are used).
    rng : numpy.random.Generator
        Source of the noise (one ``standard_normal`` draw of shape (..., 2),
        made whether or not the fix is available). None when ``noise`` is given.
    noise_std : float, optional
        Standard deviation of the noise on each axis, m (paper: 0.5).
    map_size : float, optional
        Side of the square map in metres; fixes are clamped to it when given.
    available : bool or array_like of bool, shape (...), optional
        False where there is no fix (an outage).
    noise : array_like, shape (..., 2), optional
        Standard normal draws to use instead of drawing from ``rng`` (a batch
        that pre-draws each run's noise); the same draws give the same fix.

    Returns
    -------
    ndarray, shape (..., 2)
        The fix in metres; NaN where not available.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> read_gps([10.0, 20.0], rng, noise_std=0.0)
    array([10., 20.])
    >>> read_gps([10.0, 20.0], rng, available=False)
    array([nan, nan])
    >>> read_gps([[10.0, 20.0]], noise=[[1.0, -2.0]], noise_std=0.5)   # draws given
    array([[10.5, 19. ]])
    """
    sigma = check_nonnegative("noise_std", noise_std)
    xy = np.asarray(xy_true, dtype=float)[..., :2]
    z = xy + sigma * _draws("read_gps", rng, noise, xy.shape)
    if map_size is not None:
        z = np.clip(z, 0.0, check_positive("map_size", map_size))
    avail = np.asarray(available, dtype=bool)
    return np.where(avail[..., None], z, np.nan)


def gps_fix_valid(z, map_size: float | None = None, margin: float = 10.0):
    """Whether a GPS fix may be fused: finite, not absurd, and near the map.

    Implements the GPS validity check of §VII.3.

    A fix with a NaN or infinite component, a coordinate beyond
    :data:`ABSURD_POSITION_M`, or (when ``map_size`` is given) a coordinate more
    than ``margin`` metres outside the map is invalid and must never be fused.
    A fix that is merely unlikely (a 20 m jump) is valid here; the EKF's
    Mahalanobis gate is what rejects it.

    Parameters
    ----------
    z : array_like, shape (..., 2)
        Fix in metres.
    map_size : float, optional
        Side of the square map, m.
    margin : float, optional
        How far outside the map a fix may lie, m (>= 0).

    Returns
    -------
    bool or ndarray of bool, shape (...)

    Examples
    --------
    >>> gps_fix_valid([1.0, 2.0]), gps_fix_valid([np.nan, 2.0]), gps_fix_valid([1e7, 0.0])
    (True, False, False)
    """
    z = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z).all(axis=-1) & (np.abs(z) < ABSURD_POSITION_M).all(axis=-1)
        if map_size is not None:
            size = check_positive("map_size", map_size)
            m = check_nonnegative("margin", margin)
            ok &= ((z >= -m) & (z <= size + m)).all(axis=-1)
    return bool_or_array(ok)


def gps_fix_to_fuse(z, xy_estimate, map_size: float | None = None) -> np.ndarray:
    """The part of a valid fix that tells the filter something: a clamped coordinate past the edge removed.

    Implements Eq. (33) as part of the measurement model: ``h(x) = clamp(x, 0, map_size)``.

    The clamp of Eq. (33) puts every fix of a robot outside the map on the map's
    edge. A coordinate *on* an edge says only "here or past it". Linearised
    where the filter puts the robot, the clamp has slope 1 on the map and 0 past
    its edge: if the estimate too lies at or past that edge, the coordinate
    carries no information and is left out (NaN: the EKF fuses the other one,
    a 1-D update). Fusing it as a plain Eq. (32) reading instead would pull a
    robot that stands 5 m off the map to the edge, 5 m from where its camera
    and encoders put it, and the two would fight. A coordinate on an edge while
    the estimate is inside the map is kept: there the clamp's slope is 1.

    Parameters
    ----------
    z : array_like, shape (..., 2)
        A fix in metres (valid: see :func:`gps_fix_valid`).
    xy_estimate : array_like, shape (..., 2) or (..., n)
        Where the filter puts the robot (only the first two entries are used), m.
    map_size : float, optional
        Side of the square map, m; None (no clamp) leaves every fix whole.

    Returns
    -------
    ndarray, shape (..., 2)
        ``z`` with NaN for each coordinate that says nothing.

    Examples
    --------
    >>> gps_fix_to_fuse([0.0, 7.5], [-5.0, 7.0], map_size=40.0)   # 5 m off the map: x says nothing
    array([nan, 7.5])
    >>> gps_fix_to_fuse([0.0, 7.5], [0.4, 7.0], map_size=40.0)    # on the map: the clamp's slope is 1
    array([0. , 7.5])
    """
    z = np.asarray(z, dtype=float)
    xy = np.asarray(xy_estimate, dtype=float)[..., :2]
    if map_size is None:
        return z.copy()
    size = check_positive("map_size", map_size)
    silent = ((z <= 0.0) & (xy <= 0.0)) | ((z >= size) & (xy >= size))
    return np.where(silent, np.nan, z)


# ---------------------------------------------------------------------- encoders


def encoder_to_body(z_enc, wheel_radius: float, wheel_base: float) -> np.ndarray:
    """Measured wheel speeds to the input ``u = [v, omega]`` (erratum 2, design a).

    Implements the odometry input of the Eq. (8) correction: Eq. (6) readings drive Eq. (2).

    Parameters
    ----------
    z_enc : array_like, shape (..., 2)
        Measured ``[omega_l, omega_r]`` in rad/s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[v, omega]`` in m/s and rad/s.

    Examples
    --------
    >>> encoder_to_body([10.0, 10.0], 0.05, 0.3)
    array([0.5, 0. ])
    """
    z = np.asarray(z_enc, dtype=float)
    v, w = wheel_to_body(z[..., 0], z[..., 1], wheel_radius, wheel_base)
    return np.stack(np.broadcast_arrays(v, w), axis=-1)


def encoder_input_jacobian(x, dt: float, wheel_radius: float, wheel_base: float) -> np.ndarray:
    """``V = df/d[omega_l, omega_r]``: how wheel-speed noise moves the pose.

    Implements the input Jacobian of the Eq. (8) correction (erratum 2, design a).

        V = [[ r/2 cos(theta) dt,  r/2 cos(theta) dt],
             [ r/2 sin(theta) dt,  r/2 sin(theta) dt],
             [ -r/b dt,            r/b dt           ]]

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose (m, m, rad).
    dt : float
        Step length, s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.

    Returns
    -------
    ndarray, shape (..., 3, 2)

    Examples
    --------
    >>> encoder_input_jacobian([0.0, 0.0, 0.0], 0.1, 0.05, 0.25)
    array([[ 0.0025,  0.0025],
           [ 0.    ,  0.    ],
           [-0.02  ,  0.02  ]])
    """
    x = np.asarray(x, dtype=float)
    G = unicycle_jacobian_u(x[..., :3], np.zeros(x.shape[:-1] + (2,)), dt)
    return G @ wheel_jacobian(wheel_radius, wheel_base)


def encoder_process_noise(
    x, dt: float, wheel_radius: float, wheel_base: float, encoder_noise_std: float
) -> np.ndarray:
    """Process noise ``V M V^T`` from noisy wheel encoders (erratum 2, design a).

    Implements the ``V M V^T`` term that replaces the Eq. (8) update in Eq. (4).

    With the encoders as the prediction's input, their noise
    ``M = diag(sigma_l**2, sigma_r**2)`` enters the covariance prediction:
    ``P = F P F^T + V M V^T + Q0``.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        Pose at which to linearise.
    dt : float
        Step length, s.
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.
    encoder_noise_std : float
        Standard deviation of each wheel-speed reading, rad/s (paper: 0.05).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Symmetric positive semi-definite (rank 2).

    Examples
    --------
    >>> Q = encoder_process_noise([0.0, 0.0, 0.0], 0.1, 0.05, 0.3, 0.05)
    >>> bool(np.allclose(Q, Q.T)), int(np.linalg.matrix_rank(Q))
    (True, 2)
    """
    sigma = check_nonnegative("encoder_noise_std", encoder_noise_std)
    V = encoder_input_jacobian(x, dt, wheel_radius, wheel_base)
    return sigma**2 * (V @ V.mT)


def encoder_model(x, wheel_radius: float, wheel_base: float) -> np.ndarray:
    """Wheel speeds predicted from the augmented state (erratum 2, design b).

    Implements Eq. (6) as a function of the state ``[x, y, theta, v, omega]``.

        h_enc(x) = [(v - omega b/2) / r,  (v + omega b/2) / r]

    Parameters
    ----------
    x : array_like, shape (..., 5)
        ``[x, y, theta, v, omega]`` (m, m, rad, m/s, rad/s).
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[omega_l, omega_r]`` in rad/s.

    Examples
    --------
    >>> encoder_model([0.0, 0.0, 0.0, 0.5, 0.0], 0.05, 0.3)
    array([10., 10.])
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != 5:
        raise ValueError(f"x must be the augmented state [x, y, theta, v, omega], got shape {x.shape}")
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    v, w = x[..., 3], x[..., 4]
    return np.stack([(v - w * b / 2.0) / r, (v + w * b / 2.0) / r], axis=-1)


def encoder_jacobian(x, wheel_radius: float, wheel_base: float) -> np.ndarray:
    """Jacobian ``H_enc`` of :func:`encoder_model` (erratum 2, design b).

    Implements Eq. (8), corrected (erratum 2): the wheel speeds depend on v and omega, not theta.

        H_enc = [[0, 0, 0, 1/r, -b/(2r)],
                 [0, 0, 0, 1/r,  b/(2r)]]

    Parameters
    ----------
    x : array_like, shape (..., 5)
        Augmented state; only its shape is used (the model is linear).
    wheel_radius, wheel_base : float
        ``r`` and ``b`` in metres.

    Returns
    -------
    ndarray, shape (..., 2, 5)

    Examples
    --------
    >>> encoder_jacobian(np.zeros(5), 0.05, 0.3)
    array([[ 0.,  0.,  0., 20., -3.],
           [ 0.,  0.,  0., 20.,  3.]])
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != 5:
        raise ValueError(f"x must be the augmented state [x, y, theta, v, omega], got shape {x.shape}")
    r = check_positive("wheel_radius", wheel_radius)
    b = check_positive("wheel_base", wheel_base)
    H = np.zeros(x.shape[:-1] + (2, 5))
    H[..., :, 3] = 1.0 / r
    H[..., 0, 4] = -b / (2.0 * r)
    H[..., 1, 4] = b / (2.0 * r)
    return H


def read_encoders(
    wheel_speeds_true,
    rng: np.random.Generator | None = None,
    *,
    noise_std: float = 0.05,
    max_wheel_speed: float | None = None,
    noise=None,
) -> np.ndarray:
    """Noisy wheel-encoder readings, clamped to what the hardware can report.

    Implements Eqs. (27)-(29): true wheel speed plus ``0.05 randn``, then clamped.

    Parameters
    ----------
    wheel_speeds_true : array_like, shape (..., 2)
        True ``[omega_l, omega_r]`` in rad/s (the paper's ``v / r`` for a robot
        driving straight; :func:`lfteach.kinematics.body_to_wheel` in general).
    rng : numpy.random.Generator
        Source of the noise (one ``standard_normal`` draw of shape (..., 2)).
        None when ``noise`` is given.
    noise_std : float, optional
        Standard deviation of each reading, rad/s (paper: 0.05).
    max_wheel_speed : float, optional
        Readings are clamped to ``[-max, max]`` rad/s (Eq. 29) when given.
    noise : array_like, shape (..., 2), optional
        Standard normal draws to use instead of drawing from ``rng``.

    Returns
    -------
    ndarray, shape (..., 2)
        Readings in rad/s.

    Examples
    --------
    >>> read_encoders([5.0, 40.0], np.random.default_rng(0), noise_std=0.0, max_wheel_speed=30.0)
    array([ 5., 30.])
    """
    sigma = check_nonnegative("noise_std", noise_std)
    w = np.asarray(wheel_speeds_true, dtype=float)
    if w.shape[-1:] != (2,):
        raise ValueError(f"wheel_speeds_true must have shape (..., 2), got {w.shape}")
    z = w + sigma * _draws("read_encoders", rng, noise, w.shape)
    if max_wheel_speed is not None:
        wmax = check_positive("max_wheel_speed", max_wheel_speed)
        z = np.clip(z, -wmax, wmax)
    return z


def encoder_reading_valid(z, max_wheel_speed: float):
    """Whether an encoder reading is usable: every wheel finite and within the limit.

    Implements §VII.3 of the paper: a reading is invalid if any wheel speed is
    NaN or its magnitude exceeds ``maxWheelSpeed``.

    A speed exactly at the limit is valid, so a reading clamped to
    ``[-max, max]`` (Eq. 29) passes; the check catches corrupted or unclamped
    readings (reliability case 11).

    Parameters
    ----------
    z : array_like, shape (..., n_wheels)
        Wheel angular speeds in rad/s, e.g. ``[omega_l, omega_r]``.
    max_wheel_speed : float
        Largest plausible wheel speed in rad/s, > 0.

    Returns
    -------
    bool or ndarray of bool, shape (...)
        True where the whole reading is valid; a Python ``bool`` for a single
        reading.

    Examples
    --------
    >>> encoder_reading_valid([10.0, -20.0], max_wheel_speed=20.0)
    True
    >>> encoder_reading_valid([[10.0, np.nan], [25.0, 0.0], [-np.inf, 0.0]], 20.0)
    array([False, False, False])
    """
    m = check_positive("max_wheel_speed", max_wheel_speed)
    zz = check_vector("z", z, finite=False)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(zz) & (np.abs(zz) <= m)
    return bool_or_array(ok.all(axis=-1))


# ------------------------------------------------------------------------ camera


def _relative(x, leader_xy):
    x = np.asarray(x, dtype=float)
    lxy = np.asarray(leader_xy, dtype=float)
    return x, lxy[..., 0] - x[..., 0], lxy[..., 1] - x[..., 1]


def camera_model(x, leader_xy) -> np.ndarray:
    """Range and bearing from a follower to the robot it follows.

    Implements Eq. (14) (its noise-free part), with the bearing wrapped (erratum 4).

        d     = sqrt(dx**2 + dy**2),        dx = x_l - x,  dy = y_l - y
        alpha = wrap(atan2(dy, dx) - theta)   (in the follower's frame)

    Parameters
    ----------
    x : array_like, shape (..., n)
        Follower state ``[x, y, theta, ...]`` (m, m, rad).
    leader_xy : array_like, shape (..., 2)
        Position of the robot ahead, m.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[d, alpha]`` in m and rad; alpha in ``[-pi, pi)``.

    Examples
    --------
    >>> camera_model([0.0, 0.0, 0.0], [3.0, 4.0]).round(4)
    array([5.    , 0.9273])
    """
    x, dx, dy = _relative(x, leader_xy)
    d = np.hypot(dx, dy)
    alpha = wrap_angle(np.arctan2(dy, dx) - x[..., 2])
    return np.stack(np.broadcast_arrays(d, alpha), axis=-1)


def camera_jacobian(x, leader_xy) -> np.ndarray:
    """Jacobian of :func:`camera_model` with respect to the follower's state.

    Implements Eqs. (15)-(20), corrected: the printed Eq. (18) has the wrong sign (erratum 1).

        H = [[ -dx/d,  -dy/d,   0 ],
             [  dy/q,  -dx/q,  -1 ]]        q = d**2

    so ``d alpha / d x = (y_l - y) / q``. The sign error of the paper is invisible
    when the leader is straight ahead along +x (``dy = 0``): test with ``dy != 0``.
    The entries hold ``1/d`` and ``1/q``: callers skip the update when ``d`` is
    below a minimum (see :func:`camera_reading_valid`).

    Parameters
    ----------
    x : array_like, shape (..., n)
        Follower state (n >= 3); extra entries get zero columns.
    leader_xy : array_like, shape (..., 2)
        Position of the robot ahead, m.

    Returns
    -------
    ndarray, shape (..., 2, n)

    Examples
    --------
    >>> camera_jacobian([0.0, 0.0, 0.0], [3.0, 4.0])
    array([[-0.6 , -0.8 ,  0.  ],
           [ 0.16, -0.12, -1.  ]])
    """
    x, dx, dy = _relative(x, leader_xy)
    q = dx * dx + dy * dy
    d = np.sqrt(q)
    H = np.zeros(np.broadcast_shapes(x.shape[:-1], dx.shape) + (2, x.shape[-1]))
    H[..., 0, 0] = -dx / d
    H[..., 0, 1] = -dy / d
    H[..., 1, 0] = dy / q
    H[..., 1, 1] = -dx / q
    H[..., 1, 2] = -1.0
    return H


def camera_jacobian_leader(x, leader_xy) -> np.ndarray:
    """Jacobian of :func:`camera_model` with respect to the leader's position.

    Implements the predecessor-uncertainty term of erratum 6 for Eq. (14).

    ``d h / d(x_l, y_l) = -H[:, :2]``: moving the leader is the same as moving the
    follower the other way. Used to fold the leader's position covariance into the
    camera noise (:func:`camera_effective_noise`).

    Parameters
    ----------
    x : array_like, shape (..., n)
        Follower state.
    leader_xy : array_like, shape (..., 2)
        Position of the robot ahead, m.

    Returns
    -------
    ndarray, shape (..., 2, 2)

    Examples
    --------
    >>> camera_jacobian_leader([0.0, 0.0, 0.0], [3.0, 4.0])
    array([[ 0.6 ,  0.8 ],
           [-0.16,  0.12]])
    """
    x = np.asarray(x, dtype=float)
    return -camera_jacobian(x[..., :3], leader_xy)[..., :, :2]


def camera_effective_noise(x, leader_xy, R_cam, P_leader_xy) -> np.ndarray:
    """Camera noise with the leader's position uncertainty folded in.

    Implements erratum 6: ``R_eff = R_cam + J_l P_l J_l^T`` for the update of Eq. (14).

    The follower does not know where its leader is; it knows the leader's own
    *estimate*, with covariance ``P_l``. Fusing that position as if it were
    exact makes the follower overconfident; adding ``J_l P_l J_l^T`` to the
    camera noise accounts for it (to first order).

    Parameters
    ----------
    x : array_like, shape (..., n)
        Follower state.
    leader_xy : array_like, shape (..., 2)
        The leader's estimated position, m.
    R_cam : array_like, shape (2, 2)
        Camera noise covariance (m^2, rad^2).
    P_leader_xy : array_like, shape (..., 2, 2)
        Covariance of the leader's position estimate, m^2.

    Returns
    -------
    ndarray, shape (..., 2, 2)

    Examples
    --------
    >>> R = camera_effective_noise([0.0, 0.0, 0.0], [4.0, 0.0], np.eye(2) * 0.01, np.eye(2))
    >>> R.round(4)
    array([[1.01  , 0.    ],
           [0.    , 0.0725]])
    """
    J = camera_jacobian_leader(x, leader_xy)
    P_l = np.asarray(P_leader_xy, dtype=float)
    return np.asarray(R_cam, dtype=float) + J @ P_l @ J.mT


def camera_residual(z, z_pred) -> np.ndarray:
    """Camera innovation ``z - h(x)`` with the bearing wrapped.

    Implements Eq. (21), corrected: the bearing difference is wrapped (erratum 4).

    Parameters
    ----------
    z, z_pred : array_like, shape (..., 2)
        Measured and predicted ``[d, alpha]``.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[d - d_pred, wrap(alpha - alpha_pred)]``.

    Examples
    --------
    >>> camera_residual([2.0, -np.pi + 0.01], [2.0, np.pi - 0.01]).round(6)
    array([0.  , 0.02])
    """
    z = np.asarray(z, dtype=float)
    zp = np.asarray(z_pred, dtype=float)
    return np.stack(np.broadcast_arrays(z[..., 0] - zp[..., 0], angle_diff(z[..., 1], zp[..., 1])), axis=-1)


def camera_reading_valid(
    z, *, min_range: float = 0.2, max_range: float = np.inf, field_of_view: float = 2 * np.pi
):
    """Whether a camera reading may be fused.

    Implements the camera validity check (§VII.3 applied to Eq. 14).

    Invalid: a NaN/inf component, a range at or below ``min_range`` (the
    Jacobian holds ``1/d`` and ``1/d**2``), beyond ``max_range``, or a bearing
    outside the field of view (``|alpha| > field_of_view / 2``).

    Parameters
    ----------
    z : array_like, shape (..., 2)
        ``[d, alpha]`` in m and rad.
    min_range, max_range : float, optional
        Usable range interval, m.
    field_of_view : float, optional
        Full opening angle, rad; ``2 pi`` (the default) sees all around.

    Returns
    -------
    bool or ndarray of bool, shape (...)

    Examples
    --------
    >>> camera_reading_valid([3.0, 0.1]), camera_reading_valid([0.1, 0.1])
    (True, False)
    >>> camera_reading_valid([3.0, 1.0], field_of_view=np.radians(90))
    False
    """
    dmin = check_nonnegative("min_range", min_range)
    fov = check_positive("field_of_view", field_of_view)
    z = np.asarray(z, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z).all(axis=-1)
        ok &= (z[..., 0] > dmin) & (z[..., 0] <= max_range)
        ok &= np.abs(z[..., 1]) <= fov / 2.0
    return bool_or_array(ok)


def read_camera(
    x_true,
    leader_xy_true,
    rng: np.random.Generator | None = None,
    *,
    range_std: float = 0.05,
    bearing_std: float = np.radians(1.0),
    available=True,
    noise=None,
) -> np.ndarray:
    """A noisy range-and-bearing reading of the robot ahead, or NaN.

    Implements Eq. (14) with its noise ``v_Cam``.

    Both arguments are *true* states: the camera sees where the leader really is.
    Whether the reading is usable (range, field of view) is decided by
    :func:`camera_reading_valid`, not here.

    Parameters
    ----------
    x_true : array_like, shape (..., 3)
        True follower pose (m, m, rad).
    leader_xy_true : array_like, shape (..., 2)
        True position of the robot ahead, m.
    rng : numpy.random.Generator
        Source of the noise (one ``standard_normal`` draw of shape (..., 2),
        made whether or not the reading is available). None when ``noise`` is given.
    range_std : float, optional
        Range noise, m.
    bearing_std : float, optional
        Bearing noise, rad (default 1 degree).
    available : bool or array_like of bool, shape (...), optional
        False where the camera gives nothing (a camera fault).
    noise : array_like, shape (..., 2), optional
        Standard normal draws ``[range, bearing]`` to use instead of drawing from ``rng``.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[d, alpha]`` in m and rad, alpha wrapped; NaN where not available.

    Examples
    --------
    >>> read_camera([0.0, 0.0, 0.0], [3.0, 4.0], np.random.default_rng(0), range_std=0.0,
    ...             bearing_std=0.0).round(4)
    array([5.    , 0.9273])
    """
    sr = check_nonnegative("range_std", range_std)
    sb = check_nonnegative("bearing_std", bearing_std)
    z_true = camera_model(x_true, leader_xy_true)
    n = _draws("read_camera", rng, noise, z_true.shape) * np.array([sr, sb])
    z = np.empty_like(z_true)
    z[..., 0] = np.abs(z_true[..., 0] + n[..., 0])
    z[..., 1] = wrap_angle(z_true[..., 1] + n[..., 1])
    avail = np.asarray(available, dtype=bool)
    return np.where(avail[..., None], z, np.nan)

"""Figures: the plotted data are the run's arrays, and the shaded spans are its outages and link losses."""

import dataclasses
from pathlib import Path

import matplotlib

matplotlib.use("Agg")    # headless, before pyplot is imported

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

from lfteach import plotting
from lfteach.result import GPS_OUTAGE, GPS_PERSISTENT, LINK_DEAD_RECKONING, SimResult

pytest_plugins = ["synthetic"]

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def run(make_fields):
    """The synthetic run with a leader GPS outage (2-6 s persistent from 4 s, and one step at 10 s),
    follower_1 losing its link 7-12.5 s (scripted 7-12 s, dead reckoning 12-12.5 s), noisy estimates,
    and a 50 m map."""
    fields = make_fields()
    rng = np.random.default_rng(11)
    fields["estimate"] = fields["estimate"] + rng.normal(0.0, 0.05, fields["estimate"].shape)
    fields["filtered"] = fields["filtered"] + rng.normal(0.0, 0.01, fields["filtered"].shape)
    fields["gps_mode"][20:40, 0] = GPS_OUTAGE
    fields["gps_mode"][40:60, 0] = GPS_PERSISTENT
    fields["gps_mode"][100, 0] = GPS_OUTAGE
    fields["link_mode"][120:125, 1] = LINK_DEAD_RECKONING
    fields["scenario"] = {
        "simulation": {"map_size": 50.0},
        "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 7.0, "end": 12.0}],
    }
    return SimResult(**fields)


def artists(ax, gid):
    return [a for a in ax.get_children() if a.get_gid() == gid]


def line(ax, gid):
    (found,) = [a for a in ax.get_lines() if a.get_gid() == gid]
    return found


def span_extents(ax, gid):
    """(x_start, x_end) in data coordinates of every patch with this gid, sorted."""
    out = []
    for p in ax.patches:
        if p.get_gid() == gid:
            xs = p.get_patch_transform().transform(p.get_path().vertices)[:, 0]
            out.append((xs.min(), xs.max()))
    return sorted(out)


# ---------------------------------------------------------------------- trajectories


def test_trajectory_panels_hold_each_robots_truth_estimate_and_filtered_arrays(run):
    fig = plotting.plot_trajectories(run)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == run.n_robots                       # one panel per robot
    for i, (name, ax) in enumerate(zip(run.robots, fig.axes, strict=True)):
        for kind, arr, style, colour in (("truth", run.truth, "-", plotting.robot_color(i)),
                                         ("estimate", run.estimate, "--", plotting.robot_color(i)),
                                         ("filtered", run.filtered, ":", "k")):
            ln = line(ax, f"{name}:{kind}")
            np.testing.assert_array_equal(ln.get_xdata(), arr[:, i, 0])
            np.testing.assert_array_equal(ln.get_ydata(), arr[:, i, 1])
            assert ln.get_linestyle() == style and ln.get_color() == colour
        # the estimates are drawn on top of a wide pale truth, so they do not vanish under it
        truth, est = line(ax, f"{name}:truth"), line(ax, f"{name}:estimate")
        assert truth.get_linewidth() > 2 * est.get_linewidth() and truth.get_alpha() < 0.5
        assert est.get_zorder() > truth.get_zorder()
        start = line(ax, f"{name}:start")
        assert (start.get_xdata()[0], start.get_ydata()[0]) == (run.truth[0, i, 0], run.truth[0, i, 1])
        assert name in ax.get_title(loc="left")
        others = [r for r in run.robots if r != name]
        assert not any(artists(ax, f"{r}:truth") for r in others)     # each panel shows its robot only
        path = line(ax, "path")
        np.testing.assert_array_equal(np.c_[path.get_xdata(), path.get_ydata()], run.path)


def test_trajectory_overlays_cover_exactly_the_outage_and_link_loss_samples(run):
    lead, first, second = plotting.plot_trajectories(run).axes
    gps = sorted(artists(lead, "leader:gps_outage"), key=lambda a: a.get_xdata()[0])
    # runs 20..59 and 100, each drawn up to the next sample
    np.testing.assert_array_equal(gps[0].get_xdata(), run.truth[20:61, 0, 0])
    np.testing.assert_array_equal(gps[1].get_xdata(), run.truth[100:102, 0, 0])
    assert len(gps) == 2
    (link,) = artists(first, "follower_1:link_loss")
    np.testing.assert_array_equal(link.get_ydata(), run.truth[70:126, 1, 1])
    assert link.get_color() == plotting.LINK_LOSS_COLOR and gps[0].get_color() == plotting.GPS_OUTAGE_COLOR
    assert not artists(second, "follower_2:link_loss") and not artists(first, "follower_1:gps_outage")
    labels = [t.get_text() for t in lead.get_legend().get_texts()]
    assert {"true", "EKF estimate", "GPS outage", "link loss (dead reckoning)"} <= set(labels)


def test_trajectory_panels_share_a_view_of_the_data_inside_the_map(run, make_result):
    fig = plotting.plot_trajectories(run)
    pts = np.concatenate([run.truth[..., :2].reshape(-1, 2), run.estimate[..., :2].reshape(-1, 2),
                          run.filtered[..., :2].reshape(-1, 2), run.path])
    lo, hi = np.maximum(pts.min(axis=0) - 1.0, 0.0), np.minimum(pts.max(axis=0) + 1.0, 50.0)
    for ax in fig.axes:
        # the data and 1 m around it, cut to the 50 m map (the synthetic convoy starts at x = -1 m)
        np.testing.assert_allclose([ax.get_xlim(), ax.get_ylim()], np.c_[lo, hi])
        assert lo[0] == 0.0 and hi[1] - lo[1] < 10.0
        assert (ax.get_xlim(), ax.get_ylim()) == (fig.axes[0].get_xlim(), fig.axes[0].get_ylim())
        assert ax.get_aspect() == 1.0 and "[m]" in ax.get_ylabel()
    assert "[m]" in fig.axes[-1].get_xlabel() and fig.get_suptitle()
    no_map = plotting.plot_trajectories(make_result())
    assert all(ax.get_aspect() == 1.0 for ax in no_map.axes)
    assert "GPS outage" not in [t.get_text() for t in no_map.axes[0].get_legend().get_texts()]


def test_single_axes_functions_draw_into_a_given_axes(run):
    fig, (a, b) = plt.subplots(1, 2)
    assert plotting.plot_trajectories(run, ax=a) is fig
    assert plotting.plot_lowpass_zoom(run, ax=b, window=(8.0, 14.0)) is fig
    assert len(fig.axes) == 2 and artists(b, "leader:truth")
    # into one axes: every robot, told apart by its colour in the legend
    assert all(artists(a, f"{name}:truth") for name in run.robots)
    assert set(run.robots) <= {t.get_text() for t in a.get_legend().get_texts()}
    with pytest.raises(ValueError, match=r"^ax must be a matplotlib Axes"):
        plotting.plot_trajectories(run, ax="left")


# ---------------------------------------------------------------------- time series


def test_position_error_spans_are_exactly_the_outages_and_link_losses(run):
    fig = plotting.plot_position_errors(run)
    axes = fig.axes
    assert len(axes) == run.n_robots
    np.testing.assert_allclose(span_extents(axes[0], "gps_outage"), [(2.0, 6.0), (10.0, 10.1)])
    np.testing.assert_allclose(span_extents(axes[1], "link_loss"), [(7.0, 12.5)])
    assert span_extents(axes[0], "link_loss") == [] and span_extents(axes[1], "gps_outage") == []
    assert span_extents(axes[2], "link_loss") == span_extents(axes[2], "gps_outage") == []
    spans = [p for p in axes[0].patches if p.get_gid() == "gps_outage"]
    assert {matplotlib.colors.to_hex(p.get_facecolor()) for p in spans} == {plotting.GPS_OUTAGE_COLOR}


def test_position_error_lines_and_three_sigma_band(run):
    axes = plotting.plot_position_errors(run).axes
    for i, (name, ax) in enumerate(zip(run.robots, axes, strict=True)):
        ex, ey = line(ax, f"{name}:x_error"), line(ax, f"{name}:y_error")
        np.testing.assert_array_equal(ex.get_xdata(), run.t)
        np.testing.assert_allclose(ex.get_ydata(), run.truth[:, i, 0] - run.estimate[:, i, 0])
        np.testing.assert_allclose(ey.get_ydata(), run.truth[:, i, 1] - run.estimate[:, i, 1])
        assert ex.get_color() == plotting.robot_color(i)
        (band,) = artists(ax, f"{name}:3sigma_x")
        ys = np.concatenate([p.vertices[:, 1] for p in band.get_paths()])
        np.testing.assert_allclose([ys.min(), ys.max()], [-0.6, 0.6])      # sigma_x = 0.2 m
        ys = sorted(float(a.get_ydata()[0]) for a in artists(ax, f"{name}:3sigma_y"))
        np.testing.assert_allclose(ys, [-0.9, 0.9])                          # sigma_y = 0.3 m
        assert "[m]" in ax.get_ylabel()
    assert axes[-1].get_xlabel() == "t [s]"


def test_following_distance_lines_and_link_loss_spans(run):
    fig = plotting.plot_following_distance(run)
    axes = fig.axes
    assert len(axes) == len(run.followers) == 2
    for i, ax in enumerate(axes, start=1):
        name = run.robots[i]
        (desired,) = artists(ax, "desired_distance")
        (safe,) = artists(ax, "safe_distance")
        assert set(desired.get_ydata()) == {run.desired_distance}
        assert set(safe.get_ydata()) == {run.desired_distance / 2} and safe.get_linestyle() == "--"
        dist = line(ax, f"{name}:distance")
        np.testing.assert_allclose(dist.get_ydata(), run.following_distance()[:, i])
        assert dist.get_color() == plotting.robot_color(i)
        assert ax.get_ylim()[0] == 0.0 and ax.get_ylim()[1] > run.desired_distance
    np.testing.assert_allclose(span_extents(axes[0], "link_loss"), [(7.0, 12.5)])
    assert span_extents(axes[1], "link_loss") == []
    assert span_extents(axes[0], "gps_outage") == []        # a follower's figure shows link losses only


def test_following_distance_draws_the_scenarios_safe_distance(run):
    """A safe distance set in the scenario, not half the desired one, is the dashed line."""
    res = dataclasses.replace(run, scenario={**run.scenario, "followers": {"safe_distance": 1.0}})
    for ax in plotting.plot_following_distance(res).axes:
        (safe,) = artists(ax, "safe_distance")
        assert set(safe.get_ydata()) == {1.0} and "safe 1 m" in safe.get_label()


def test_following_distance_without_followers_says_so(make_result):
    fig = plotting.plot_following_distance(make_result(n_followers=0))
    assert "no followers" in fig.axes[0].texts[0].get_text()


# ---------------------------------------------------------------------- the low-pass zoom


def test_lowpass_zoom_shows_the_errors_behind_and_beside_in_the_chosen_window(run, make_fields):
    t0, t1 = 8.0, 14.0
    ax = plotting.plot_lowpass_zoom(run, robot="follower_1", window=(t0, t1)).axes[0]
    inside = (run.t >= t0 - 1e-9) & (run.t <= t1 + 1e-9)
    assert inside.sum() == 61
    # the synthetic robots drive along +x (heading 0): behind is truth - estimate in x, beside in y
    # (an estimate to the right of the robot is below it: truth - estimate > 0)
    for kind, arr in (("estimate", run.estimate), ("filtered", run.filtered)):
        behind, beside = line(ax, f"follower_1:{kind}"), line(ax, f"follower_1:{kind}_beside")
        np.testing.assert_array_equal(behind.get_xdata(), run.t[inside])
        np.testing.assert_allclose(behind.get_ydata(), (run.truth - arr)[inside, 1, 0], atol=1e-12)
        np.testing.assert_allclose(beside.get_ydata(), (run.truth - arr)[inside, 1, 1], atol=1e-12)
    assert set(line(ax, "follower_1:truth").get_ydata()) == {0.0}
    assert ax.get_xlim() == (t0, t1) and "8.0–14.0 s" in ax.get_title()
    assert ax.get_xlabel() == "t [s]" and "[m]" in ax.get_ylabel()
    assert line(ax, "follower_1:estimate").get_marker() == "o"
    assert not artists(ax, "lag")                                  # no alpha in the scenario: no lag drawn
    # with the scenario's alpha, the lag of Eq. (22): (1 - alpha) / alpha steps of v dt = 1 m/s * 0.1 s
    fields = make_fields()
    fields["scenario"] = {"estimator": {"lowpass_alpha": 0.25}}
    ax = plotting.plot_lowpass_zoom(SimResult(**fields), window=(t0, t1)).axes[0]
    # without noise: the estimate 0.3 m ahead (behind -0.3 m), the filtered one 0.4 m left (beside -0.4 m)
    np.testing.assert_allclose(line(ax, "leader:estimate").get_ydata(), -0.3)
    np.testing.assert_allclose(line(ax, "leader:estimate_beside").get_ydata(), 0.0, atol=1e-12)
    np.testing.assert_allclose(line(ax, "leader:filtered_beside").get_ydata(), -0.4)
    (arrow,) = artists(ax, "lag")
    (_, y_from), (_, y_to) = arrow.xyann, arrow.xy
    assert y_from == pytest.approx(-0.3) and y_to - y_from == pytest.approx(3 * 0.1)
    assert "α = 0.25" in ax.get_title() and any("0.30 m" in a.get_text() for a in ax.texts)


def test_the_automatic_window_finds_the_jitter_of_normal_operation(make_fields):
    fields = make_fields()
    rng = np.random.default_rng(5)
    fields["estimate"][5:30, 0, :2] += rng.normal(0.0, 0.5, (25, 2))      # 0.5-3 s: converging, skipped
    fields["gps_mode"][60:80, 0] = GPS_OUTAGE                             # 6-8 s outage ...
    fields["estimate"][80:90, 0, :2] += rng.normal(0.0, 1.0, (10, 2))     # ... and its recovery: skipped
    fields["estimate"][150:170, 0, :2] += rng.normal(0.0, 0.2, (20, 2))   # 15-17 s: ordinary jitter
    res = SimResult(**fields)
    t0, t1 = plotting.lowpass_zoom_window(res, "leader")
    assert t1 - t0 == pytest.approx(6.0)
    assert 13.0 - 1e-9 <= t0 <= 15.0 and t1 >= 17.0       # clear of the outage + 5 s, holding 15-17 s
    ax = plotting.plot_lowpass_zoom(res).axes[0]
    inside = (res.t >= t0 - 1e-9) & (res.t <= t1 + 1e-9)
    np.testing.assert_array_equal(line(ax, "leader:estimate").get_xdata(), res.t[inside])
    # skip=0: the recovery is allowed (the outage itself is not) and its larger jitter wins
    assert plotting.lowpass_zoom_window(res, "leader", skip=0.0) == pytest.approx((8.0, 14.0))
    # no jitter anywhere: the first admissible window (ties go to the earliest)
    calm = SimResult(**make_fields())
    assert plotting.lowpass_zoom_window(calm, "leader") == pytest.approx((5.0, 11.0))
    assert plotting.lowpass_zoom_window(calm, "leader", width=2.0, skip=1.0) == pytest.approx((1.0, 3.0))
    short = SimResult(**make_fields(n_steps=31))                         # 3 s run: the whole run
    assert plotting.lowpass_zoom_window(short, "leader") == pytest.approx((0.0, 3.0))
    medium = SimResult(**make_fields(n_steps=81))                        # 8 s run: as late as it can
    assert plotting.lowpass_zoom_window(medium, "leader") == pytest.approx((2.0, 8.0))


def test_lowpass_zoom_rejects_a_bad_window(run):
    for bad in ((5.0, 5.0), (14.0, 8.0), (np.nan, 3.0), (100.0, 200.0), "8-14", (1.0,)):
        with pytest.raises(ValueError, match=r"^window must"):
            plotting.plot_lowpass_zoom(run, window=bad)
    with pytest.raises(ValueError, match=r"^robot must be one of"):
        plotting.plot_lowpass_zoom(run, robot="follower_9")


# ---------------------------------------------------------------------- colours, saving


def test_each_robot_keeps_its_colour_across_figures(run):
    traj = plotting.plot_trajectories(run).axes
    errors = plotting.plot_position_errors(run).axes
    distance = plotting.plot_following_distance(run).axes
    colours = [line(ax, f"{name}:truth").get_color() for name, ax in zip(run.robots, traj, strict=True)]
    assert len(set(colours)) == run.n_robots
    assert colours == [line(ax, f"{name}:x_error").get_color()
                       for name, ax in zip(run.robots, errors, strict=True)]
    assert colours[1:] == [line(ax, f"{name}:distance").get_color()
                           for name, ax in zip(run.followers, distance, strict=True)]
    assert {plotting.GPS_OUTAGE_COLOR, plotting.LINK_LOSS_COLOR}.isdisjoint(plotting.ROBOT_COLORS)


def test_save_figures_writes_four_pngs_and_leaves_no_figure_open(run, tmp_path):
    plt.close("all")
    out = tmp_path / "new" / "figures"
    paths = plotting.save_figures(run, out, dpi=40, formats=("png", "svg"))
    expected = [f"{name}.{fmt}" for name in plotting.FIGURES for fmt in ("png", "svg")]
    assert [p.name for p in paths] == expected
    pngs = [p for p in paths if p.suffix == ".png"]
    assert [p.stem for p in pngs] == list(plotting.FIGURES) and len(pngs) == 4
    for p in pngs:
        assert p.parent == out and p.stat().st_size > 1000
        assert p.read_bytes()[:8] == PNG_MAGIC
    assert all(p.read_text().lstrip().startswith("<?xml") for p in paths if p.suffix == ".svg")
    assert plt.get_fignums() == []


def test_save_figures_closes_its_figure_when_writing_fails(run, tmp_path, monkeypatch):
    plt.close("all")

    calls = []

    def refuse(self, path, **kwargs):
        calls.append((path, kwargs))
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", refuse)
    with pytest.raises(OSError, match="disk full"):
        plotting.save_figures(run, tmp_path)
    assert plt.get_fignums() == []
    ((file, kwargs),) = calls
    assert kwargs == {"dpi": 120.0, "format": "png"}                                        # the defaults
    # written through a temporary file beside the target, removed when writing fails
    assert Path(file.name).parent == tmp_path and Path(file.name).name.startswith(".trajectories.png.")
    assert list(tmp_path.iterdir()) == []


def test_save_figures_and_plots_reject_bad_arguments(run, tmp_path):
    bad = (({"dpi": 0}, "dpi must be > 0"), ({"formats": ("png", "docx")}, "formats must be"),
           ({"formats": ()}, "formats must be"))
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=rf"^{message}"):
            plotting.save_figures(run, tmp_path, **kwargs)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(ValueError, match=r"^out_dir .* cannot be created"):
        plotting.save_figures(run, blocker / "sub")
    for draw in plotting.FIGURES.values():
        with pytest.raises(ValueError, match=r"^result must be a lfteach.result.SimResult"):
            draw({"t": [0.0]})
    assert plt.get_fignums() == []

"""labkit.imitation.views (fields, drawing): streamlines of a 2-D field with what was drawn on them, and the video
of the Franka drawing on its plane. Small frames and short runs keep it fast on one core."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

import labkit  # noqa: E402
from labkit.imitation import views  # noqa: E402
from labkit.imitation.drawing import DrawingPlane, drive_hands  # noqa: E402

W, H = 240, 180
SPIRAL = np.array([[-1.0, -2.0], [2.0, -1.0]])


def spiral(x: np.ndarray) -> np.ndarray:
    return x @ SPIRAL.T


@pytest.fixture(scope="module")
def arm() -> labkit.FrankaArm:
    return labkit.load_arm("table")


@pytest.fixture(scope="module")
def runs(arm):
    """Two 0.4 s runs of a spiral field from two starts."""
    starts = np.array([[-100.0, 60.0], [-80.0, 90.0]])
    return drive_hands(arm, spiral, DrawingPlane(), starts, steps=80, settle=0.1)


def test_streamlines_draw_the_field_the_demos_and_the_runs(runs):
    ax = Figure().add_subplot()
    demo = np.stack([np.linspace(-80, 0, 30), np.linspace(60, 0, 30)], axis=1)
    views.streamlines(spiral, (-100, 20, -30, 90), demos=[demo], runs=runs, n=15, ax=ax)
    assert any(isinstance(c, LineCollection) for c in ax.collections)  # the streamplot
    paths = {len(line.get_xdata()): line for line in ax.lines if len(line.get_xdata()) > 1}
    # the demonstration, and per run what the arm drew and the field's ideal path
    assert paths[30].get_xydata() == pytest.approx(demo)
    drawn = [line.get_xydata() for line in ax.lines if len(line.get_xdata()) == 81]
    assert len(drawn) == 4
    assert any(np.allclose(d, runs[0].plane_xy) for d in drawn)
    assert any(np.allclose(d, runs[1].field_xy) for d in drawn)
    assert ax.get_xlim() == (-100, 20) and ax.get_ylim() == (-30, 90)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "demonstration",
        "on the arm",
        "ideal (field)",
    ]


def test_streamlines_name_plain_rollouts_as_rollouts():
    # (T, 2) paths of the field never went near the arm: the legend must not say so
    ax = Figure().add_subplot()
    paths = [np.stack([np.linspace(-80, 0, 20), np.linspace(y, 0, 20)], axis=1) for y in (60, 80)]
    views.streamlines(spiral, (-100, 20, -30, 90), runs=paths, n=15, ax=ax)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["rollout"]


def test_streamlines_follow_the_field():
    # a field along +x everywhere: every streamline segment is horizontal
    ax = Figure().add_subplot()
    views.streamlines(lambda x: np.tile([10.0, 0.0], (len(x), 1)), (0, 10, 0, 10), ax=ax)
    (lines,) = [c for c in ax.collections if isinstance(c, LineCollection)]
    segments = np.concatenate(lines.get_segments())
    assert np.ptp(segments[:, 1]) > 5  # lines at many heights ...
    for segment in lines.get_segments():  # ... each one flat
        assert np.ptp(segment[:, 1]) < 1e-6


def test_streamlines_refuse_bad_input():
    with pytest.raises(ValueError, match="bounds"):
        views.streamlines(spiral, (10, 0, 0, 10), ax=Figure().add_subplot())
    with pytest.raises(ValueError, match="field must map"):
        views.streamlines(lambda x: x[:, 0], (0, 1, 0, 1), ax=Figure().add_subplot())


def _pixels_of(frame: np.ndarray, rgba) -> int:
    """How many pixels of ``frame`` have the (unlit) colour of a trace."""
    colour = np.round(255 * np.asarray(rgba[:3])).astype(int)
    return int((np.abs(frame.astype(int) - colour).sum(axis=-1) < 6).sum())


def test_drawing_video_shows_each_run_in_turn(arm, runs):
    plane = DrawingPlane()
    state = arm.data.qpos.copy()
    frames = views.drawing_video(arm, runs, plane, fps=10, width=W, height=H)
    # 0.4 s runs at 10 frames/s: frames at 0, 0.1 … 0.4 s, per run
    assert frames.shape == (10, H, W, 3) and frames.dtype == np.uint8
    assert arm.data.qpos == pytest.approx(state)  # kinematics on a copy
    first, second = views.COLOURS[0], views.COLOURS[1]
    # the first run's trace grows from nothing (the hand hides part of it: 0, 0, 1, 4, 5
    # pixels measured), then the second run's in its own colour while the first one's stays
    growing = [_pixels_of(frame, first) for frame in frames[:5]]
    assert growing[0] == 0 and growing[4] > 0
    assert _pixels_of(frames[4], second) == 0
    assert _pixels_of(frames[9], second) > 0 and _pixels_of(frames[9], first) > 0


def test_drawing_video_draws_the_sheet(arm, runs):
    plane = DrawingPlane()
    options = dict(fps=10, width=W, height=H, ideal=False)
    with_sheet = views.drawing_video(arm, runs[:1], plane, **options)[-1]
    bare = views.drawing_video(arm, runs[:1], plane, sheet=False, **options)[-1]
    changed = np.abs(with_sheet.astype(int) - bare.astype(int)).sum(axis=-1) > 40
    assert changed.sum() > 30
    assert with_sheet[changed].mean() > bare[changed].mean() + 40  # a light sheet on the table


def test_drawing_video_shows_the_drawing_through_the_hand(arm, runs):
    plane = DrawingPlane()
    options = dict(fps=10, width=W, height=H, ideal=False)
    seen = views.drawing_video(arm, runs[:1], plane, **options)[-1]
    opaque = views.drawing_video(arm, runs[:1], plane, hand_opacity=1.0, **options)[-1]
    # the same frame but where the hand is: there the table and the sheet show through it
    assert np.any(seen != opaque)
    with pytest.raises(ValueError, match="hand_opacity"):
        views.drawing_video(arm, runs[:1], plane, hand_opacity=1.5)


def test_drawing_video_refuses_what_is_not_a_run(arm):
    with pytest.raises(TypeError, match="HandRun"):
        views.drawing_video(arm, [np.zeros((5, 2))], DrawingPlane())
    with pytest.raises(TypeError, match="HandRun"):
        views.drawing_video(arm, [], DrawingPlane())


def test_drawing_camera_looks_at_the_plane_origin():
    for plane in (DrawingPlane.table(), DrawingPlane.wall()):
        camera = views.drawing_camera(plane)
        assert np.array(camera.lookat) == pytest.approx(plane.origin)
        assert camera.elevation < 0  # from above
    table = DrawingPlane.table()
    lifted = views.drawing_camera(table, lift=0.06)
    # 6 cm above the table and 3 cm towards the robot, at its base (the origin)
    assert np.array(lifted.lookat) == pytest.approx(table.origin + [-0.03, 0.0, 0.06])

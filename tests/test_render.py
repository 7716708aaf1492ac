"""Tests of labkit.viz.render and the OpenGL backend choice (labkit.viz.backend).

Small images (160×120) and short videos keep the file fast on one CPU core.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

import labkit
from labkit.robots.scenes import QUADRUPED_XML, SCENES, scene_spec
from labkit.viz import backend as gl_backend
from labkit.viz import render

W, H = 160, 120
ALL_SCENES = [(robot, scene) for robot, scenes in SCENES.items() for scene in scenes]


# ------------------------------------------------------------------ helpers
@pytest.fixture(scope="module")
def arm() -> labkit.FrankaArm:
    return labkit.load_arm("table")


def _sweep(arm: labkit.FrankaArm, steps: int) -> np.ndarray:
    """Arm angles (steps, 7) that swing joint 1 from -0.8 to 0.8 rad around home."""
    qs = np.tile(arm.home, (steps, 1))
    qs[:, 0] = np.linspace(-0.8, 0.8, steps)
    return qs


def _project(model: mujoco.MjModel, data: mujoco.MjData, camera: str, points: np.ndarray):
    """Pixel coordinates (u, v) of world ``points`` (N, 3) in a fixed camera image of W × H."""
    cam = model.camera(camera).id
    rotation = data.cam_xmat[cam].reshape(3, 3)
    local = (points - data.cam_xpos[cam]) @ rotation  # camera frame: x right, y up, -z forward
    focal = 0.5 * H / np.tan(np.radians(model.cam_fovy[cam]) / 2)
    u = W / 2 + focal * local[:, 0] / -local[:, 2]
    v = H / 2 - focal * local[:, 1] / -local[:, 2]
    return u, v


def _changed(a: np.ndarray, b: np.ndarray, threshold: int = 40) -> np.ndarray:
    """Mask of pixels that differ clearly between two frames."""
    return np.abs(a.astype(int) - b.astype(int)).sum(axis=-1) > threshold


def _run_python(code: str, **env_changes: str | None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    for key, value in env_changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


# ------------------------------------------------------------------ backend
def test_a_backend_is_in_use():
    name = render.backend()
    assert name not in ("none", "disabled"), render.backend_report()
    assert name in render.backend_report()


@pytest.mark.parametrize(
    ("environ", "system", "available", "expected"),
    [
        ({"MUJOCO_GL": "glfw"}, "Linux", {"egl", "osmesa"}, "glfw"),
        ({"MUJOCO_GL": "OSMesa"}, "Linux", {"egl", "osmesa"}, "osmesa"),
        ({}, "Linux", {"egl", "osmesa"}, "egl"),
        ({}, "Linux", {"osmesa"}, "osmesa"),
        ({"PYOPENGL_PLATFORM": "osmesa"}, "Linux", {"egl", "osmesa"}, "osmesa"),
        ({"DISPLAY": ":0"}, "Linux", set(), None),
        ({}, "Darwin", {"egl", "osmesa"}, None),
        ({}, "Windows", set(), None),
    ],
)
def test_choose_backend(environ, system, available, expected):
    probes = {name: (lambda name=name: name in available) for name in gl_backend.HEADLESS_BACKENDS}
    name, source, problem = gl_backend.choose_backend(environ, system, probes)
    assert name == expected, source
    assert problem is None


def test_choose_backend_says_what_to_install():
    probes = dict.fromkeys(gl_backend.HEADLESS_BACKENDS, lambda: False)
    name, _, problem = gl_backend.choose_backend({}, "Linux", probes)
    assert name is None
    assert "apt-get install libegl1 libgl1" in problem and "libosmesa6" in problem
    _, _, problem = gl_backend.choose_backend({"MUJOCO_GL": "osmesa"}, "Linux", probes)
    assert "libosmesa6" in problem


def test_missing_libraries_give_install_advice():
    """With EGL/OSMesa/GL libraries made unloadable and no display, rendering says what to install."""
    result = _run_python(
        """
        import ctypes
        real_init = ctypes.CDLL.__init__
        def fake_init(self, name, *args, **kwargs):
            if any(lib in str(name) for lib in ("libEGL", "libOSMesa", "libOpenGL", "libGL.")):
                raise OSError(f"{name}: cannot open shared object file (simulated)")
            real_init(self, name, *args, **kwargs)
        ctypes.CDLL.__init__ = fake_init
        import labkit
        from labkit.viz import render
        print("BACKEND", render.backend())
        try:
            render.render_frame(labkit.load_arm(), width=64, height=48)
        except RuntimeError as error:
            print("ERROR", error)
        """,
        MUJOCO_GL=None,
        PYOPENGL_PLATFORM=None,
        DISPLAY=None,
        WAYLAND_DISPLAY=None,
    )
    assert "ERROR" in result.stdout, result.stdout + result.stderr
    message = result.stdout.split("ERROR", 1)[1]
    assert "apt-get install libegl1 libgl1" in message
    assert "libosmesa6" in message
    assert "MUJOCO_GL" in message


@pytest.mark.skipif(not gl_backend.egl_available(), reason="EGL is not available on this machine")
def test_mujoco_imported_before_labkit_still_renders_headless():
    result = _run_python(
        """
        import mujoco
        from mujoco.rendering.classic import gl_context
        before = gl_context.GLContext.__module__
        import labkit
        from labkit.viz import render
        image = render.render_frame(labkit.load_arm(), width=64, height=48, shadows=False)
        print("RESULT", before, render.backend(), image.std() > 5)
        """,
        MUJOCO_GL=None,
        PYOPENGL_PLATFORM=None,
        DISPLAY=None,
        WAYLAND_DISPLAY=None,
    )
    assert "RESULT mujoco.glfw egl True" in result.stdout, result.stdout + result.stderr


# ------------------------------------------------------------------- scenes
@pytest.mark.parametrize(("robot", "scene"), ALL_SCENES, ids=[f"{r}-{s}" for r, s in ALL_SCENES])
def test_every_scene_renders_from_every_camera(robot, scene):
    if robot == "quadruped" and not QUADRUPED_XML.exists():
        pytest.skip(f"{QUADRUPED_XML} is not written yet")
    model = scene_spec(robot, scene).compile()
    cameras = [None, *(model.camera(i).name for i in range(model.ncam))]
    assert len(cameras) >= 3, f"{robot}/{scene} should define fixed cameras"
    frames = {}
    for camera in cameras:
        frame = render.render_frame(model, camera=camera, width=W, height=H, shadows=False)
        assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
        assert frame.std() > 8, f"{robot}/{scene} camera {camera!r} rendered a blank image"
        frames[camera] = frame
    for a in cameras:
        for b in cameras:
            if a is not None and b is not None and a < b:
                difference = np.abs(frames[a].astype(int) - frames[b]).mean()
                assert difference > 5, f"{robot}/{scene}: cameras {a!r} and {b!r} look the same"


def test_frame_of_a_robot_uses_its_state(arm):
    moved = labkit.load_arm("table")
    moved.set_q(arm.home + np.array([1.0, 0.5, 0, 0, 0, 0, 0]))
    a = render.render_frame(arm, camera="front", width=W, height=H, shadows=False)
    b = render.render_frame(moved, camera="front", width=W, height=H, shadows=False)
    assert _changed(a, b).sum() > 100


def test_shadows_change_the_image(arm):
    with_shadows = render.render_frame(arm, camera="side", width=W, height=H, shadows=True)
    without = render.render_frame(arm, camera="side", width=W, height=H, shadows=False)
    assert without.std() > 8
    assert _changed(with_shadows, without, threshold=20).sum() > 50


def test_renderer_is_reused_and_closed(arm):
    render.render_frame(arm, width=W, height=H, shadows=False)
    count = len(render._renderers)
    cached = render._renderers[(id(arm.model), W, H)]
    render.render_frame(arm, camera="top", width=W, height=H, shadows=False)
    assert len(render._renderers) == count
    assert render._renderers[(id(arm.model), W, H)] is cached
    render.close()
    assert not render._renderers
    assert render.render_frame(arm, width=W, height=H, shadows=False).std() > 8


# ------------------------------------------------------------------ cameras
def test_unknown_camera_lists_the_cameras(arm):
    with pytest.raises(ValueError, match="unknown camera 'nope'.*'front', 'side', 'back', 'top'"):
        render.render_frame(arm, camera="nope", width=W, height=H)
    with pytest.raises(ValueError, match="out of range.*'front'"):
        render.render_frame(arm, camera=17, width=W, height=H)
    with pytest.raises(TypeError, match="camera must be"):
        render.render_frame(arm, camera=1.5, width=W, height=H)


def test_camera_by_index_and_free_camera(arm):
    by_name = render.render_frame(arm, camera="front", width=W, height=H, shadows=False)
    by_index = render.render_frame(
        arm, camera=arm.model.camera("front").id, width=W, height=H, shadows=False
    )
    np.testing.assert_array_equal(by_name, by_index)
    free = render.render_frame(arm, camera=-1, width=W, height=H, shadows=False)
    np.testing.assert_array_equal(free, render.render_frame(arm, width=W, height=H, shadows=False))


def test_too_large_image_says_how_to_fix(arm):
    with pytest.raises(ValueError, match="offwidth"):
        render.render_frame(arm, width=5000, height=H)


# ------------------------------------------------------------- trajectories
def test_trajectory_video_has_one_frame_per_row(arm):
    qs = _sweep(arm, 6)
    frames = render.render_trajectory(arm, qs, camera="front", width=W, height=H)
    assert frames.shape == (6, H, W, 3) and frames.dtype == np.uint8
    assert frames.std(axis=(1, 2, 3)).min() > 8, "a shadows-off video frame is blank"
    assert _changed(frames[0], frames[-1]).sum() > 100, "the arm did not move in the video"


def test_trajectory_accepts_full_qpos_and_leaves_data_alone(arm):
    full = np.tile(arm.data.qpos, (4, 1))
    full[:, arm.qpos_adr] = _sweep(arm, 4)
    before = arm.data.qpos.copy()
    from_full = render.render_trajectory(arm.model, full, camera="front", width=W, height=H)
    from_arm = render.render_trajectory(arm, _sweep(arm, 4), camera="front", width=W, height=H)
    np.testing.assert_array_equal(from_full, from_arm)
    np.testing.assert_array_equal(arm.data.qpos, before)


def test_trajectory_resampled_to_the_video_rate(arm):
    frames = render.render_trajectory(arm, _sweep(arm, 3), dt=0.5, fps=10, width=W, height=H)
    assert len(frames) == 11  # 1 s of motion at 10 frames/s, both ends included


def test_trajectory_rejects_wrong_shapes(arm):
    with pytest.raises(ValueError, match=r"\(T, 9\).*\(T, 7\)"):
        render.render_trajectory(arm, np.zeros((5, 3)), width=W, height=H)
    with pytest.raises(ValueError, match="unknown site 'tip'.*ee"):
        render.render_trajectory(arm, _sweep(arm, 2), trace_site="tip", width=W, height=H)
    with pytest.raises(TypeError, match="mujoco.MjModel or a labkit robot"):
        render.render_frame("franka")


def test_ee_trace_is_drawn_where_the_ee_went(arm):
    qs = _sweep(arm, 12)
    traced = render.render_trajectory(arm, qs, camera="front", width=W, height=H, trace_site="ee")
    plain = render.render_trajectory(arm, qs[-1:], camera="front", width=W, height=H)
    np.testing.assert_array_equal(
        render.render_trajectory(arm, qs[:1], camera="front", width=W, height=H, trace_site="ee")[
            0
        ],
        render.render_trajectory(arm, qs[:1], camera="front", width=W, height=H)[0],
        err_msg="a single point should draw no trace",
    )
    mask = _changed(traced[-1], plain[0])
    assert mask.sum() > 20, "no trace visible in the last frame"
    path = np.array([arm.fk(q)[0] for q in qs])
    u, v = _project(arm.model, arm.data, "front", path)
    rows, cols = np.nonzero(mask)
    margin = 4
    assert cols.min() >= u.min() - margin and cols.max() <= u.max() + margin
    assert rows.min() >= v.min() - margin and rows.max() <= v.max() + margin


def test_moving_obstacle_follows_mocap_pos():
    arm = labkit.load_arm("moving_obstacle")
    start = arm.data.mocap_pos[0].copy()
    path = np.stack([start, start + [0.0, 0.3, 0.0]])
    qs = np.tile(arm.home, (2, 1))
    frames = render.render_trajectory(arm, qs, mocap_pos=path, camera="front", width=W, height=H)
    assert _changed(frames[0], frames[1]).sum() > 20
    with pytest.raises(ValueError, match="mocap_pos must have shape"):
        render.render_trajectory(arm, qs, mocap_pos=np.zeros((3, 3)), width=W, height=H)


# --------------------------------------------------------------- simulation
def test_simulate_video_steps_physics_at_the_video_rate():
    arm = labkit.load_arm("empty")
    target = arm.home + np.array([0.6, 0, 0, 0, 0, 0, 0])
    calls = []

    def controller(model, data):
        calls.append(data.time)
        return np.concatenate([target, data.ctrl[7:]])

    frames = render.simulate_video(arm, 0.5, controller=controller, fps=20, width=W, height=H)
    assert frames.shape == (10, H, W, 3)
    assert frames.std(axis=(1, 2, 3)).min() > 8
    # frame 9 shows t = 0.45 s
    assert arm.data.time == pytest.approx(0.45, abs=arm.model.opt.timestep)
    assert len(calls) == round(0.45 / arm.model.opt.timestep)
    assert arm.q[0] > arm.home[0] + 0.1, "the controller's targets were not applied"
    assert _changed(frames[0], frames[-1]).sum() > 50


def test_simulate_video_checks_the_controller_output():
    arm = labkit.load_arm("empty")
    with pytest.raises(ValueError, match=r"expected \(\d+,\)"):
        render.simulate_video(arm, 0.1, controller=lambda m, d: np.zeros(3), width=W, height=H)


# ------------------------------------------------------------------ display
def test_show_outside_a_notebook_is_harmless(capsys):
    frames = np.zeros((3, H, W, 3), dtype=np.uint8)
    assert render.show_video(frames, fps=10) is None
    assert render.show_image(frames[0]) is None
    out = capsys.readouterr().out
    assert "show_video: 3 frames" in out and "show_image" in out


def test_show_videos_captions_every_video(capsys):
    frames = np.zeros((3, H, W, 3), dtype=np.uint8)
    assert render.show_videos({"reference": frames, "yours": frames[:2]}, fps=10) is None
    out = capsys.readouterr().out
    assert "'reference': 3 frames" in out and "'yours': 2 frames" in out
    render.show_videos([frames, frames], titles=["zero torque", "your torques"])
    assert "'your torques'" in capsys.readouterr().out
    with pytest.raises(ValueError, match="caption"):
        render.show_videos([frames, frames])  # no captions
    with pytest.raises(ValueError, match="2 videos and 1 titles"):
        render.show_videos([frames, frames], titles=["one"])
    with pytest.raises(ValueError, match="non-empty"):
        render.show_videos({"": frames})


def test_show_videos_in_a_notebook_puts_each_caption_over_its_video(monkeypatch):
    import IPython.display

    from labkit.viz import media

    shown = []
    monkeypatch.setattr(media, "_in_notebook", lambda: True)
    monkeypatch.setattr(media, "_ffmpeg", lambda: None)  # the GIF path: no ffmpeg needed
    monkeypatch.setattr(IPython.display, "display", lambda obj: shown.append(obj.data))
    frames = np.zeros((2, H, W, 3), dtype=np.uint8)
    media.show_videos({"behaviour cloning": frames, "DAgger <yours>": frames}, fps=10)
    (page,) = shown
    assert page.count("<td") == 2 and page.count("data:image/gif;base64,") == 2
    assert "<div>behaviour cloning</div>" in page
    assert "DAgger &lt;yours&gt;" in page  # captions are text, not markup


def test_save_video_gif(tmp_path: Path):
    from PIL import Image

    frames = np.zeros((4, H, W, 3), dtype=np.uint8)
    frames[:, :, :, 0] = np.arange(4)[:, None, None] * 60
    path = render.save_video(frames, tmp_path / "clip.gif", fps=10)
    with Image.open(path) as gif:
        assert gif.n_frames == 4 and gif.size == (W, H)


def test_save_video_mp4(tmp_path: Path, monkeypatch):
    frames = np.zeros((4, H, W, 3), dtype=np.uint8)
    from labkit.viz import media

    if media._ffmpeg() is not None:
        assert render.save_video(frames, tmp_path / "clip.mp4").stat().st_size > 0
    monkeypatch.setattr(media, "_ffmpeg", lambda: None)
    with pytest.raises(RuntimeError, match="ffmpeg.*apt-get install ffmpeg.*gif"):
        render.save_video(frames, tmp_path / "clip.mp4")
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        render.save_video(frames, tmp_path / "clip.avi")

"""Showing and saving what :mod:`labkit.viz.render` made: images and videos in a notebook
(mediapy), ``.mp4`` through ffmpeg or ``.gif`` through Pillow."""

from __future__ import annotations

import io
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["save_video", "show_image", "show_video"]


def _in_notebook() -> bool:
    """Whether we run inside an IPython kernel (Jupyter, Colab), which can show HTML."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and getattr(shell, "kernel", None) is not None


def _as_frames(frames) -> np.ndarray:
    video = np.asarray(frames)
    if video.ndim != 4 or video.shape[-1] != 3 or len(video) == 0:
        raise ValueError(f"frames must have shape (N, height, width, 3), got {video.shape}")
    return video


def show_image(frame: np.ndarray, title: str | None = None) -> None:
    """Show an image in a notebook; outside one, print a one-line note."""
    image = np.asarray(frame)
    if image.ndim not in (2, 3):
        raise ValueError(f"frame must have shape (height, width[, 3]), got {image.shape}")
    if not _in_notebook():
        print(f"show_image: {image.shape[1]}×{image.shape[0]} image (shown only in a notebook)")
        return
    import mediapy

    mediapy.show_image(image, title=title)


def show_video(frames: np.ndarray | Sequence[np.ndarray], fps: float = 30) -> None:
    """Show frames as a video in a notebook; outside one, print a one-line note.

    Uses H.264 through ``ffmpeg`` when available, otherwise an animated GIF
    made with Pillow (no extra install needed).
    """
    video = _as_frames(frames)
    if not _in_notebook():
        print(
            f"show_video: {len(video)} frames of {video.shape[2]}×{video.shape[1]} at {fps:g} "
            "frames/s (shown only in a notebook; save_video() writes a file)"
        )
        return
    import mediapy

    if _ffmpeg() is not None:
        mediapy.show_video(video, fps=fps)
        return
    from IPython.display import HTML, display

    html = mediapy.html_from_compressed_image(
        _gif_bytes(video, fps), video.shape[2], video.shape[1], fmt="gif", pixelated=False
    )
    display(HTML(html))


def save_video(
    frames: np.ndarray | Sequence[np.ndarray], path: str | Path, fps: float = 30
) -> Path:
    """Write frames to ``path``: ``.mp4`` (H.264, needs ``ffmpeg``) or ``.gif``; return the path."""
    video = _as_frames(frames)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        path.write_bytes(_gif_bytes(video, fps))
        return path
    if suffix != ".mp4":
        raise ValueError(f"save_video writes .mp4 or .gif files, got {path.name!r}")
    if _ffmpeg() is None:
        raise RuntimeError(
            "writing .mp4 needs the ffmpeg program: `sudo apt-get install ffmpeg`, "
            "`conda install ffmpeg` or `pip install imageio-ffmpeg`; or save as .gif"
        )
    import mediapy

    mediapy.write_video(path, video, fps=fps)
    return path


def _ffmpeg() -> str | None:
    """Path of an ffmpeg executable (PATH, else imageio-ffmpeg's), registered with mediapy."""
    path = shutil.which("ffmpeg")
    if path is None:
        try:
            import imageio_ffmpeg

            path = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            return None
    import mediapy

    mediapy.set_ffmpeg(path)
    return path


def _gif_bytes(video: np.ndarray, fps: float) -> bytes:
    """An animated, looping GIF of ``video`` (Pillow)."""
    from PIL import Image

    images = [Image.fromarray(np.ascontiguousarray(frame, dtype=np.uint8)) for frame in video]
    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000 / fps)),
        loop=0,
    )
    return buffer.getvalue()

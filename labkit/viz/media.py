"""Showing and saving what :mod:`labkit.viz.render` made: images and videos in a notebook
(mediapy), ``.mp4`` through ffmpeg or ``.gif`` through Pillow.

:func:`show_videos` shows several videos side by side, each under its caption in words
("zero torque", "your torques"): where a notebook compares runs, the reader sees which is
which without counting panels.
"""

from __future__ import annotations

import html
import io
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from labkit.validation import whole

__all__ = ["save_video", "show_image", "show_video", "show_videos"]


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


def show_videos(
    videos: Mapping[str, np.ndarray] | Sequence[np.ndarray],
    titles: Sequence[str] | None = None,
    fps: float = 30,
    columns: int | None = None,
) -> None:
    """Show several videos side by side in a notebook, each with its caption above it;
    outside one, print a one-line note per video.

    ``videos`` maps captions to frames (N, height, width, 3), or is a sequence of frames
    with one caption each in ``titles`` (required then: a video without a caption is what
    this function exists to avoid). ``columns`` videos a row (default: all in one row). Each
    video loops on its own, so videos of different lengths are fine. H.264 through
    ``ffmpeg`` when available, otherwise animated GIFs made with Pillow.
    """
    if isinstance(videos, Mapping):
        captions = list(videos) if titles is None else list(titles)
        clips = [_as_frames(v) for v in videos.values()]
    else:
        if titles is None:
            raise ValueError("show_videos needs a caption per video: pass titles=[...]")
        captions, clips = list(titles), [_as_frames(v) for v in videos]
    if not clips or len(captions) != len(clips):
        raise ValueError(
            f"show_videos needs one caption per video, got {len(clips)} videos and "
            f"{len(captions)} titles"
        )
    if not all(isinstance(c, str) and c.strip() for c in captions):
        raise ValueError(f"each caption must be a non-empty string, got {captions!r}")
    if columns is not None:
        columns = whole(columns, "columns")
    if not _in_notebook():
        for caption, video in zip(captions, clips, strict=True):
            print(
                f"show_videos: {caption!r}: {len(video)} frames of {video.shape[2]}×"
                f"{video.shape[1]} at {fps:g} frames/s (shown only in a notebook)"
            )
        return
    import mediapy
    from IPython.display import HTML, display

    h264 = _ffmpeg() is not None
    cells = []
    for caption, video in zip(captions, clips, strict=True):
        height, width = video.shape[1:3]
        title = html.escape(caption)  # mediapy puts the title into the HTML as it is
        if h264:
            data = mediapy.compress_video(video, fps=fps)
            cells.append(mediapy.html_from_compressed_video(data, width, height, title=title))
        else:
            data = _gif_bytes(video, fps)
            cells.append(
                mediapy.html_from_compressed_image(
                    data, width, height, title=title, fmt="gif", pixelated=False
                )
            )
    per_row = len(cells) if columns is None else columns
    rows = [cells[i : i + per_row] for i in range(0, len(cells), per_row)]
    display(
        HTML(
            "".join(
                '<table style="border-spacing:0px;"><tr>'
                + "".join(f'<td style="padding:1px;">{cell}</td>' for cell in row)
                + "</tr></table>"
                for row in rows
            )
        )
    )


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

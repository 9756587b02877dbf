"""Animations of a trajectory: GIF (Pillow, imageio's GIF backend) or MP4 (imageio-ffmpeg, H.264).

Timing: frame ``k`` shows the scene at ``k / (fps * speed_factor)`` seconds after the first
impact, so ``speed_factor`` 1 plays in real time, 2 plays twice as slow (slow motion) and 0.5
twice as fast. There are ``round(duration * fps * speed_factor) + 1`` frames; the last one shows
the cars at the end of the trajectory (a time past the end shows the final state). A GIF loops
forever and holds its last frame for :data:`GIF_END_HOLD_S` extra before starting again.

Output is written to a hidden temporary file next to the target and moved into place only once
it is complete: a failed or interrupted write leaves no file (and an older file untouched).
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from tqdm import tqdm

from sim.trajectory import Trajectory
from sim.vehicle import Pose

from . import RenderError
from .frame import HEADER_PX, FrameRenderer
from .output import atomic_output
from .palette import frame_palette
from .view import View

FORMATS = (".gif", ".mp4")
"""File extensions :func:`write_animation` understands."""
MAX_FRAMES = 3000
"""Most frames an animation may have (two minutes at 25 fps)."""

GIF_END_HOLD_S = 1.0
"""Extra time a GIF shows its last frame before looping, s (the scene at rest needs a look)."""

MP4_CRF = 20
"""x264 constant rate factor: line drawings need a lower value than photographs to stay crisp."""

FFMPEG_INSTALL_HINT = "MP4 output needs the ffmpeg backend of imageio: pip install imageio-ffmpeg"

MARGIN_PX = 36
MIN_SIZE_PX = 160


def frame_count(duration_s: float, fps: float, speed_factor: float = 1.0) -> int:
    """Number of frames of an animation: ``round(duration * fps * speed_factor) + 1``."""
    return int(round(duration_s * fps * speed_factor)) + 1


def frame_times(duration_s: float, fps: float, speed_factor: float = 1.0) -> np.ndarray:
    """Scene time shown by each frame, s; past the end it stays at ``duration_s``."""
    n = frame_count(duration_s, fps, speed_factor)
    return np.minimum(np.arange(n) / (fps * speed_factor), duration_s)


def clock_decimals(fps: float, speed_factor: float) -> int:
    """Decimals of the clock such that consecutive frames always show different times.

    Two steps of the last digit per frame at least, so rounding can never print one time twice;
    a GIF writer would otherwise merge the two identical frames.
    """
    step = 1.0 / (fps * speed_factor)
    return max(2, math.ceil(math.log10(2.0 / step) - 1e-9))


def gif_durations_ms(n: int, fps: float, hold_s: float = GIF_END_HOLD_S) -> list[int]:
    """Per-frame GIF delays, ms, in whole centiseconds (all a GIF can store).

    Rounding the cumulative time rather than each delay keeps the average rate right, e.g. 30 fps
    plays as 30, 30, 40 ms... instead of a steady 30 ms (33 fps).
    """
    ends = [round((k + 1) * 100.0 / fps) * 10 for k in range(n)]
    out = [b - a for a, b in zip([0] + ends[:-1], ends)]
    out = [max(10, d) for d in out]
    out[-1] += int(round(hold_s * 100)) * 10
    return out


def _check_args(path: Path, fps: float, speed_factor: float, size: tuple[int, int]) -> str:
    ext = path.suffix.lower()
    if ext not in FORMATS:
        raise RenderError(f"{path}: unsupported animation format {ext or '(no extension)'!r}; "
                          f"use {' or '.join(FORMATS)}")
    for name, v in (("fps", fps), ("speed_factor", speed_factor)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise RenderError(f"{path}: {name} must be a positive number, got {v!r}")
    if len(size) != 2 or any(int(s) < MIN_SIZE_PX for s in size):
        raise RenderError(f"{path}: size must be (width, height) of at least {MIN_SIZE_PX} px, "
                          f"got {size!r}")
    return ext


def _ffmpeg():
    """The imageio_ffmpeg module with a working ffmpeg binary, or :class:`RenderError`."""
    try:
        import imageio_ffmpeg
        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        raise RenderError(FFMPEG_INSTALL_HINT) from None
    return imageio_ffmpeg


def _write_gif(tmp: Path, renderer: FrameRenderer, times: np.ndarray, fps: float, bar: tqdm) -> None:
    # Pillow is the library imageio itself writes GIFs with; it is called directly because
    # imageio's array interface cannot attach a palette to a frame: it would re-quantise every
    # frame (about 25 ms each) and give each its own colour table. Frames here share the fixed
    # palette of render.palette, mapped with one table look-up per pixel.
    from PIL import Image

    pal = frame_palette()
    pal_bytes = pal.tobytes()

    def frame(t):
        im = Image.fromarray(pal.indices(renderer.array(float(t))), mode="P")
        im.putpalette(pal_bytes)
        bar.update(1)
        return im

    # the frames are made as Pillow takes them (it keeps only the rectangle that changed from
    # one to the next), not held all at once; optimize=False keeps the palette as it is
    first = frame(times[0])
    first.save(tmp, format="GIF", save_all=True, append_images=(frame(t) for t in times[1:]),
               duration=gif_durations_ms(len(times), fps), loop=0, optimize=False)


def _write_mp4(tmp: Path, path: Path, renderer: FrameRenderer, times: np.ndarray, fps: float,
               size: tuple[int, int], bar: tqdm) -> None:
    ffm = _ffmpeg()
    gen = ffm.write_frames(
        str(tmp), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
        # yuv420p halves the chroma resolution, so x264 needs even sizes (ensured by the
        # caller); a block size of 2 checks exactly that instead of rescaling to multiples of 16.
        macro_block_size=2, quality=None, ffmpeg_log_level="error",
        output_params=["-crf", str(MP4_CRF), "-preset", "veryfast", "-tune", "animation",
                       "-movflags", "+faststart"],
    )
    try:
        gen.send(None)
        for t in times:
            gen.send(renderer.array(float(t)))
            bar.update(1)
    except OSError as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RenderError(f"{path}: ffmpeg failed: {first}") from None
    finally:
        gen.close()


def write_animation(traj: Trajectory, path: str | os.PathLike, *, fps: float = 25,
                    speed_factor: float = 1.0, size: tuple[int, int] = (800, 600),
                    measured_rest: Mapping[str, Pose | None] | None = None, title: str = "",
                    progress: bool | None = None) -> int:
    """Write an animation of ``traj`` to ``path`` (.gif or .mp4); return the number of frames.

    ``speed_factor`` 2 plays twice as slow as real time (see the module docstring for the
    timing). ``measured_rest`` maps vehicle ids to measured rest poses drawn as dashed outlines.
    For MP4 an odd width or height is rounded up to even (H.264 in yuv420p needs it).
    ``progress``: ``None`` shows a progress bar on stderr only when it is a terminal, ``True``
    always, ``False`` never. Raises :class:`RenderError` on a bad argument, a missing ffmpeg
    backend or a failed write; nothing is left at ``path`` then.
    """
    path = Path(path)
    ext = _check_args(path, fps, speed_factor, size)
    w, h = int(size[0]), int(size[1])
    if ext == ".mp4":
        _ffmpeg()  # fail before any work when the backend is missing
        w, h = w + w % 2, h + h % 2
    try:
        view = View.fit(traj, (w, h), margin_px=MARGIN_PX, extra_poses=measured_rest,
                        header_px=HEADER_PX)
    except ValueError as e:
        raise RenderError(f"{path}: {e}") from None
    renderer = FrameRenderer(traj, view, measured_rest=measured_rest, title=title,
                             clock_decimals=clock_decimals(fps, speed_factor))
    times = frame_times(traj.duration_s, fps, speed_factor)
    if len(times) > MAX_FRAMES:
        raise RenderError(f"{path}: {len(times)} frames ({traj.duration_s:g} s at {fps:g} fps, speed factor "
                          f"{speed_factor:g}) is more than {MAX_FRAMES}; lower --fps or --speed-factor")
    try:
        with atomic_output(path) as tmp:
            with tqdm(total=len(times), unit="frame", desc=path.name, file=sys.stderr,
                      leave=False, disable=None if progress is None else not progress) as bar:
                if ext == ".gif":
                    _write_gif(tmp, renderer, times, fps, bar)
                else:
                    _write_mp4(tmp, path, renderer, times, fps, (w, h), bar)
    except OSError as e:
        raise RenderError(f"{path}: cannot write: {e.strerror or e}") from None
    return len(times)

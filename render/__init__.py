"""Pictures of a reconstruction: animations (GIF, MP4), trajectory plates (PNG), result files.

Everything is drawn off-screen on pygame surfaces; no window or display is needed.
"""

import os

# Off-screen drawing only; and keep pygame's import banner out of the program's output.
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


class RenderError(Exception):
    """A picture that cannot be made; the one-line message says what is wrong (and with what file)."""


from .view import View  # noqa: E402
from .frame import CAR_COLOURS, FrameRenderer, draw_frame, frame_array  # noqa: E402
from .animation import write_animation  # noqa: E402
from .plate import write_plate  # noqa: E402
from .result_file import RenderInput, load_result, parse_result, read_json  # noqa: E402

__all__ = ["CAR_COLOURS", "FrameRenderer", "RenderError", "RenderInput", "View", "draw_frame",
           "frame_array", "load_result", "parse_result", "read_json", "write_animation", "write_plate"]

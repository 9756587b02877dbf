"""How the hot path is compiled: one numba setting for the kernel and the tyre model, and a cache
that follows their sources."""

from __future__ import annotations

import hashlib
import os
from functools import partial
from pathlib import Path

import numba
from numba import njit

HOT_PATH_SOURCES = ("compiled.py", "tyre.py", "contact.py", "kernel.py", "outline.py", "dent.py")
"""The modules compiled into the kernel (the tyre model and the held contacts are inlined into it)."""


def hot_path_cache_dir(src_dir: Path) -> Path:
    """Where the compiled kernel is cached: a directory named after the hot-path sources' contents.

    numba invalidates a cached function only when its own file changes, not when a function it
    calls or inlines does: after an edit of ``tyre.py`` alone the kernel would go on running the
    old tyre model. With the sources' digest in the path, any edit of any of them compiles anew.
    """
    digest = hashlib.sha256()
    for name in HOT_PATH_SOURCES:
        digest.update((src_dir / name).read_bytes())
    return src_dir / "__pycache__" / f"numba-{digest.hexdigest()[:16]}"


if not os.environ.get("NUMBA_CACHE_DIR"):  # a cache directory the user chose wins
    numba.config.CACHE_DIR = str(hot_path_cache_dir(Path(__file__).resolve().parent))

compiled = partial(njit, cache=True, error_model="numpy")
"""numba's ``njit`` as the hot path uses it (``@compiled``, or ``@compiled(inline="always")`` for
the small functions of a step): cached on disk, with numpy's error model. numba's default, Python's
error model, tests every divisor and keeps a path that raises ``ZeroDivisionError``; on the tyre
arithmetic that test alone made a derivative evaluation 2.6 times slower. No divisor on the hot
path can be zero on a valid run (each is guarded, or is a positive mass, inertia, wheelbase, step
or speed floor); were one zero, the result would be inf or nan, not an exception, and the
property tests (no NaN or infinity anywhere in a trajectory) would catch it."""

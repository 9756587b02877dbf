"""The compiled kernel's cache follows every source compiled into it."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numba
import pytest

import sim
from sim.compiled import HOT_PATH_SOURCES, hot_path_cache_dir

SIM_DIR = Path(sim.__file__).resolve().parent


@pytest.fixture
def sources(tmp_path: Path) -> Path:
    for name in HOT_PATH_SOURCES:
        shutil.copy(SIM_DIR / name, tmp_path / name)
    return tmp_path


def test_cache_dir_changes_with_each_hot_path_source(sources: Path) -> None:
    before = hot_path_cache_dir(sources)
    assert hot_path_cache_dir(sources) == before  # the same sources, the same cache
    seen = {before}
    for name in HOT_PATH_SOURCES:
        with open(sources / name, "a") as f:
            f.write("\n# edited\n")
        now = hot_path_cache_dir(sources)
        assert now not in seen, f"an edit of {name} must move the cache"
        seen.add(now)


def test_other_files_do_not_move_the_cache(sources: Path) -> None:
    before = hot_path_cache_dir(sources)
    (sources / "world.py").write_text("# not compiled\n")
    assert hot_path_cache_dir(sources) == before


@pytest.mark.skipif(bool(os.environ.get("NUMBA_CACHE_DIR")), reason="the user chose a cache directory")
def test_the_kernel_is_cached_by_its_sources() -> None:
    assert Path(numba.config.CACHE_DIR) == hot_path_cache_dir(SIM_DIR)

"""A command's output files, checked before any work and written together or not at all."""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path

NAME_MAX = 255
"""Longest file name most file systems take, bytes."""


class OutputError(ValueError):
    """An output path that cannot be used; the message names the flag and the path."""


def check_paths(outputs: dict[str, str | None], inputs: list[str] | tuple[str, ...] = ()) -> None:
    """Refuse, before any work, output paths that could not be written: a missing or unwritable
    folder, a folder in place of a file, a name too long, two outputs on one path, an output on
    an input. ``outputs`` maps a flag (``--json``) to its path or ``None``."""
    seen: dict[Path, str] = {}
    ins = {Path(p).resolve() for p in inputs}
    for flag, path in outputs.items():
        if path is None:
            continue
        p = Path(path)
        if not p.name or p.name in (".", ".."):
            raise OutputError(f"{flag} {path}: not a file name")
        if len(os.fsencode(p.name)) > NAME_MAX:
            raise OutputError(f"{flag} {path[:40]}...: the file name is longer than {NAME_MAX} bytes")
        parent = p.parent
        if not parent.is_dir():
            raise OutputError(f"{flag} {path}: folder {parent} does not exist")
        if p.is_dir():
            raise OutputError(f"{flag} {path}: is a folder, not a file")
        kind = _not_regular(p)
        if kind:
            raise OutputError(f"{flag} {path}: is {kind}, not a regular file; it would be replaced, not written to")
        real = p.resolve()
        if real in ins:
            raise OutputError(f"{flag} {path}: is an input of this command; it would be overwritten")
        if real in seen:
            raise OutputError(f"{flag} {path}: also given to {seen[real]}; one output per file")
        seen[real] = flag
        probe = parent / f".{secrets.token_hex(6)}.probe"
        try:
            with open(probe, "xb"):
                pass
        except OSError as e:
            raise OutputError(f"{flag} {path}: cannot write in {parent}: {e.strerror or e}") from None
        finally:
            try:
                probe.unlink()
            except OSError:
                pass


def _not_regular(p: Path) -> str | None:
    """What an existing ``p`` is (through links) when it is not a regular file, else ``None``.
    Outputs replace their targets: a FIFO, a device or a link to a terminal must not be."""
    try:
        mode = os.stat(p).st_mode
    except OSError:
        return None
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a file"


class Outputs:
    """Staging for a command's outputs: each is written to a temporary file beside its place, and
    they all replace their targets only when the command completes; on any failure or
    interruption the temporary files are removed and nothing is written.

    Use as a context manager; :meth:`stage` gives the temporary path to write to.
    """

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []

    def stage(self, path: str) -> Path:
        """The temporary path (same extension) to write ``path`` to."""
        p = Path(path)
        tmp = p.with_name(f".{p.stem}.{secrets.token_hex(4)}.part{p.suffix}")
        self._staged.append((tmp, p))
        return tmp

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            try:
                for tmp, final in self._staged:
                    os.replace(tmp, final)
            except OSError as e:
                self.discard()
                raise OutputError(self._in_user_terms(e)) from None
            return False
        self.discard()
        if isinstance(exc, OSError) or (isinstance(exc, Exception) and self._names_a_stage(exc)):
            raise OutputError(self._in_user_terms(exc)) from None
        return False

    def _names_a_stage(self, exc: BaseException) -> bool:
        text = str(exc)
        return any(tmp.name in text for tmp, _ in self._staged)

    def _in_user_terms(self, exc: BaseException) -> str:
        """The failure, naming the user's path in place of its temporary file (a disk that
        fills up fails on the temporary file, which the user never asked for)."""
        if isinstance(exc, OSError):
            final = next((f for t, f in self._staged if exc.filename in (str(t), t)), None)
            final = final or (self._staged[-1][1] if self._staged else None)
            return f"{final}: cannot write: {exc.strerror or exc}; nothing written"
        text = " ".join(str(exc).split())
        for tmp, final in self._staged:
            text = text.replace(str(tmp), str(final)).replace(tmp.name, final.name)
        return text

    def discard(self) -> None:
        """Remove every temporary file written so far."""
        for tmp, _ in self._staged:
            try:
                tmp.unlink()
            except OSError:
                pass

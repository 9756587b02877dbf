"""The ``crashrecon`` command line: simulate, reconstruct, uncertainty, validate, render.

Bad input of any kind ends with one line on stderr naming the file or flag and the field, exit
status 2, and nothing written. Each command is a module of ``crashrecon.commands``; this one
builds the parser from them and turns what goes wrong into that one line and an exit status.
"""

from __future__ import annotations

import argparse
import os
import sys

from sim.scenario import ScenarioError
from sim.world import SimulationError

from .commands import COMMANDS
from .commands.common import EXIT_BAD_INPUT, UsageError, parse_wheels
from .interrupts import Terminated, handling_signals
from .outputs import OutputError, printable

__all__ = ["EXIT_BAD_INPUT", "UsageError", "build_parser", "main", "parse_wheels"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with all subcommands."""
    ap = argparse.ArgumentParser(prog="crashrecon", description="Reconstruct two-car collisions with a second impact.",
                                 allow_abbrev=False)
    from .provenance import software_version  # noqa: PLC0415

    ap.add_argument("--version", action="version", version=f"crashrecon {software_version()}")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return ap


class _QuietStdout:
    """stdout that goes quiet once its reader has gone (``| head -1``): the command carries on
    and writes its files, it just prints no more."""

    def __init__(self, stream):
        self._stream, self._closed = stream, False

    def write(self, text: str) -> int:
        if not self._closed:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._close()
        return len(text)

    def flush(self) -> None:
        if not self._closed:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._close()

    def _close(self) -> None:
        self._closed = True
        # Python would otherwise report the broken pipe again when it flushes at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, self._stream.fileno())

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _quiet_stdout() -> None:
    """Put a ``_QuietStdout`` in front of stdout where it is a real stream (not one a test
    captures without a file descriptor)."""
    stdout = sys.stdout
    if not isinstance(stdout, _QuietStdout) and hasattr(stdout, "fileno"):
        try:
            stdout.fileno()
            sys.stdout = _QuietStdout(stdout)
        except (OSError, ValueError):
            pass


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    args = build_parser().parse_args(argv)
    from .provenance import record_command  # noqa: PLC0415

    record_command(argv)
    stdout = sys.stdout
    _quiet_stdout()
    try:
        with handling_signals():
            return _run(args)
    except KeyboardInterrupt:
        print(f"crashrecon {args.command}: interrupted; nothing written", file=sys.stderr)
        return 130
    except Terminated:
        print(f"crashrecon {args.command}: terminated; nothing written", file=sys.stderr)
        return 143
    finally:
        if isinstance(sys.stdout, _QuietStdout):
            sys.stdout.flush()
            sys.stdout = stdout


def _run(args) -> int:
    """The command's exit status; a refusal of its input is one line on stderr and status 2."""
    try:
        return args.func(args)
    except (ScenarioError, SimulationError, UsageError, OutputError) as e:
        print(f"crashrecon {args.command}: error: {printable(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as e:  # the one-line promise holds for anything the checks missed, too
        from render import RenderError  # noqa: PLC0415

        from .engine import EngineError  # noqa: PLC0415 - a cluster that cannot start or be reached
        if isinstance(e, (RenderError, EngineError)):
            print(f"crashrecon {args.command}: error: {printable(str(e))}", file=sys.stderr)
            return EXIT_BAD_INPUT
        raise


if __name__ == "__main__":
    sys.exit(main())

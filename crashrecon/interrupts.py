"""Ctrl-C and SIGTERM that always reach the command, wherever the main thread is.

Python runs a signal's handler in the main thread at its next bytecode, and the handler's
exception (``KeyboardInterrupt``, or :class:`Terminated` for SIGTERM) is raised there. When
that bytecode belongs to a finalizer (``__del__``, a weakref callback, which the garbage
collector runs at any moment: Dask's futures have them by the thousand while a study runs),
Python cannot raise it and only reports it as "Exception ignored" on stderr: the signal is
lost and the command goes on to the end. :func:`handling_signals` catches such a lost
interrupt and delivers it again, to the code the finalizer interrupted, without a word.
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading


class Terminated(BaseException):
    """SIGTERM, raised where the program is so that staged outputs are removed on the way out."""


_INTERRUPTS = (KeyboardInterrupt, Terminated)


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


REDELIVER_DELAY_S = 0.02
"""How long after a lost interrupt it is sent again: long enough for the main thread to have
left the hook that saw it (an interrupt raised inside the hook would be lost too)."""


def _send_again(signum: int, pending: list) -> None:
    # from another thread: the main thread runs the signal's handler when it is out of the hook
    timer = threading.Timer(REDELIVER_DELAY_S, _thread.interrupt_main, args=(signum,))
    timer.daemon = True
    pending.append(timer)
    timer.start()


def _redeliver_lost(previous_hook, pending: list):
    """An unraisable-exception hook that sends a lost interrupt again and passes on the rest."""

    def hook(unraisable) -> None:
        if unraisable.exc_type is None or not issubclass(unraisable.exc_type, _INTERRUPTS):
            previous_hook(unraisable)
            return
        signum = signal.SIGTERM if issubclass(unraisable.exc_type, Terminated) else signal.SIGINT
        while True:
            try:
                _send_again(signum, pending)
                return
            except _INTERRUPTS:  # a second signal while this one is being sent again
                continue

    return hook


@contextlib.contextmanager
def handling_signals():
    """While inside: SIGTERM raises :class:`Terminated`, Ctrl-C ``KeyboardInterrupt`` (Python's
    own handler; a Ctrl-C ignored when the program started stays ignored), and neither is lost
    in a finalizer. Only from the main thread; elsewhere it changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous_term = signal.signal(signal.SIGTERM, _on_sigterm)
    previous_hook = sys.unraisablehook
    pending: list[threading.Timer] = []
    sys.unraisablehook = _redeliver_lost(previous_hook, pending)
    try:
        yield
    finally:
        for timer in pending:  # the command has ended: nothing is sent again after it
            timer.cancel()
        sys.unraisablehook = previous_hook
        signal.signal(signal.SIGTERM, previous_term)

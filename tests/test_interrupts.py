"""A signal whose handler runs inside a finalizer is not lost (crashrecon.interrupts)."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# the signal arrives while a finalizer runs: its handler runs there, and Python can only report
# the exception it raises ("Exception ignored in ...") and go on
SCRIPT = """
import os, signal, sys, time
from crashrecon.interrupts import Terminated, handling_signals

class SignalInFinalizer:
    def __del__(self):
        os.kill(os.getpid(), signal.{sig})
        for _ in range(10000):  # the handler runs at one of these bytecodes, inside __del__
            pass

def work():
    SignalInFinalizer()  # finalized at once
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        pass
    return "lost"

signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGTERM, lambda s, f: (_ for _ in ()).throw(Terminated()))
try:
    if {guarded}:
        with handling_signals():
            print(work())
    else:
        print(work())
except (KeyboardInterrupt, Terminated) as e:
    print("delivered", type(e).__name__)
"""


def run(sig: str, guarded: bool) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SCRIPT.format(sig=sig, guarded=guarded)], capture_output=True,
                          text=True, cwd=ROOT, timeout=60)


@pytest.mark.parametrize("sig,name", [("SIGINT", "KeyboardInterrupt"), ("SIGTERM", "Terminated")])
def test_a_signal_raised_inside_a_finalizer_still_reaches_the_command(sig, name):
    out = run(sig, guarded=True)
    assert out.stdout.split() == ["delivered", name] and out.stderr == "", out.stderr


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_without_the_guard_the_same_signal_is_lost(sig):
    # the case above is a real one: unguarded, Python drops the interrupt and the work goes on
    out = run(sig, guarded=False)
    assert out.stdout.split() == ["lost"] and "Exception ignored" in out.stderr

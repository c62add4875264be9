"""Test helper: a run crashed part-way, as by Ctrl-C or a killed job, to test what its checkpoint holds."""

import pytest


def crash_after_convections(monkeypatch, n, run):
    """Call `run` with the (n+1)-th wake convection raising KeyboardInterrupt, as a crash would."""
    from aeroharvest import aero

    calls = {"n": 0}
    orig = aero.Aerodynamics.convect

    def crash(self, dt):
        calls["n"] += 1
        if calls["n"] > n:
            raise KeyboardInterrupt
        orig(self, dt)

    monkeypatch.setattr(aero.Aerodynamics, "convect", crash)
    with pytest.raises(KeyboardInterrupt):
        run()
    monkeypatch.setattr(aero.Aerodynamics, "convect", orig)


def deaf_and_idle(ready=None):
    """A pool worker that records SIGTERM and then waits without CPU for ever, as a worker blocked on
    the pool's queue lock does (the lock of a worker terminated while it read the queue). ``ready``:
    a file made once the handler is in place."""
    import signal
    import threading
    from pathlib import Path

    signal.signal(signal.SIGTERM, lambda *a: None)
    if ready is not None:
        Path(ready).touch()
    threading.Event().wait()


def terminate_self_at(p, at=3):
    """A point function for a thread pool: SIGTERM to this very process at point ``at``."""
    import os
    import signal
    import time

    if p == at:
        os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(0.05)
    return p


def bar_then_sleep(_=None):
    """A pool worker that draws a (hidden) tqdm bar, as a run does, then computes for a long time."""
    import time

    from tqdm import tqdm

    with tqdm(total=1, disable=True):
        pass
    tqdm.get_lock()
    time.sleep(60)


def checkpoint_at_signal(path, seconds=1.5):
    """A pool point that, like a checkpointed run, takes its first SIGINT or SIGTERM to write its
    "checkpoint" (``seconds`` of CPU), and is cut short by a second; ``path=None`` returns at once.
    A (path, seconds) pair is taken as the two arguments."""
    import signal
    import time
    from pathlib import Path

    if isinstance(path, tuple):
        path, seconds = path
    if path is None:
        return
    got = []

    def handle(signum, frame):
        got.append(signum)
        if len(got) > 1:
            raise SystemExit(f"cut short by a second signal: {got}")

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handle)
    Path(f"{path}.ready").touch()  # the handlers are in place
    while not got:  # computing
        sum(range(1000))
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:  # writing the checkpoint
        sum(range(1000))
    Path(path).write_text(f"written after {got}")
    raise KeyboardInterrupt if got[0] == signal.SIGINT else SystemExit(143)


def ctrl_c_at_call(real, n):
    """``real`` wrapped to raise KeyboardInterrupt (a Ctrl-C) at its ``n``-th call, e.g. fig8's
    flutter_speed at its fourth (the reference, then two mode families a spacing: the second spacing);
    ``wrapper.calls["n"]`` counts the calls (set it to start again)."""
    calls = {"n": 0}

    def wrapper(*a, **k):
        calls["n"] += 1
        if calls["n"] == n:
            raise KeyboardInterrupt
        return real(*a, **k)

    wrapper.calls = calls
    return wrapper

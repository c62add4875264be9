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

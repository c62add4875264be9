"""The paper's post-flutter case, end to end: `aeroharvest run` on the default case (two harvesters,
vertical, d/b = 1, U = 8.7 m/s, N = 30, 13,700 steps, started anti-phase at h = ±20 mm; the far
wake merged beyond 40 chords, as the command does) against MODEL.md's reference limit cycle and
the paper's 63.049 mW (Roccia et al. 2020, §5.2). 45–65 s on two cores."""

from __future__ import annotations

import json

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import analysis as an
from aeroharvest import cli

PAPER_POWER_W = 63.049e-3  # paper §5.2: the maximum of the d/b = 1 power curve, at 8.7 m/s


@pytest.mark.slow
def test_default_run_gives_the_papers_limit_cycle(tmp_path, capsys):
    assert cli.main(["run", "--out", str(tmp_path), "--no-plot", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["status"] == "completed" and summary["steps_completed"] == 13_700
    assert summary["steady_state_detected"]
    ds = ah.Result.load(summary["result"]).ds
    t = ds["time"].values
    last8 = t >= t[-1] - 8.0
    R = ah.Harvester.erturk2010().R
    V = ds["V"].values[last8]
    theta = np.degrees(ds["theta"].values[last8])
    # MODEL.md (an independent implementation of the same choices): a mirror-symmetric limit
    # cycle with pitch amplitude 17° and voltage amplitude 113 V (peak values), and 62.9 mW mean
    # power per harvester over the last 8 s (the plain mean of the samples), each to its digits.
    np.testing.assert_allclose(np.abs(theta).max(axis=0), 17.0, atol=0.5)
    np.testing.assert_allclose(np.abs(V).max(axis=0), 113.0, atol=0.5)
    np.testing.assert_allclose((V**2 / R).mean(axis=0), 62.9e-3, atol=0.05e-3)
    # The paper, to MODEL.md's 0.3 %: the command's mean power (whole cycles of the detected
    # steady window) and the plain mean of the last 8 s.
    np.testing.assert_allclose(summary["mean_power_W"], PAPER_POWER_W, rtol=3e-3)
    np.testing.assert_allclose((V**2 / R).mean(axis=0), PAPER_POWER_W, rtol=3e-3)
    # Mirror symmetry about the midline (plate 1 is plate 0 reflected): equal power, θ₁ = −θ₀.
    p = summary["mean_power_W"]
    assert p[0] == pytest.approx(p[1], rel=1e-4)
    assert max(an.symmetry_defect(ds).values()) < 1e-3

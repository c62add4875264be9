"""The paper's harvester and the simulator's defaults, pinned to MODEL.md (not to the code)."""

import aeroharvest as ah
import pytest

# MODEL.md, "Parameters (Table 2 of the paper, plus what it omits)", SI per unit span.
TABLE2 = {
    "m": 1.7799, "m_f": 2.8425, "I_p": 7.06445e-3, "b": 0.125, "a": -0.5, "x_theta": 0.260,
    "span": 0.5, "k_h": 4.6808e3, "k_theta": 1.67540, "d_h": 0.9611, "d_theta": 1.32504e-2,
    "lam": 1.55e-3, "C_eq": 120e-9, "R": 100e3,
}


def test_erturk_harvester_is_table_2():
    h = ah.Harvester.erturk2010()
    for name, value in TABLE2.items():
        assert getattr(h, name) == value, name
    assert h.chord == 0.25 and h.rc_time == pytest.approx(100e3 * 120e-9, rel=1e-15)


@pytest.mark.parametrize("panels, speed", [(30, 8.7), (10, 12.0)])
def test_default_step_core_and_density_are_models(panels, speed):
    # MODEL.md: Δt = Δx/U∞ (a shed vortex travels one element per step), Krasny core δ = Δx for
    # the wake, none on the plate, ρ = 1.225 kg/m³.
    r = ah.simulate(ah.single(ah.Harvester.erturk2010()), speed, 2, panels=panels)
    dx = 0.25 / panels
    assert r.case["dt"] == pytest.approx(dx / speed, rel=1e-15)
    assert r.case["delta"] == pytest.approx(dx, rel=1e-15)
    assert r.case["delta_plate"] == 0.0 and r.case["rho"] == 1.225

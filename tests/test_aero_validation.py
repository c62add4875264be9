"""The UVLM against analytic aerodynamics: thin-airfoil theory, Wagner, Theodorsen, Kelvin."""

import aeroharvest as ah
import numpy as np
import pytest
from theory import harmonic_fit, jones_wagner, theodorsen_lift, theodorsen_moment

H = ah.Harvester.erturk2010()
B, RHO, U = H.b, 1.225, 10.0


def fixed_angle(alpha):
    return lambda t: np.array([[0.0, alpha, 0.0, 0.0]])


def test_steady_lift_tends_to_thin_airfoil_value():
    alpha, n = np.radians(2.0), 10
    steps = 2000  # 400 semichords
    r = ah.simulate_motion(ah.single(H), U, steps, fixed_angle(alpha), panels=n, rho=RHO)
    lift = r["lift"].values[:, 0]
    s = U * r["time"].values / B
    l_thin = 2 * np.pi * alpha * 0.5 * RHO * U**2 * (2 * B)
    # The starting vortex's downwash decays like 1/s; extrapolate L(s) = L∞ + A/s over the far tail.
    tail = s > 200
    coef = np.polyfit(1.0 / s[tail], lift[tail], 1)
    assert coef[1] == pytest.approx(l_thin, rel=5e-3)
    assert lift[-1] == pytest.approx(l_thin, rel=5e-3)


def test_step_change_of_angle_follows_wagner():
    alpha = np.radians(1.0)
    r = ah.simulate_motion(ah.single(H), U, 320, fixed_angle(alpha), panels=30, rho=RHO)
    s = U * r["time"].values / B
    ratio = r["lift"].values[:, 0] / (2 * np.pi * alpha * 0.5 * RHO * U**2 * 2 * B)
    window = (s >= 1) & (s <= 20)
    dev = np.abs(ratio[window] - jones_wagner(s[window]))
    assert dev.max() < 0.02, dev.max()


def harmonic_case(k, kind, cycles=3, load="lift", h=H):
    w = k * U / B
    period = 2 * np.pi / w
    dt = 2 * B / 30 / U
    steps = int(cycles * period / dt)
    th0 = np.radians(1.0) if kind == "pitch" else 0.0
    h0 = 0.02 * B if kind == "plunge" else 0.0

    def motion(t):
        return np.array([[h0 * np.sin(w * t), th0 * np.sin(w * t), h0 * w * np.cos(w * t), th0 * w * np.cos(w * t)]])

    r = ah.simulate_motion(ah.single(h), U, steps, motion, panels=30, rho=RHO)
    t, values = r["time"].values, r[load].values[:, 0]
    last = t >= t[-1] - period
    got = harmonic_fit(t[last], values[last], w)
    # sin ωt = Re(−i e^{iωt})
    theory = theodorsen_lift if load == "lift" else theodorsen_moment
    want = theory(k, U, B, RHO, h.a, -1j * h0, -1j * th0)
    return abs(got) / abs(want) - 1.0, np.degrees(np.angle(got / want))


@pytest.mark.parametrize("kind", ["pitch", "plunge"])
@pytest.mark.parametrize("k,amp_tol", [(0.3, 0.02), (0.5, 0.03)])
def test_harmonic_motion_matches_theodorsen(k, amp_tol, kind):
    amp, phase = harmonic_case(k, kind)
    assert abs(amp) < amp_tol, amp
    assert abs(phase) < 1.0, phase  # measured 0.2–0.4°


@pytest.mark.parametrize("kind,amp_tol,phase_tol", [("pitch", 0.02, 2.0), ("plunge", 0.04, 3.5)])
def test_harmonic_moment_about_the_quarter_chord_matches_theodorsen(kind, amp_tol, phase_tol):
    # About a = −1/2 the moment is purely non-circulatory in Theodorsen's theory: it checks the
    # moment's sign, the Φ-rate term and that forces act at the vortex points. Measured (N = 30):
    # pitch −1.0 % / −1.2°, plunge −3.2 % / −2.7° at k = 0.5.
    amp, phase = harmonic_case(0.5, kind, load="moment")
    assert abs(amp) < amp_tol, amp
    assert abs(phase) < phase_tol, phase


@pytest.mark.parametrize("a,amp_tol", [(0.0, 0.01), (-0.3, 0.05)])
@pytest.mark.parametrize("kind", ["pitch", "plunge"])
def test_harmonic_moment_about_other_pivots_matches_theodorsen(a, amp_tol, kind):
    # Away from the quarter chord the circulatory moment 2πρUb²(a + ½) C(k)(...) enters: this checks
    # it, and that the pitch axis moves with H.a. Measured (N = 30, k = 0.5): mid-chord pitch −0.4 % /
    # 1.0°, plunge −0.5 % / 1.2°; a = −0.3 pitch −2.1 % / 0.0°, plunge −3.7 % / 0.5° (the moment there is
    # a small difference of its two parts, so the lattice's error of first order in 1/N weighs more,
    # as about the quarter chord).
    amp, phase = harmonic_case(0.5, kind, load="moment", h=H.replace(a=a))
    assert abs(amp) < amp_tol, amp
    assert abs(phase) < 1.5, phase


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["pitch", "plunge"])
def test_harmonic_motion_matches_theodorsen_low_frequency(kind):
    amp, phase = harmonic_case(0.1, kind)
    assert abs(amp) < 0.02, amp
    assert abs(phase) < 2.0, phase


def test_kelvin_total_circulation_of_each_plate_is_conserved():
    layout = ah.vertical(H, 2, H.b)
    r = ah.simulate(layout, 9.0, 300, panels=20, q0=[[0.01, 0.05, 0.0], [-0.01, 0.0, 0.0]])
    bound, wake = r["bound_circulation"].values, r["wake_circulation"].values
    scale = np.abs(bound).max()
    assert scale > 0
    assert np.abs(bound + wake).max() < 1e-12 * scale

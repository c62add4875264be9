"""Tests of aeroharvest.analysis on signals whose answers are known in closed form."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr
from aeroharvest import analysis as an
from hypothesis import assume, given, settings
from hypothesis import strategies as st

TWO_PI = 2.0 * np.pi


def growing(sigma, f, t, amp=1.0, phase=0.3, offset=0.0):
    return offset + amp * np.exp(sigma * t) * np.sin(TWO_PI * f * t + phase)


def synthetic_ds(t, theta, V, R=(100e3, 100e3), thetadot=None, h=None, with_power=False, speed=8.7):
    """A Dataset following the Result schema (only the variables the analysis reads)."""
    theta = np.asarray(theta)
    V = np.asarray(V)
    k = theta.shape[1]
    if thetadot is None:
        thetadot = np.gradient(theta, t, axis=0)
    h = np.zeros_like(theta) if h is None else h
    R = np.asarray(R, dtype=float)
    hv = {"b": 0.125, "a": -0.5}
    case = {
        "speed": speed,
        "panels": 30,
        "steps": t.size - 1,
        "layout": {
            "positions": [[0.0, ((k - 1) / 2 - i) * 0.125] for i in range(k)],
            "harvesters": [dict(hv, R=float(R[i])) for i in range(k)],
        },
    }
    dims = ("time", "harvester")
    data = {
        "h": (dims, h, {"units": "m"}),
        "theta": (dims, theta, {"units": "rad"}),
        "thetadot": (dims, thetadot, {"units": "rad/s"}),
        "V": (dims, V, {"units": "V"}),
    }
    if with_power:
        data["power"] = (dims, V**2 / R[None, :], {"units": "W"})
    return xr.Dataset(
        data,
        coords={"time": ("time", t, {"units": "s"}), "harvester": np.arange(k)},
        attrs={"case": json.dumps(case), "status": "completed", "steps_completed": t.size - 1},
    )


# ------------------------------------------------------------------------------------------------
# growth rate and envelope


@pytest.mark.parametrize("sigma", [0.03, -0.04, 0.01, 0.5, -0.8])
def test_growth_rate_of_exponential_envelope_with_start_transient(sigma):
    dt = 1e-3
    t = np.arange(0.0, 20.0, dt)
    # a fast-decaying start transient at another frequency, to be skipped by the window
    x = growing(sigma, 5.13, t) + 0.8 * np.exp(-3.0 * t) * np.sin(TWO_PI * 17.0 * t)
    g = an.growth_rate(x, t, window=(5.0, 20.0))
    assert g.sigma == pytest.approx(sigma, abs=2e-4)
    assert g.n > 100
    assert g.window[0] >= 5.0 and g.window[1] <= 20.0
    # including the transient spoils the fit (the test can fail)
    g_all = an.growth_rate(x, t, window=(0.0, 3.0))
    assert abs(g_all.sigma - sigma) > 1e-3


def test_growth_rate_ignores_static_offset_and_hilbert_agrees():
    t = np.arange(0.0, 12.0, 5e-4)
    x = growing(0.02, 4.0, t, amp=1e-3, offset=5e-3)  # offset larger than the oscillation
    g = an.growth_rate(x, t, window=(2.0, 12.0))
    assert g.sigma == pytest.approx(0.02, abs=1e-4)
    gh = an.growth_rate(x - 5e-3, t, window=(2.0, 10.0), method="hilbert")
    assert gh.sigma == pytest.approx(0.02, abs=1e-3)


def test_growth_rate_stderr_covers_the_error_with_noise():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 30.0, 1e-3)
    x = growing(0.03, 5.0, t) + rng.normal(0.0, 2e-3, t.size)
    # noise adds spurious extrema: smooth first, as a user would (a moving average of 11 samples)
    xs = np.convolve(x, np.ones(11) / 11, mode="same")
    g = an.growth_rate(xs[20:-20], t[20:-20], window=(3.0, 29.0))
    assert g.stderr > 0.0
    assert abs(g.sigma - 0.03) < max(5 * g.stderr, 1e-3)


@settings(max_examples=30, deadline=None)
@given(
    sigma=st.floats(-0.5, 0.5),
    f=st.floats(2.0, 10.0),
    phase=st.floats(0.0, TWO_PI),
)
def test_growth_rate_property(sigma, f, phase):
    t = np.arange(0.0, 8.0, 1e-3)
    x = growing(sigma, f, t, phase=phase)
    assert an.growth_rate(x, t, window=(1.0, 8.0)).sigma == pytest.approx(sigma, abs=5e-4)


@pytest.mark.parametrize("method,tol", [("hilbert", 2e-2), ("peaks", 1e-2)])
def test_envelope_of_growing_sinusoid(method, tol):
    t = np.arange(0.0, 10.0, 1e-3)
    x = growing(0.1, 5.0, t, amp=2.0)
    env = an.envelope(x, t, method=method)
    inner = (t > 1.0) & (t < 9.0)
    # hilbert: end effects of the periodic extension (the signal grows 2.7x) decay slowly inwards;
    # peaks: the half peak-to-peak lags the envelope by a quarter period, a relative bias of σT/4
    assert np.max(np.abs(env[inner] / (2.0 * np.exp(0.1 * t[inner])) - 1.0)) < tol


def test_growth_rate_bad_input():
    t = np.arange(0.0, 1.0, 0.01)
    with pytest.raises(ValueError, match="window"):
        an.growth_rate(np.sin(TWO_PI * t), t, window=(0.5, 0.2))
    with pytest.raises(ValueError, match="t must"):
        an.growth_rate(np.sin(TWO_PI * t), t[::-1])
    with pytest.raises(ValueError, match="cycle amplitudes"):
        an.growth_rate(np.sin(TWO_PI * t), t, window=(0.0, 0.3))
    with pytest.raises(ValueError, match="method"):
        an.growth_rate(np.sin(TWO_PI * t), t, method="fft")


# ------------------------------------------------------------------------------------------------
# steady state


def test_steady_state_of_saturating_signal():
    t = np.arange(0.0, 30.0, 1e-3)
    env = np.tanh(t / 3.0)
    x = env * np.sin(TWO_PI * 5.0 * t)
    w = an.steady_state(x, t, rtol=0.01)
    assert w is not None
    t0, t1 = w
    assert t1 == t[-1]
    # inside the window the envelope is within 2 rtol of its final value, and it was not before
    # a few cycles earlier: 1 - tanh(t0/3) < 0.02 <=> t0 > 3 atanh(0.98) = 6.9 s
    assert 1.0 - np.tanh(t0 / 3.0) < 0.021
    assert t0 < 12.0


def test_steady_state_with_strong_harmonic_and_noise():
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 30.0, 1e-3)
    env = np.tanh(t / 3.0)
    w = TWO_PI * 4.0
    # extra local extrema every cycle (2nd harmonic) and noise: cycles are still counted once
    x = env * (np.sin(w * t) + 0.6 * np.sin(2 * w * t + 0.5)) + rng.normal(0, 2e-3, t.size)
    w_ = an.steady_state(x, t, rtol=0.01)
    assert w_ is not None and 6.0 < w_[0] < 14.0
    up = an.up_crossings(x, t)
    assert up.size == pytest.approx(4.0 * 30.0, abs=4)


def test_steady_state_none_while_growing_or_decaying():
    t = np.arange(0.0, 30.0, 1e-3)
    assert an.steady_state(growing(0.05, 5.0, t), t, rtol=0.01) is None
    assert an.steady_state(growing(-0.05, 5.0, t), t, rtol=0.01) is None
    # too short to hold `cycles` cycles
    assert an.steady_state(np.sin(TWO_PI * 5 * t[:1500]), t[:1500], cycles=10) is None


def test_steady_state_period_doubled_orbit_needs_blocks():
    t = np.arange(0.0, 20.0, 1e-3)
    x = np.sin(TWO_PI * 4.0 * t) + 0.4 * np.sin(TWO_PI * 2.0 * t + 0.3)
    # cycle amplitudes alternate: one cycle at a time it never looks settled, two at a time it does
    assert an.steady_state(x, t, rtol=0.01, block=1) is None
    w = an.steady_state(x, t, rtol=0.01, block=2)
    assert w is not None and w[0] < 1.0
    assert an.steady_state(x, t, rtol=0.01) == w  # the default tries blocks of 1 to 4 cycles
    # a growing period-doubled orbit is still not steady with any block
    assert an.steady_state(x * np.exp(0.05 * t), t, rtol=0.01) is None


# ------------------------------------------------------------------------------------------------
# spectrum


def test_spectrum_frequencies_amplitudes_and_sidebands():
    dt = 1e-3
    t = np.arange(0.0, 10.0, dt)
    f0 = 5.137  # off-bin (bin 0.1 Hz)
    x = 2.0 * np.sin(TWO_PI * f0 * t) + 0.3 * np.sin(TWO_PI * 2 * f0 * t + 1.0) + 0.2 * np.cos(TWO_PI * 1.5 * f0 * t)
    x += 0.7  # mean removed by detrend
    s = an.spectrum(x, t)
    assert s.resolution == pytest.approx(0.1, rel=1e-3)
    assert s.dominant_frequency() == pytest.approx(f0, abs=1e-3 * s.resolution)
    sb = s.sidebands(min_rel=0.05)
    ratios = [r for r, _, _ in sb]
    assert ratios == pytest.approx([1.5, 2.0], abs=1e-3)
    rel = [a for _, a, _ in sb]
    assert rel == pytest.approx([0.1, 0.15], rel=1e-2)
    pk = s.peaks(0.05)
    assert pk[0].amplitude == pytest.approx(2.0, rel=1e-3)


def test_spectrum_parabolic_interpolation_alone_is_a_fraction_of_a_bin():
    t = np.arange(0.0, 4.0, 1e-3)
    for f in (3.11, 3.17, 3.23):
        s = an.spectrum(np.sin(TWO_PI * f * t), t, pad=1)
        p = s.peaks(0.5, polish=False)[0]
        assert abs(p.frequency - f) < 0.05 * s.resolution
        # the raw Hann spectrum loses up to 15 % at mid-bin; the log-parabola's vertex is within 4 %
        assert p.amplitude == pytest.approx(1.0, rel=4e-2)
        assert abs(p.amplitude - 1.0) <= abs(s.amplitude.max() - 1.0) + 1e-12


def test_spectrum_boxcar_on_bin_is_exact_and_bad_input():
    t = np.arange(0.0, 2.0, 1e-2)
    s = an.spectrum(3.0 * np.sin(TWO_PI * 5.0 * t), t, taper="boxcar", pad=1)
    i = np.argmax(s.amplitude)
    assert s.frequency[i] == pytest.approx(5.0)
    assert s.amplitude[i] == pytest.approx(3.0, rel=1e-9)
    tt = t.copy()
    tt[5] += 3e-3
    with pytest.raises(ValueError, match="uniformly"):
        an.spectrum(np.sin(tt), tt)
    with pytest.raises(ValueError, match="pad"):
        an.spectrum(np.sin(t), t, pad=0)


# ------------------------------------------------------------------------------------------------
# ellipse fit


def ellipse_points(c, a, b, phi, s):
    R = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    p = R @ np.vstack([a * np.cos(s), b * np.sin(s)])
    return c[0] + p[0], c[1] + p[1]


@pytest.mark.parametrize(
    "c,a,b,phi",
    [((1.0, -2.0), 3.0, 0.5, 0.6), ((0.0, 0.0), 1.0, 0.8, -1.2), ((1e-3, 0.0), 0.3, 0.2, 0.0)],
)
def test_fit_ellipse_noisy_points(c, a, b, phi):
    rng = np.random.default_rng(7)
    s = rng.uniform(0, TWO_PI, 400)
    x, y = ellipse_points(c, a, b, phi, s)
    noise = 0.005 * b
    e = an.fit_ellipse(x + rng.normal(0, noise, s.size), y + rng.normal(0, noise, s.size))
    assert e.centre == pytest.approx(c, abs=3 * noise)
    assert e.semi_axes == pytest.approx((a, b), rel=5e-3)
    if phi != 0.0:
        assert e.angle == pytest.approx(phi, abs=5e-3)
    else:
        assert abs(np.sin(e.angle)) < 5e-3
    half_width = np.sqrt(a**2 * np.cos(phi) ** 2 + b**2 * np.sin(phi) ** 2)
    assert e.half_width == pytest.approx(half_width, rel=5e-3)
    assert e.rms_residual < 0.05


def test_fit_ellipse_exact_on_an_arc_and_points_lie_on_it():
    s = np.linspace(0.2, 2.5, 30)  # a third of the ellipse
    x, y = ellipse_points((2.0, 1.0), 2.0, 1.0, 0.4, s)
    e = an.fit_ellipse(x, y)
    assert e.semi_axes == pytest.approx((2.0, 1.0), rel=1e-8)
    assert e.centre == pytest.approx((2.0, 1.0), abs=1e-8)
    pts = e.points(50)
    A, B, C, D, E, F = e.conic
    val = A * pts[:, 0] ** 2 + B * pts[:, 0] * pts[:, 1] + C * pts[:, 1] ** 2 + D * pts[:, 0] + E * pts[:, 1] + F
    assert np.max(np.abs(val)) < 1e-9


def test_lco_amplitude_of_badly_scaled_phase_portrait():
    # pitch LCO: θ = 0.3 rad, θ̇ = ωθ ≈ 32 rad/s, at a small offset
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0, 2000)
    w = TWO_PI * 5.13
    th = 0.01 + 0.3 * np.sin(w * t)
    thd = 0.3 * w * np.cos(w * t)
    amp = an.lco_amplitude(th + rng.normal(0, 1e-3, t.size), thd + rng.normal(0, 0.1, t.size))
    assert amp == pytest.approx(0.3, rel=2e-3)


def test_fit_ellipse_bad_input():
    with pytest.raises(ValueError, match="at least 6"):
        an.fit_ellipse([1, 2, 3], [1, 2, 3])
    with pytest.raises(ValueError, match="line|ellipse"):
        an.fit_ellipse(np.arange(10.0), np.zeros(10))
    with pytest.raises(ValueError, match="same length"):
        an.fit_ellipse(np.arange(10.0), np.zeros(9))


# ------------------------------------------------------------------------------------------------
# Dataset level


def test_mean_power_of_sinusoidal_voltage():
    t = np.arange(0.0, 10.0, 1e-3)
    w = TWO_PI * 5.0
    V0 = np.array([100.0, 60.0])
    R = (100e3, 50e3)
    V = V0[None, :] * np.sin(w * t[:, None] + np.array([0.0, 1.0]))
    theta = 0.2 * np.sin(w * t[:, None] + np.array([0.0, 1.0]))
    ds = synthetic_ds(t, theta, V, R=R)
    expected = V0**2 / (2 * np.asarray(R))
    mp = an.mean_power(ds, window=(2.03, 8.71))  # not whole cycles
    assert mp.per_harvester == pytest.approx(expected, rel=1e-4)
    assert mp.total == pytest.approx(expected.sum(), rel=1e-4)
    # whole-cycle trimming is what makes this accurate over a short window: without it, it is not
    short = an.mean_power(ds, window=(2.03, 2.41), whole_cycles=False).per_harvester
    assert np.max(np.abs(short / expected - 1)) > 1e-2
    short = an.mean_power(ds, window=(2.03, 2.41)).per_harvester
    assert short == pytest.approx(expected, rel=2e-3)


def test_mean_power_default_window_is_the_detected_steady_state():
    t = np.arange(0.0, 20.0, 1e-3)
    w = TWO_PI * 5.0
    env = np.tanh(t / 2.0)[:, None]
    theta = 0.2 * env * np.sin(w * t[:, None] + np.array([0.0, np.pi]))
    V = 100.0 * env * np.sin(w * t[:, None] + np.array([0.5, 0.5 + np.pi]))
    ds = synthetic_ds(t, theta, V, with_power=True)
    mp = an.mean_power(ds)
    assert mp.detected
    assert 4.0 < mp.window[0] < 10.0
    assert mp.per_harvester == pytest.approx(100.0**2 / 2e5, rel=5e-3)
    # falling back on the power variable alone gives the same
    ds2 = ds.drop_vars("V")
    assert an.mean_power(ds2, window=mp.window, whole_cycles=False).per_harvester == pytest.approx(
        mp.per_harvester, rel=2e-3
    )
    # a still-growing run: no steady state, last quarter used
    ds3 = synthetic_ds(t, 1e-3 * np.exp(0.2 * t)[:, None] * np.sin(w * t)[:, None] * np.ones((1, 2)), V)
    mp3 = an.mean_power(ds3)
    assert not mp3.detected
    assert mp3.window[0] == pytest.approx(15.0, abs=2e-3)


def test_lco_summary_numbers():
    t = np.arange(0.0, 12.0, 1e-3)
    f = 4.7
    w = TWO_PI * f
    A = np.array([0.25, 0.3])
    theta = A * np.sin(w * t[:, None])
    thetadot = A * w * np.cos(w * t[:, None])
    V = np.array([110.0, 90.0]) * np.sin(w * t[:, None] - 0.4)
    ds = synthetic_ds(t, theta, V, thetadot=thetadot)
    s = an.lco_summary(ds)
    assert s.steady and s.window[0] < 3.0
    assert s.amplitude == pytest.approx(A, rel=1e-4)
    assert s.amplitude_peak == pytest.approx(A, rel=1e-4)
    assert s.frequency == pytest.approx([f, f], abs=1e-4)
    assert s.voltage_amplitude == pytest.approx([110.0, 90.0], rel=1e-3)
    assert s.mean_power == pytest.approx(np.array([110.0, 90.0]) ** 2 / 2e5, rel=1e-3)
    assert s.speed == 8.7
    d = s.to_dict()
    assert d["amplitude_1"] == pytest.approx(0.3, rel=1e-4)
    with pytest.raises(ValueError, match="var"):
        an.lco_summary(ds, var="psi")


def test_truncated_run_uses_completed_steps_only():
    t = np.arange(0.0, 10.0, 1e-3)
    theta = 0.2 * np.sin(TWO_PI * 5 * t)[:, None] * np.ones((1, 2))
    V = 50.0 * np.sin(TWO_PI * 5 * t)[:, None] * np.ones((1, 2))
    theta[8000:] = np.nan
    V[8000:] = np.nan
    ds = synthetic_ds(t, theta, V)
    ds.attrs["steps_completed"] = 7999
    mp = an.mean_power(ds)
    assert np.all(np.isfinite(mp.per_harvester))
    assert mp.per_harvester == pytest.approx(50.0**2 / 2e5, rel=1e-3)


def test_exported_from_the_package():
    import aeroharvest as ah

    assert ah.analysis is an
    assert ah.plotting.summary is not None


# ------------------------------------------------------------------------------------------------
# mirror symmetry


def _lco(t, k, signs, phases=None):
    w = TWO_PI * 5.0
    phases = np.zeros(k) if phases is None else np.asarray(phases)
    return np.asarray(signs)[None, :] * np.sin(w * t[:, None] + phases[None, :])


def test_symmetry_defect_mirror_and_in_phase():
    t = np.arange(0.0, 4.0, 1e-3)
    h = 0.01 * _lco(t, 2, [1.0, -1.0])
    ds = synthetic_ds(t, h, 100 * h, h=h)
    assert an.symmetry_defect(ds, "h")[(0, 1)] == pytest.approx(0.0, abs=1e-12)
    h2 = 0.01 * _lco(t, 2, [1.0, 1.0])
    ds2 = synthetic_ds(t, h2, 100 * h2, h=h2)
    assert an.symmetry_defect(ds2, "h")[(0, 1)] == pytest.approx(1.0, rel=1e-9)
    assert an.symmetry_defect(ds2, "theta")[(0, 1)] == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(ValueError, match="var"):
        an.symmetry_defect(ds, "psi")


def test_symmetry_trend_falls_when_the_flow_symmetrises():
    t = np.arange(0.0, 10.0, 1e-3)
    h = 0.01 * _lco(t, 2, [1.0, -1.0])
    h[:, 1] += 0.005 * np.exp(-0.5 * t) * np.sin(TWO_PI * 5.0 * t)  # asymmetric part dies out
    ds = synthetic_ds(t, h, 100 * h, h=h)
    tm, d = an.symmetry_trend(ds, "h", windows=5)
    assert tm == pytest.approx([1.0, 3.0, 5.0, 7.0, 9.0], abs=1e-3)
    assert np.all(np.diff(d[(0, 1)]) < 0)
    assert d[(0, 1)][-1] < 0.1 * d[(0, 1)][0]


def test_three_plates_middle_at_rest_and_departure_time():
    t = np.arange(0.0, 6.0, 1e-3)
    h = 0.01 * _lco(t, 3, [1.0, 0.0, -1.0])
    h[:, 1] = 1e-9 * np.exp(3.0 * t) * np.sin(TWO_PI * 5 * t)  # round-off grows out of the middle
    ds = synthetic_ds(t, h, 100 * h, h=h, R=(1e5, 1e5, 1e5))
    d = an.symmetry_defect(ds, "h", window=(0.0, 2.0))
    assert set(d) == {(0, 2), (1, 1)}
    assert d[(0, 2)] == pytest.approx(0.0, abs=1e-12)
    assert d[(1, 1)] < 1e-4
    # |h_mid| passes 1 % of the others' 10 mm amplitude when 1e-9 e^{3t} = 1e-4: t = ln(1e5)/3 = 3.84 s
    td = an.departure_time(h[:, 1], t, threshold=1e-4)
    assert td == pytest.approx(np.log(1e5) / 3.0, abs=0.1)
    assert an.departure_time(h[:, 0] * 0, t, 1e-4) is None


def _with_wake(ds, x0, y0, g0, x1, y1, g1):
    n = max(x0.size, x1.size) * 2
    wx = np.full((1, n), np.nan)
    wy, wg = wx.copy(), wx.copy()
    wp = np.full((1, n), -1)
    m0, m1 = x0.size, x1.size
    wx[0, :m0], wy[0, :m0], wg[0, :m0], wp[0, :m0] = x0, y0, g0, 0
    wx[0, m0:m0 + m1], wy[0, m0:m0 + m1], wg[0, m0:m0 + m1], wp[0, m0:m0 + m1] = x1, y1, g1, 1
    return ds.assign(
        wake_x=(("snapshot", "vortex"), wx), wake_y=(("snapshot", "vortex"), wy),
        wake_gamma=(("snapshot", "vortex"), wg), wake_plate=(("snapshot", "vortex"), wp),
    ).assign_coords(snapshot_step=("snapshot", [ds.sizes["time"] - 1]))


def test_wake_symmetry():
    t = np.arange(0.0, 1.0, 1e-3)
    h = 0.01 * _lco(t, 2, [1.0, -1.0])
    ds = synthetic_ds(t, h, 100 * h, h=h)
    x = np.linspace(0.2, 5.0, 300)
    y0 = 0.0625 + 0.02 * np.sin(3 * x)
    g0 = 0.01 * np.cos(3 * x)
    sym = _with_wake(ds, x, y0, g0, x, -y0, -g0)  # the midline is y = 0
    r = an.wake_symmetry(sym)[(0, 1)]
    assert r["distance"] == pytest.approx(0.0, abs=1e-12)
    assert r["circulation"] == pytest.approx(0.0, abs=1e-12)
    asym = _with_wake(ds, x, y0, g0, x, -y0 + 0.025, g0)  # shifted by 0.1 chord, same-sign Γ
    r = an.wake_symmetry(asym)[(0, 1)]
    assert r["distance"] == pytest.approx(0.1, rel=0.2)
    assert r["circulation"] == pytest.approx(1.0, rel=1e-6)
    assert an.wake_symmetry(asym, extent=1.0)[(0, 1)]["distance"] > 0


def test_symmetry_needs_a_mirror_symmetric_layout():
    t = np.arange(0.0, 1.0, 1e-3)
    h = 0.01 * _lco(t, 2, [1.0, -1.0])
    ds = synthetic_ds(t, h, 100 * h, h=h)
    case = json.loads(ds.attrs["case"])
    case["layout"]["positions"] = [[0.0, 0.0], [0.3, 0.2]]
    ds.attrs["case"] = json.dumps(case)
    with pytest.raises(ValueError, match="mirror"):
        an.symmetry_defect(ds)


# ------------------------------------------------------------------------------------------------
# bifurcation numbers


def test_hopf_speed_from_square_root_branch():
    u = np.array([7.0, 7.5, 7.9, 8.1, 8.3, 8.5, 9.0])
    a = np.where(u > 7.78, 12.0 * np.sqrt(np.clip(u - 7.78, 0, None)), 0.0)
    est = an.hopf_speed(u, a, points=4)
    assert est.speed == pytest.approx(7.78, abs=1e-9)
    assert est.slope == pytest.approx(144.0)
    # with noise the standard error covers the error
    rng = np.random.default_rng(2)
    an_ = a * (1 + rng.normal(0, 0.01, a.size))
    est = an.hopf_speed(u, an_, points=4)
    assert abs(est.speed - 7.78) < max(4 * est.stderr, 1e-3)
    assert an.hopf_speed([7.9, 8.1], [12 * 0.12**0.5, 12 * 0.32**0.5]).speed == pytest.approx(7.78)
    with pytest.raises(ValueError, match="does not grow"):
        an.hopf_speed(u[2:], a[2:][::-1])


def test_max_power_speed_parabolic():
    u = np.linspace(8.0, 9.6, 9)
    p = 63.049 - 40.0 * (u - 8.7) ** 2
    us, pm = an.max_power_speed(u, p)
    assert us == pytest.approx(8.7, abs=1e-9) and pm == pytest.approx(63.049)
    assert an.max_power_speed(u, u) == (9.6, 9.6)  # at an end: the sample itself


def test_mean_power_equal_for_mirror_image_harvesters():
    # V_1 = -V_0 with a growing envelope: one span of whole voltage cycles for both
    t = np.arange(0.0, 5.0, 1e-3)
    v = 100.0 * np.exp(0.3 * t) * np.sin(TWO_PI * 4.9 * t)
    V = np.column_stack([v, -v])
    ds = synthetic_ds(t, V / 500.0, V)
    mp = an.mean_power(ds, window=(3.23, 4.31))
    assert mp.per_harvester[0] == pytest.approx(mp.per_harvester[1], rel=1e-12)


def test_spectrum_ignores_the_trend_lobe():
    t = np.arange(0.0, 2.0, 1e-3)
    x = np.sin(TWO_PI * 5.0 * t) + 3.0 * t  # a strong drift in the window
    s = an.spectrum(x, t)
    assert s.dominant_frequency() == pytest.approx(5.0, abs=0.02)
    assert all(p.frequency >= 2 * s.resolution for p in s.peaks(0.0))


def test_bifurcation_data_from_summaries():
    t = np.arange(0.0, 6.0, 1e-3)
    w = TWO_PI * 5.0
    sums = []
    speeds = [8.9, 7.9, 8.1, 8.3, 8.5, 8.7]  # unsorted on purpose
    for u in speeds:
        a = 0.05 * np.sqrt(u - 7.78)
        v0 = 100.0 * (1.0 - (u - 8.7) ** 2)
        th = a * np.sin(w * t)[:, None] * np.array([1.0, -1.0])
        V = v0 * np.sin(w * t)[:, None] * np.array([1.0, -1.0])
        ds = synthetic_ds(t, th, V, thetadot=a * w * np.cos(w * t)[:, None] * np.array([1.0, -1.0]), speed=u)
        sums.append(an.lco_summary(ds))
    # Two runs below flutter, still decaying: not limit cycles, so they stay out of the Hopf fit.
    for u in (7.0, 7.5):
        th = 0.05 * np.exp(-0.5 * t)[:, None] * np.sin(w * t)[:, None] * np.array([1.0, -1.0])
        ds = synthetic_ds(t, th, 10 * th, speed=u)
        sums.append(an.lco_summary(ds))
        assert not sums[-1].steady and np.all(sums[-1].amplitude > 0)
    d = an.bifurcation_data(sums)
    assert list(d["speed"]) == sorted(speeds + [7.0, 7.5])
    assert d["amplitude"].shape == (8, 2)
    assert list(d["steady"]) == [False, False] + [True] * 6
    assert d["hopf"].speed == pytest.approx(7.78, abs=2e-3)
    us, pm = d["max_power"]
    assert us == pytest.approx(8.7, abs=0.02)
    assert pm == pytest.approx(100.0**2 / 2e5, rel=2e-3)


# ------------------------------------------------------------------------------------------------
# property tests


@settings(max_examples=40, deadline=None)
@given(
    cx=st.floats(-10, 10), cy=st.floats(-10, 10),
    a=st.floats(0.1, 10), ratio=st.floats(0.05, 1.0), phi=st.floats(-1.5, 1.5),
    s0=st.floats(0, TWO_PI), arc=st.floats(1.0, TWO_PI), sx=st.floats(1e-3, 1e3),
)
def test_fit_ellipse_exact_and_scale_covariant(cx, cy, a, ratio, phi, s0, arc, sx):
    b = a * ratio
    s = s0 + np.linspace(0.0, arc, 40)
    x, y = ellipse_points((cx, cy), a, b, phi, s)
    e = an.fit_ellipse(x, y)
    assert e.semi_axes == pytest.approx((a, b), rel=1e-5, abs=1e-6 * a)
    assert e.centre == pytest.approx((cx, cy), abs=1e-5 * a)
    hw = np.sqrt(a**2 * np.cos(phi) ** 2 + b**2 * np.sin(phi) ** 2)
    assert e.half_width == pytest.approx(hw, rel=1e-5)
    # stretching x by sx stretches the half-width by sx (the fit is covariant under axis scaling)
    e2 = an.fit_ellipse(sx * x, y)
    assert e2.half_width == pytest.approx(sx * hw, rel=1e-5)
    assert e2.half_height == pytest.approx(e.half_height, rel=1e-5)


@settings(max_examples=30, deadline=None)
@given(f=st.floats(1.0, 40.0), amp=st.floats(1e-3, 1e3), phase=st.floats(0, TWO_PI), dur=st.floats(2.0, 8.0))
def test_spectrum_recovers_any_sinusoid(f, amp, phase, dur):
    # with fewer cycles the negative-frequency image leaks into the peak (documented in spectrum())
    assume(f * dur >= 8.0)
    t = np.arange(0.0, dur, 2e-3)
    s = an.spectrum(amp * np.sin(TWO_PI * f * t + phase), t)
    pk = s.peaks(0.5)[0]
    assert pk.frequency == pytest.approx(f, abs=0.01 * s.resolution)
    assert pk.amplitude == pytest.approx(amp, rel=1e-3)


@pytest.mark.slow
def test_growth_rates_of_real_runs_bracket_the_paper_flutter_speed():
    """One harvester, N = 10, from h(0) = 1 mm (issue 3): the plunge envelope decays at 8.8 m/s and
    grows at 9.3 m/s; σ interpolated linearly to zero gives the flutter speed, which the paper puts at
    9.055 m/s for N = 10. About 20 s."""
    import aeroharvest as ah

    h = ah.Harvester.erturk2010()
    sig = []
    for u in (8.8, 9.3):
        ds = ah.simulate(ah.single(h), speed=u, steps=2000, panels=10, q0=[[1e-3, 0, 0]]).ds
        t, x = ds.time.values, ds.h.values[:, 0]
        g = an.growth_rate(x, t, window=(1.0, t[-1]))
        gh = an.growth_rate(x, t, window=(1.5, t[-1] - 0.5), method="hilbert")
        assert gh.sigma == pytest.approx(g.sigma, rel=0.05)
        sig.append(g.sigma)
    assert sig[0] < 0 < sig[1]
    u_f = 8.8 + 0.5 * (-sig[0]) / (sig[1] - sig[0])
    assert u_f == pytest.approx(9.055, rel=5e-3)


def test_too_short_windows_are_refused_not_misread():
    # 1.5 cycles of 5 Hz: the refined peak falls below 2/duration (it read 6.45 Hz, 29 % off).
    t = np.arange(0.0, 0.3, 1e-3)
    with pytest.raises(ValueError, match="fewer than two of its cycles"):
        an.dominant_frequency(np.sin(TWO_PI * 5.0 * t), t)
    t8 = np.arange(8) * 0.00287
    with pytest.raises(ValueError, match="fewer than two of its cycles"):
        an.dominant_frequency(np.sin(31.4 * t8 + 0.3), t8)
    # 2.25 cycles is enough for the spectrum's floor.
    t = np.arange(0.0, 0.45, 1e-3)
    assert an.dominant_frequency(np.sin(TWO_PI * 5.0 * t), t) == pytest.approx(5.0, rel=0.01)
    # An LCO summary over about one cycle says so, naming the window and the harvester.
    t = np.arange(0.0, 2.0, 1e-3)
    th = 0.2 * np.sin(TWO_PI * 5.0 * t)[:, None] * np.array([1.0, -1.0])
    ds = synthetic_ds(t, th, 100 * th)
    with pytest.raises(ValueError, match=r"window \(1.75, 2\) s holds fewer than two cycles of theta for harvester 0"):
        an.lco_summary(ds, window=(1.75, 2.0))
    assert an.lco_summary(ds, window=(1.0, 2.0)).frequency == pytest.approx([5.0, 5.0], rel=1e-3)


def test_window_options_are_checked_by_name():
    t = np.arange(0.0, 6.0, 1e-3)
    th = 0.2 * np.sin(TWO_PI * 5.0 * t)[:, None] * np.array([1.0, -1.0])
    ds = synthetic_ds(t, th, 100 * th)
    for bad in ("0.5", 0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match=r"^fraction must be a finite number in \(0, 1\]"):
            an.mean_power(ds, fraction=bad)
    for bad in ("0.01", 0.0, 1.0):
        with pytest.raises(ValueError, match=r"^rtol must be a finite number in \(0, 1\)"):
            an.steady_state(th[:, 0], t, rtol=bad)


@pytest.mark.parametrize("sigma", [0.01, -0.01, 0.03])
def test_slow_growth_or_decay_near_onset_is_not_steady(sigma):
    # MODEL.md: within ±3 % of the flutter speed σ is a few 0.01/s. Over a 2 s tail such a signal
    # stays within 1 % of its mean amplitude, but its trend gives it away.
    t = np.arange(0.0, 20.0, 1e-3)
    assert an.steady_state(np.exp(sigma * t) * np.sin(TWO_PI * 5.0 * t), t) is None
    # a limit cycle approached from below is steady once the approach has died out
    w = an.steady_state((1.0 - 0.5 * np.exp(-t)) * np.sin(TWO_PI * 5.0 * t), t)
    assert w is not None and 2.0 < w[0] < 6.0


def test_lco_summary_reports_how_well_the_ellipse_fits():
    t = np.arange(0.0, 6.0, 1e-3)
    w = TWO_PI * 5.0
    pure = 0.2 * np.sin(w * t)[:, None] * np.array([1.0, -1.0])
    s = an.lco_summary(synthetic_ds(t, pure, 100 * pure, thetadot=0.2 * w * np.cos(w * t)[:, None] * np.array([1.0, -1.0])))
    assert np.all(s.ellipse_residual < 1e-6)
    # a period-doubled orbit (a subharmonic at f/2): no ellipse fits it well
    pd = (0.2 * np.sin(w * t) + 0.06 * np.sin(0.5 * w * t))[:, None] * np.array([1.0, -1.0])
    s = an.lco_summary(synthetic_ds(t, pd, 100 * pd))
    assert np.all(s.ellipse_residual > 0.05)
    assert "ellipse_residual_0" in s.to_dict()


# ------------------------------------------------------------------------------------------------
# walkthrough findings: honest labels, arguments named, errors naming what the caller gave


def _five_hz(duration=4.0):
    t = np.arange(0.0, duration, 1e-3)
    w = TWO_PI * 5.0
    V = 100.0 * np.sin(w * t[:, None] + np.array([0.0, np.pi]))  # P = V²/R at 10 Hz
    return synthetic_ds(t, 0.2 * np.sin(w * t[:, None] + np.array([0.0, np.pi])), V)


def test_the_steady_window_needs_a_steady_voltage_too():
    # θ settled, V still growing 3 % across the run: no steady state for the power (the pitch alone had
    # declared one, and the mean power was a few per cent low); V steady too: the same window as θ's
    t = np.arange(0.0, 4.0, 1e-3)
    w = TWO_PI * 5.0
    theta = 0.2 * np.sin(w * t[:, None] + np.array([0.0, np.pi]))
    steady_v = 100.0 * np.sin(w * t[:, None] + np.array([0.0, np.pi]))
    growing_v = steady_v * (1.0 + 0.0075 * t[:, None])
    window, detected = an.steady_window(synthetic_ds(t, theta, steady_v))
    assert detected and window[1] == t[-1]
    (t0, t1), detected = an.steady_window(synthetic_ds(t, theta, growing_v))
    assert not detected and t1 == t[-1] and t0 == pytest.approx(0.75 * t[-1])  # the last quarter instead
    assert not an.mean_power(synthetic_ds(t, theta, growing_v)).detected
    # a run without a voltage swing (λ = 0, or a prescribed motion) is judged by θ alone
    assert an.steady_window(synthetic_ds(t, theta, 0.0 * steady_v)) == (window, True)


def test_mean_power_over_less_than_a_whole_cycle_says_so():
    import warnings

    ds = _five_hz()
    # 0.08 s holds less than one 0.2 s voltage cycle (two 0.1 s power cycles): the plain mean, with a warning naming the harvesters
    with pytest.warns(UserWarning, match=r"less than one whole voltage cycle of harvesters 0, 1.*plain mean"):
        mp = an.mean_power(ds, window=(3.0, 3.08))
    assert mp.partial.tolist() == [True, True] and mp.cycles.tolist() == [0, 0]
    # asked for whole cycles explicitly: refused, not silently replaced
    with pytest.raises(ValueError, match=r"holds less than one whole voltage cycle.*whole_cycles=False"):
        an.mean_power(ds, window=(3.0, 3.08), whole_cycles=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a plain mean asked for, or whole cycles found: no warning
        plain = an.mean_power(ds, window=(3.0, 3.08), whole_cycles=False)
        whole = an.mean_power(ds, window=(3.0, 3.5), whole_cycles=True)
    assert plain.per_harvester == pytest.approx(mp.per_harvester) and not plain.partial.any()
    assert whole.cycles.tolist() == [2, 2] and not whole.partial.any()
    for bad in ("no", 1, "False"):
        with pytest.raises(TypeError, match=r"^whole_cycles must be True, False or None, got"):
            an.mean_power(ds, whole_cycles=bad)


def test_result_mean_power_labels_a_plain_mean_as_one():
    from aeroharvest.results import Result

    r = Result(_five_hz())
    with pytest.warns(UserWarning, match="plain mean") as rec:
        short = r.mean_power(0.08)
    assert rec[0].filename == __file__  # the warning points at the caller's line
    assert short.attrs["long_name"] == ("mean power, plain mean of the samples in 3.919..3.999 s: less than one "
                                        "whole voltage cycle in it")
    assert short.power_cycles.values.tolist() == [0, 0]
    whole = r.mean_power(1.0)
    assert whole.attrs["long_name"] == "mean power over the whole cycles in 2.999..3.999 s"
    assert whole.power_cycles.values.tolist() == [4, 4]  # whole cycles of the 5 Hz voltage
    assert r.mean_power(1.0, whole_cycles=False).attrs["long_name"].startswith("mean power, plain mean of the samples")
    with pytest.raises(ValueError, match="less than one whole voltage cycle"):
        r.mean_power(0.08, whole_cycles=True)
    with pytest.raises(TypeError, match=r"^whole_cycles must be True, False or None, got 'no'"):
        r.mean_power(1.0, whole_cycles="no")


def test_result_mean_power_defaults_to_the_last_quarter_and_says_its_samples():
    # (a review's mutants: the default's 0.75 and the window's end had changed unseen)
    from aeroharvest.results import Result

    ds = _five_hz()  # 0 .. 3.999 s
    t = ds["time"].values
    mp = Result(ds).mean_power()
    t0 = t[t >= t[0] + 0.75 * (t[-1] - t[0])][0]
    assert mp.attrs["long_name"] == f"mean power over the whole cycles in {t0:.4g}..{t[-1]:.4g} s"
    # the power of V = 100 sin(ωt) over R = 100 kΩ: 100²/2/1e5 W, whole cycles exactly
    np.testing.assert_allclose(mp.values, 0.05, rtol=1e-6)
    got = an.mean_power(ds, window=(1.0005, 2.5005))
    m = (t >= 1.0005) & (t <= 2.5005)
    assert got.window == (t[m][0], t[m][-1]) and got.window[1] < 2.5005  # the samples' bounds, not the ask


def test_a_window_of_two_samples_and_a_zero_load_are_refused():
    ds = _five_hz(0.1)
    t = ds["time"].values
    with pytest.raises(ValueError, match="fewer than 3 samples"):
        an.mean_power(ds, window=(t[10], t[11]))
    an.mean_power(ds, window=(t[10], t[12]), whole_cycles=False)  # 3 samples: a mean
    V = ds["V"].values
    zero = synthetic_ds(t, ds["theta"].values, V, R=(0.0, 100e3))
    with pytest.raises(ValueError, match=r"harvester R must be > 0 ohm"):
        an.mean_power(zero)


def test_result_mean_power_of_a_constant_power_is_labelled_a_plain_mean():
    import aeroharvest as ah

    # a run that never moved: P is constant (0), 0 cycles, and the label must not claim whole cycles
    r = ah.simulate(ah.vertical(ah.Harvester.erturk2010(), 2, 0.125), 8.7, 40, panels=6)
    mp = r.mean_power()
    assert mp.power_cycles.values.tolist() == [0, 0] and mp.values.tolist() == [0.0, 0.0]
    assert mp.attrs["long_name"].endswith(": a constant power") and "whole cycles" not in mp.attrs["long_name"]


def test_result_save_names_the_path_given_when_its_directory_is_missing(tmp_path):
    from aeroharvest.results import Result

    r = Result(_five_hz(0.1))
    target = tmp_path / "missing" / "x.nc"
    with pytest.raises(FileNotFoundError) as e:
        r.save(target)
    assert e.value.filename == str(target) and ".tmp" not in str(e.value)
    assert "directory" in str(e.value) and "does not exist" in str(e.value)
    (tmp_path / "file").write_text("")
    with pytest.raises(NotADirectoryError) as e:
        r.save(tmp_path / "file" / "x.nc")
    assert e.value.filename == str(tmp_path / "file" / "x.nc") and ".tmp" not in str(e.value)
    assert not list(tmp_path.glob("**/*.tmp"))


def test_spectrum_names_its_taper_argument_and_checks_flags():
    t = np.arange(0.0, 2.0, 1e-3)
    x = np.sin(TWO_PI * 5.0 * t)
    with pytest.raises(ValueError, match=r"^taper must be a scipy.signal window name .* got 'nope'$") as e:
        an.spectrum(x, t, taper="nope")
    assert "window=" not in str(e.value)  # scipy calls it window, which is spectrum's time window
    with pytest.raises(ValueError, match=r"^taper must be"):
        an.spectrum(x, t, taper=[1, 2])
    with pytest.raises(ValueError, match=r"^taper must be"):
        an.spectrum(x, t, taper=True)
    assert an.spectrum(x, t, taper=("kaiser", 8.0)).dominant_frequency() == pytest.approx(5.0, rel=1e-3)
    # a plain number is scipy's Kaiser beta, as it was before the taper was checked
    np.testing.assert_array_equal(an.spectrum(x, t, taper=8.0).amplitude, an.spectrum(x, t, taper=("kaiser", 8.0)).amplitude)
    with pytest.raises(TypeError, match=r"^detrend must be True or False, got 'no'"):
        an.spectrum(x, t, detrend="no")
    with pytest.raises(TypeError, match=r"^polish must be True or False"):
        an.spectrum(x, t).peaks(polish="yes")


def test_public_names_and_array_annotations():
    import typing

    from numpy.typing import ArrayLike

    assert "steady_window" in an.__all__
    assert all(hasattr(an, name) for name in an.__all__)
    for f in (an.extrema, an.cycle_amplitudes, an.envelope, an.growth_rate, an.up_crossings, an.steady_state,
              an.spectrum, an.dominant_frequency, an.sidebands, an.departure_time):
        hints = typing.get_type_hints(f)
        assert hints["x"] == ArrayLike and hints["t"] == ArrayLike, f.__name__
    assert typing.get_type_hints(an.fit_ellipse)["y"] == ArrayLike
    assert typing.get_type_hints(an.hopf_speed)["speeds"] == ArrayLike
    # a run's result is typed as one (its Dataset, or the Result around it), not as Any
    from aeroharvest import plotting as pl
    from aeroharvest.results import Result, ResultLike

    assert ResultLike == (xr.Dataset | Result)
    typed = [f for mod in (an, pl) for f in vars(mod).values()
             if callable(f) and getattr(f, "__module__", "") == mod.__name__ and not f.__name__.startswith("_")
             and typing.get_type_hints(f).get("ds") == ResultLike]
    assert {f.__name__ for f in typed} >= {"mean_power", "steady_window", "harvester_params", "wake_symmetry",
                                           "plunge_growth_rates", "time_histories", "summary", "case_title"}


def test_every_function_typed_as_taking_a_result_takes_one(tmp_path):
    # ResultLike promises a Result as well as its Dataset: harvester_params took only the Dataset
    # (a review); each public function so typed gets both here, with the same answer
    import typing

    import aeroharvest as ah
    import matplotlib.pyplot as plt
    from aeroharvest import plotting as pl
    from aeroharvest.results import ResultLike

    h = ah.Harvester.erturk2010()
    r = ah.simulate(ah.vertical(h, 2, 2 * h.b), 9.0, 600, panels=6, q0=[[0.01, 0, 0], [-0.01, 0, 0]],
                    snapshots=[0, 300, 600])
    extra = {"plunge_growth_rates": ((0.5, 2.5),), "animate_wake": (tmp_path / "w.gif",), "plate_segments": (300,)}
    for mod in (an, pl):
        for name, f in sorted(vars(mod).items()):
            if not (callable(f) and getattr(f, "__module__", "") == mod.__name__ and not name.startswith("_")
                    and typing.get_type_hints(f).get("ds") == ResultLike):
                continue
            args = extra.get(name, ())
            if name == "animate_wake":
                f(r, *args, every=300)
                continue
            a, b = f(r, *args), f(r.ds, *args)
            if not hasattr(a, "savefig"):
                assert repr(a) == repr(b), name
            plt.close("all")


def test_hopf_from_growth_rates_is_the_zero_of_sigma_and_its_error_is_calibrated():
    u = np.array([7.6, 7.7, 7.8, 7.9, 8.0, 8.1, 8.4, 9.0])
    exact = an.hopf_from_growth_rates(u, 0.8 * (u - 7.75))
    assert exact.speed == pytest.approx(7.75, abs=1e-12) and exact.slope == pytest.approx(0.8)
    assert exact.stderr < 1e-10
    # only the `points` lowest speeds: a rate that bends far above onset does not move it
    bent = 0.8 * (u - 7.75) + np.where(u > 8.2, 5.0, 0.0)
    assert an.hopf_from_growth_rates(u, bent, points=6).speed == pytest.approx(7.75, abs=1e-12)
    # noisy rates: the standard error matches the scatter of the estimates over many draws
    rng = np.random.default_rng(3)
    est = [an.hopf_from_growth_rates(u, 0.8 * (u - 7.75) + rng.normal(0, 0.02, u.size)) for _ in range(400)]
    speeds = np.array([e.speed for e in est])
    assert abs(speeds.mean() - 7.75) < 4 * speeds.std() / np.sqrt(speeds.size)
    assert np.median([e.stderr for e in est]) == pytest.approx(speeds.std(), rel=0.25)
    with pytest.raises(ValueError, match="does not rise"):
        an.hopf_from_growth_rates(u, -0.8 * (u - 7.75))
    with pytest.raises(ValueError, match="same length"):
        an.hopf_from_growth_rates(u, u[:-1])
    assert np.isnan(an.hopf_from_growth_rates([7.0, 8.0], [-0.1, 0.1]).stderr)


def test_a_mirror_symmetric_start_is_recognised():
    # it excites only the anti-phase family (the mirror image of a solution is a solution), which the
    # run's message says when such a run decays
    import aeroharvest as ah
    from aeroharvest.analysis import mirror_symmetric_start

    h = ah.Harvester.erturk2010()
    pair = ah.vertical(h, 2, 5 * h.b)
    run = lambda lay, q0: ah.simulate(lay, 9.2, 3, panels=6, q0=q0)
    assert mirror_symmetric_start(run(pair, [[0.02, 0.01, 0], [-0.02, -0.01, 0]]))
    assert not mirror_symmetric_start(run(pair, [[0.02, 0, 0], [-0.01, 0, 0]]))
    assert not mirror_symmetric_start(run(pair, [[0.02, 0, 0], [0.02, 0, 0]]))  # in phase: not invariant
    assert mirror_symmetric_start(run(ah.vertical(h, 3, 2 * h.b), [[0.02, 0, 0], [0, 0, 0], [-0.02, 0, 0]]))
    assert not mirror_symmetric_start(run(ah.vertical(h, 3, 2 * h.b), [[0.02, 0, 0], [0.01, 0, 0], [-0.02, 0, 0]]))
    assert not mirror_symmetric_start(run(ah.tandem(h, 2, 4 * h.b), [[0.02, 0, 0], [-0.02, 0, 0]]))
    unlike = ah.Layout([h, h.replace(R=2e5)], [[0.0, 0.0], [0.0, 5 * h.b]])
    assert not mirror_symmetric_start(run(unlike, [[0.02, 0, 0], [-0.02, 0, 0]]))
    assert not mirror_symmetric_start(run(ah.single(h), [[0.02, 0, 0]]))


def test_a_mirror_symmetric_start_stays_mirror_symmetric_to_round_off():
    # the reason for the note: the in-phase part of such a start stays at round-off level
    import aeroharvest as ah

    h = ah.Harvester.erturk2010()
    r = ah.simulate(ah.vertical(h, 2, 5 * h.b), 9.2, 400, panels=8, q0=[[0.02, 0, 0], [-0.02, 0, 0]])
    hh = r["h"].values
    assert np.abs(hh[:, 0]).max() > 1e-3
    assert np.abs(hh[:, 0] + hh[:, 1]).max() < 1e-12 * np.abs(hh[:, 0]).max()


@pytest.mark.parametrize("phase", np.linspace(0.0, 1.0, 7, endpoint=False))
@pytest.mark.parametrize("kind", ["second harmonic", "period two"])
def test_mean_power_is_exact_over_whole_voltage_cycles_without_half_wave_symmetry(kind, phase):
    # P's own mean-crossings split whole cycles of P only for V(t + T/2) = −V(t): an even harmonic left
    # 1.2 % over 10.25 cycles at 4 of these 7 start phases (a review). Whole cycles of V are exact for
    # the harmonic (under 2e-4 here, from the sampling).
    f = 5.0
    if kind == "second harmonic":  # <V²> = (1 + 0.2²)/2
        t = np.arange(0.0, 10.25 / f, 1e-4) + phase / f
        w = TWO_PI * f * t
        V, exact = np.sin(w) + 0.2 * np.sin(2 * w + 0.7), 0.52
    else:  # a subharmonic of 0.3 at f/2, about ten whole periods of 2/f: <V²> = (1 + 0.3²)/2
        t = np.arange(0.0, 20.5 / f, 1e-4) + phase / f
        w = TWO_PI * f * t
        V, exact = np.sin(w) + 0.3 * np.sin(0.5 * w + 0.4), 0.545
    VV = 100.0 * np.c_[V, -V]  # a mirror pair
    ds = synthetic_ds(t, 0.2 * np.c_[np.sin(w), -np.sin(w)], VV)
    mp = an.mean_power(ds, window=(t[0], t[-1]), whole_cycles=True)
    P_exact = 1e4 * exact / 100e3
    # a period-2 orbit crosses its mean once per short cycle, so an odd number of them can stay: a
    # bias of order 1/cycles remains there (at most 1.3 % over 20 short cycles; P's crossings 1.8 %)
    assert mp.per_harvester[0] == pytest.approx(P_exact, rel=1.5e-2 if kind == "period two" else 2e-4)
    assert mp.per_harvester[1] == mp.per_harvester[0]  # the mirror image, to the bit


def test_plunge_growth_rates_of_a_stopped_run_use_its_completed_steps():
    # NaN past the stop had turned every harvester's rate into None ("too few cycles"), though the
    # window lay well inside the completed part (a review)
    t = np.arange(0.0, 10.0, 1e-3)
    w = TWO_PI * 5.0
    h = 0.01 * np.exp(0.2 * t)[:, None] * np.sin(w * t[:, None] + np.array([0.0, np.pi]))
    ds = synthetic_ds(t, 0.1 * h, 100.0 * h, h=h)
    stop = 9000
    ds["h"][stop:] = np.nan
    ds.attrs["steps_completed"] = stop - 1
    rates = an.plunge_growth_rates(ds, (2.0, 8.0))
    assert [r.sigma for r in rates] == pytest.approx([0.2, 0.2], rel=1e-4)
    with pytest.raises(ValueError, match="outside"):  # the caller's window, not "too few cycles"
        an.plunge_growth_rates(ds, (20.0, 30.0))


def test_distinct_peaks_keep_a_resolved_subharmonic_and_drop_sidelobes():
    # the fixed 3-bin rule had hidden a 40 % subharmonic 2.6 bins from f0 on a short window (a review)
    t = np.arange(0.0, 1.05, 1e-3)  # about 5 cycles of f0 = 5 Hz: the subharmonic is 2.6 bins away
    x = np.sin(TWO_PI * 5.0 * t) + 0.4 * np.sin(TWO_PI * 2.5 * t + 0.3)
    f = [p.frequency for p in an.spectrum(x, t).distinct_peaks()]
    assert f[0] == pytest.approx(5.0, rel=0.03) and any(abs(v - 2.5) < 0.15 for v in f[1:]), f
    pure = np.sin(TWO_PI * 5.0 * np.arange(0.0, 2.0, 1e-3))  # a pure tone: its sidelobes are not tones
    assert len(an.spectrum(pure, np.arange(0.0, 2.0, 1e-3)).distinct_peaks()) == 1


def test_a_steady_window_over_nan_samples_names_them():
    t = np.arange(0.0, 4.0, 1e-3)
    theta = 0.2 * np.sin(TWO_PI * 5.0 * t[:, None] + np.array([0.0, np.pi]))
    theta[2000:2010, 0] = np.nan
    ds = synthetic_ds(t, theta, 100.0 * theta)
    with pytest.raises(ValueError, match=r"theta has 10 non-finite samples .*t = 2 s, harvester 0"):
        an.steady_window(ds)

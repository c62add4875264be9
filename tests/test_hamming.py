"""Hamming's predictor–corrector on its own: order, exactness, errors."""

import numpy as np
import pytest
from aeroharvest.hamming import ConvergenceError, Hamming


def oscillator(w):
    a = np.array([[0.0, 1.0], [-(w**2), 0.0]])
    return lambda t, y: a @ y


def solve(f, y0, dt, t_end, **kw):
    integ = Hamming(f, 0.0, np.array(y0, float), dt, **kw)
    steps = round(t_end / dt)
    for _ in range(steps):
        integ.step()
    return integ.y_n, integ.t


def test_observed_order_at_least_four_on_linear_oscillator():
    # Hamming's method is a 4th-order scheme; its final step y = c + 9/121 (p − c) cancels the
    # principal h⁵ local error of the corrector, so on smooth problems the observed global order is
    # close to 5. Either way it must not fall below 4.
    w = 2 * np.pi
    errs = []
    dts = [1 / 40, 1 / 80, 1 / 160, 1 / 320]
    for dt in dts:
        y, t = solve(oscillator(w), [1.0, 0.0], dt, 2.0, tol=1e-14)
        exact = np.array([np.cos(w * t), -w * np.sin(w * t)])
        errs.append(np.linalg.norm(y - exact))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # 4.95–5.19 measured; without the final step (or with it mis-weighted) 3.92–3.99.
    assert np.all(orders > 4.6), orders
    assert np.all(orders < 5.3), orders


def test_one_step_is_modeled_formula_on_a_linear_equation():
    # y' = λ y from a Hamming state: with the corrector converged, MODEL.md's predictor, corrector
    # and final step give y_{n+1} = (112 c + 9 p)/121 in closed form (the modifier only seeds the
    # iteration). Written here from the formulas, not from hamming.py.
    lam, dt = -2.0, 0.05
    integ = Hamming(lambda t, y: lam * y, 0.0, np.array([1.0]), dt, tol=1e-15, max_iterations=200)
    for _ in range(5):
        integ.step()
    y3, y2, y1, y0 = (float(v[0]) for v in integ.y)  # y_{n−3}, y_{n−2}, y_{n−1}, y_n
    z = lam * dt
    p = y3 + 4 * z / 3 * (2 * y0 - y1 + 2 * y2)
    c = ((9 * y0 - y2) / 8 + 3 * z / 8 * (2 * y0 - y1)) / (1 - 3 * z / 8)
    integ.step()
    assert integ.y_n[0] == pytest.approx((112 * c + 9 * p) / 121, rel=1e-14)


def test_rk4_starts_three_steps_and_the_modifier_seeds_the_corrector():
    # One corrector evaluation per step (max_iterations=1), so the modifier m = p − (112/121)(p_n − c_n)
    # shows in every result; the first three steps are classical RK4 and the first Hamming step has
    # no (p_n, c_n) yet (m = p). Written here from MODEL.md's formulas, not from hamming.py.
    lam, dt = -1.5, 0.04
    z = lam * dt
    integ = Hamming(lambda t, y: lam * y, 0.0, np.array([1.0]), dt, tol=1e300, max_iterations=1)
    y = [1.0]
    for _ in range(3):
        y.append(y[-1] * (1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24))
    pc = None
    for _ in range(9):
        f = [lam * v for v in y]
        p = y[-4] + 4 * dt / 3 * (2 * f[-1] - f[-2] + 2 * f[-3])
        m = p if pc is None else p - 112 / 121 * (pc[0] - pc[1])
        c = (9 * y[-1] - y[-3]) / 8 + 3 * dt / 8 * (lam * m + 2 * f[-1] - f[-2])
        y.append(c + 9 / 121 * (p - c))
        pc = (p, c)
    infos = [integ.step() for _ in range(12)]
    assert [i.rk4 for i in infos] == [True] * 3 + [False] * 9
    assert [float(v[0]) for v in integ.y] == pytest.approx(y[-4:], rel=1e-14, abs=0)  # the last four
    # 112/121 matters here: with 0 or 1 in its place the last state moves by far more than rounding
    for wrong in (0.0, 1.0):
        yy, pcw = y[:4], None
        for _ in range(9):
            f = [lam * v for v in yy]
            p = yy[-4] + 4 * dt / 3 * (2 * f[-1] - f[-2] + 2 * f[-3])
            m = p if pcw is None else p - wrong * (pcw[0] - pcw[1])
            c = (9 * yy[-1] - yy[-3]) / 8 + 3 * dt / 8 * (lam * m + 2 * f[-1] - f[-2])
            yy.append(c + 9 / 121 * (p - c))
            pcw = (p, c)
        assert abs(yy[-1] - y[-1]) > 1e-9 * abs(y[-1])


def test_exponential_decay_and_time_bookkeeping():
    y, t = solve(lambda t, y: -3.0 * y, [2.0], 1e-3, 1.0)
    assert t == pytest.approx(1.0)
    assert y[0] == pytest.approx(2.0 * np.exp(-3.0), rel=1e-10)


def test_time_dependent_rhs_is_integrated_at_the_right_times():
    # y' = cos t, y(0) = 0 -> y = sin t; wrong stage times would show at first order.
    y, t = solve(lambda t, y: np.array([np.cos(t)]), [0.0], 0.01, 3.0)
    assert y[0] == pytest.approx(np.sin(t), abs=1e-9)


def test_last_evaluation_is_at_accepted_state():
    seen = []

    def f(t, y):
        seen.append((t, y.copy()))
        return -y

    integ = Hamming(f, 0.0, np.array([1.0]), 0.1)
    for _ in range(6):
        integ.step()
        t_last, y_last = seen[-1]
        assert t_last == pytest.approx(integ.t)
        assert np.array_equal(y_last, integ.y_n)


def test_non_convergence_raises_with_step_and_residual():
    # A stiff problem with a large step makes the corrector's fixed-point iteration diverge.
    with pytest.raises(ConvergenceError, match=r"step 4: residual"):
        solve(lambda t, y: -1e4 * y, [1.0], 0.1, 1.0, max_iterations=5)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, np.inf])
def test_bad_dt(bad):
    with pytest.raises(ValueError, match="dt"):
        Hamming(lambda t, y: y, 0.0, np.zeros(1), bad)


def test_the_default_norm_is_relative_and_the_settings_are_checked():
    # A second mutation review: an absolute default norm, and tol = 0 accepted, had passed
    from aeroharvest.hamming import Hamming, relative_change

    assert relative_change(np.array([1.0, -2.0]), np.array([10.0, -20.0])) == pytest.approx(0.1)
    assert relative_change(np.array([3.0]), np.array([0.0])) == 3.0  # nothing to scale by: absolute
    assert relative_change(np.zeros(0), np.zeros(0)) == 0.0
    f = lambda t, y: -y
    for kw, name in (({"tol": 0.0}, "tol"), ({"tol": float("nan")}, "tol"), ({"max_iterations": 0}, "max_iterations")):
        with pytest.raises(ValueError, match=rf"^{name} must be"):
            Hamming(f, 0.0, np.array([1.0]), 0.1, **kw)
    with pytest.raises(ValueError, match=r"^dt must be a finite number > 0"):
        Hamming(f, 0.0, np.array([1.0]), 0.0)

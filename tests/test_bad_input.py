"""Bad input to the public kernels raises ValueError naming the argument; odd but valid input works;
the raw compiled functions never crash, whatever they are given."""

from __future__ import annotations

import math

import aeroharvest as ah
import numpy as np
import pytest
from aeroharvest import _core
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

T = np.array([[0.0, 1.0], [2.0, -1.0], [0.5, 0.25]])
S = np.array([[0.1, 0.0], [-1.0, 0.5]])
G = np.array([1.0, -0.5])

BAD_SHAPES = [np.zeros(3), np.zeros((3, 3)), np.zeros((2, 1)), np.zeros((2, 2, 2)), 1.0, np.zeros((0, 3))]
BAD_VALUES = [np.nan, np.inf, -np.inf]
BAD_DTYPES = [
    np.array([[True, False]]),
    np.array([["a", "b"]]),
    np.array([[1.0, 2.0]], dtype=object),
    np.array([[1.0 + 1j, 2.0]]),
]


# --- shapes and lengths --------------------------------------------------------------------------

@pytest.mark.parametrize("bad", BAD_SHAPES, ids=lambda a: str(np.shape(a)))
def test_bad_shapes_name_the_argument(bad):
    with pytest.raises(ValueError, match="targets"):
        ah.induced_velocity(bad, S, G)
    with pytest.raises(ValueError, match="sources"):
        ah.induced_velocity(T, bad, G)
    with pytest.raises(ValueError, match="points"):
        ah.self_induced_velocity(bad, G)


@pytest.mark.parametrize("bad", [np.ones((2, 1)), np.ones(3), np.ones(1), np.ones((1, 2))], ids=str)
def test_bad_gamma_shape_or_length(bad):
    with pytest.raises(ValueError, match="gamma"):
        ah.induced_velocity(T, S, bad)
    with pytest.raises(ValueError, match="gamma"):
        ah.self_induced_velocity(S, bad)


def test_scalar_gamma_is_rejected():
    with pytest.raises(ValueError, match="gamma"):
        ah.induced_velocity(T, S[:1], 1.0)


def test_ragged_input_names_the_argument():
    with pytest.raises(ValueError, match="targets"):
        ah.induced_velocity([[0.0, 1.0], [2.0]], S, G)


# --- values --------------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", BAD_VALUES)
@pytest.mark.parametrize("where", [(0, 0), (2, 1)])
def test_nan_and_inf_name_the_argument(bad, where):
    t = T.copy()
    t[where] = bad
    with pytest.raises(ValueError, match="targets"):
        ah.induced_velocity(t, S, G)
    s = S.copy()
    s[where[0] % 2, where[1]] = bad
    with pytest.raises(ValueError, match="sources"):
        ah.induced_velocity(T, s, G)
    with pytest.raises(ValueError, match="points"):
        ah.self_induced_velocity(s, G)
    g = G.copy()
    g[where[1]] = bad
    with pytest.raises(ValueError, match="gamma"):
        ah.induced_velocity(T, S, g)
    with pytest.raises(ValueError, match="gamma"):
        ah.self_induced_velocity(S, g)


@pytest.mark.parametrize("delta", [-1e-3, -np.inf, np.inf, np.nan, "0.1x", None, [0.1], object()])
def test_bad_delta(delta):
    with pytest.raises(ValueError, match="delta"):
        ah.induced_velocity(T, S, G, delta)
    with pytest.raises(ValueError, match="delta"):
        ah.self_induced_velocity(S, G, delta)


@pytest.mark.parametrize("bad", BAD_DTYPES, ids=lambda a: str(a.dtype))
def test_bad_dtypes_name_the_argument(bad):
    with pytest.raises(ValueError, match="targets"):
        ah.induced_velocity(bad, S, G)
    with pytest.raises(ValueError, match="sources"):
        ah.induced_velocity(T, bad, G[:1])
    with pytest.raises(ValueError, match="points"):
        ah.self_induced_velocity(bad, G[:1])
    with pytest.raises(ValueError, match="gamma"):
        ah.induced_velocity(T, S, bad[0])


# --- valid edge cases ----------------------------------------------------------------------------

def test_empty_inputs_give_empty_results():
    e2, e1 = np.empty((0, 2)), np.empty(0)
    for out in (ah.induced_velocity(e2, S, G), ah.induced_velocity(e2, e2, e1), ah.self_induced_velocity(e2, e1)):
        assert out.shape == (0, 2) and out.dtype == np.float64
    # No sources: every target sees no velocity.
    out = ah.induced_velocity(T, e2, e1, 0.1)
    np.testing.assert_array_equal(out, np.zeros((3, 2)))


def _strided(a):
    big = np.zeros((a.shape[0] * 2, a.shape[1] * 3)) if a.ndim == 2 else np.zeros(a.shape[0] * 3)
    if a.ndim == 2:
        big[::2, ::3] = a
        return big[::2, ::3]
    big[::3] = a
    return big[::3]


@pytest.mark.parametrize(
    "convert",
    [
        _strided,
        np.asfortranarray,
        lambda a: np.ascontiguousarray(a.T).T,
        lambda a: a.astype(np.float32),
        lambda a: a.astype(np.int64),
        lambda a: a.astype(np.int32),
        lambda a: a.tolist(),
    ],
    ids=["strided", "fortran", "transposed", "float32", "int64", "int32", "list"],
)
def test_non_contiguous_and_other_numeric_types_work(convert):
    # Values exactly representable in every type, so the results must agree bit for bit.
    t = np.array([[0.0, 1.0], [2.0, -1.0], [3.0, 2.0]])
    s = np.array([[1.0, 0.0], [-1.0, 5.0]])
    g = np.array([2.0, -3.0])
    if convert is not _strided and not isinstance(convert(t), list):
        assert not (convert(t).flags.c_contiguous and convert(t).dtype == np.float64)
    want = ah.induced_velocity(t, s, g, 0.5)
    np.testing.assert_array_equal(ah.induced_velocity(convert(t), convert(s), convert(g), 0.5), want)
    np.testing.assert_array_equal(
        ah.self_induced_velocity(convert(s), convert(g), np.float32(0.5)), ah.self_induced_velocity(s, g, 0.5)
    )


def test_uint8_and_integer_delta_work():
    t = np.array([[0, 1], [2, 3]], dtype=np.uint8)
    out = ah.induced_velocity(t, t, np.array([1, 2], dtype=np.uint8), 1)
    np.testing.assert_array_equal(out, ah.induced_velocity(t.astype(float), t.astype(float), [1.0, 2.0], 1.0))


# --- the raw compiled functions never crash ------------------------------------------------------

_dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.bool_, np.complex128, object, "<U3"])


@st.composite
def anything(draw, ndim=None):
    kind = draw(st.integers(0, 9))
    if kind == 0:
        return draw(st.sampled_from([None, 1.0, "x", [1.0, 2.0], [[1.0, 2.0]], [], object()]))
    dtype = draw(_dtypes)
    shape = draw(array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4)) if ndim is None else draw(
        st.tuples(*[st.integers(0, 5)] * (ndim - 1), st.sampled_from([0, 1, 2, 3]))
        if ndim == 2 else st.tuples(st.integers(0, 5)))
    if dtype in (np.float64, np.float32):
        elems = st.floats(allow_nan=True, allow_infinity=True, width=32 if dtype == np.float32 else 64)
        a = draw(arrays(dtype, shape, elements=elems))
    elif dtype == np.int64:
        a = draw(arrays(dtype, shape, elements=st.integers(-(2**40), 2**40)))
    elif dtype == np.bool_:
        a = draw(arrays(dtype, shape))
    elif dtype == np.complex128:
        a = draw(arrays(dtype, shape, elements=st.complex_numbers(max_magnitude=1e3)))
    elif dtype == "<U3":
        a = draw(arrays(dtype, shape, elements=st.text(alphabet="ab1.e-", max_size=3)))
    else:
        a = np.empty(shape, dtype=object)
        a.fill(1.0)
    if a.ndim >= 1 and draw(st.booleans()):
        a = a[::-1]  # negative stride
    if a.ndim == 2 and draw(st.booleans()):
        a = np.asfortranarray(a)
    return a


_delta = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([None, "a", -0.0, 1, True]))
_OK_ERRORS = (TypeError, ValueError, OverflowError)


def _check(out, rows):
    assert isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == (rows, 2)


@settings(max_examples=300, deadline=None)
@given(t=st.one_of(anything(), anything(ndim=2)), s=st.one_of(anything(), anything(ndim=2)),
       g=st.one_of(anything(), anything(ndim=1)), d=_delta)
def test_raw_induced_velocity_raises_or_returns(t, s, g, d):
    try:
        out = _core.induced_velocity(t, s, g, d)
    except _OK_ERRORS:
        return
    _check(out, np.shape(t)[0])


@settings(max_examples=300, deadline=None)
@given(p=st.one_of(anything(), anything(ndim=2)), g=st.one_of(anything(), anything(ndim=1)), d=_delta)
def test_raw_self_induced_velocity_raises_or_returns(p, g, d):
    try:
        out = _core.self_induced_velocity(p, g, d)
    except _OK_ERRORS:
        return
    _check(out, np.shape(p)[0])

@st.composite
def _valid_odd_layout(draw, rows, cols):
    """A valid float64 array of shape (rows, cols) with a finite value in each entry, laid out as the
    fuzz tests above lay theirs out (C order, reversed, Fortran order)."""
    # ordinary magnitudes (0, or 1e-3 to 10 m): a coordinate of 1e-237 makes a cloud that the public
    # functions sum in another unit and the raw core, by contract, does not (their sums then differ)
    ordinary = st.one_of(st.just(0.0), st.floats(1e-3, 10.0), st.floats(-10.0, -1e-3))
    a = draw(arrays(np.float64, (rows, cols) if cols else (rows,), elements=ordinary))
    if draw(st.booleans()):
        a = a[::-1].copy()[::-1]  # a negative stride over the same values
    if a.ndim == 2 and draw(st.booleans()):
        a = np.asfortranarray(a)
    return a


@settings(max_examples=60, deadline=None)
@given(data=st.data(), m=st.integers(0, 6), n=st.integers(0, 6),
       d=st.one_of(st.just(0.0), st.floats(1e-140, 0.25), st.floats(0.0, 1.4e-154)))
def test_the_fuzzed_functions_return_for_valid_input_in_any_layout(data, m, n, d):
    # The fuzz tests above accept any error; here the same layouts of valid input must give the
    # velocities (a function that refused everything would pass those, not this).
    t, s = data.draw(_valid_odd_layout(m, 2)), data.draw(_valid_odd_layout(n, 2))
    g = data.draw(_valid_odd_layout(n, 0))
    want = ah.induced_velocity(np.ascontiguousarray(t), np.ascontiguousarray(s), np.ascontiguousarray(g), d,
                               method="direct")
    for out in (_core.induced_velocity(t, s, g, d), ah.induced_velocity(t, s, g, d)):
        _check(out, m)
        np.testing.assert_array_equal(out, want)
    own = ah.self_induced_velocity(np.ascontiguousarray(s), np.ascontiguousarray(g), d, method="direct")
    for out in (_core.self_induced_velocity(s, g, d), ah.self_induced_velocity(s, g, d)):
        _check(out, n)
        np.testing.assert_array_equal(out, own)


@pytest.mark.parametrize("delta", [5e-324, 2.455e-159, 1.4e-154])
@pytest.mark.parametrize("at", [(0.0, 0.0), (1.0, 1.0), (-7.5, 3.0)])
def test_a_delta_whose_square_is_subnormal_leaves_coincident_pairs_at_zero(delta, at):
    # A vortex on itself (or a target on a source) adds nothing for any δ: Γ/δ² had overflowed for a
    # subnormal δ², and 0·inf gave NaN (the raw core) or "beyond double precision" (the public
    # functions); at the origin the unit had been taken from δ alone, and Γ overflowed in it (found
    # by the fuzz test above, in about a third of its seeds).
    p, g = np.array([at, (at[0] + 1.0, at[1])]), np.array([1.0, -2.0])
    want = ah.self_induced_velocity(p, g, 0.0, method="direct")
    # v = −Γ Δx/(2π r²): at the first, Γ = −2 one metre downstream (Δx = −1); at the second, Γ = 1 upstream
    assert want[0, 1] == pytest.approx(-2.0 / (2.0 * np.pi)) and want[1, 1] == pytest.approx(-1.0 / (2.0 * np.pi))
    for out in (_core.self_induced_velocity(p, g, delta), ah.self_induced_velocity(p, g, delta),
                ah.self_induced_velocity(p, g, delta, method="fmm")):
        np.testing.assert_allclose(out, want, rtol=1e-15, atol=0.0)
    one = np.array([at])
    for out in (_core.self_induced_velocity(one, g[:1], delta), ah.self_induced_velocity(one, g[:1], delta),
                _core.induced_velocity(one, one, g[:1], delta), ah.induced_velocity(one, one, g[:1], delta)):
        np.testing.assert_array_equal(out, np.zeros((1, 2)))


@pytest.mark.parametrize("call,name", [
    (lambda: _core.induced_velocity(np.zeros((3, 2), dtype=int), S, G), "targets"),
    (lambda: _core.induced_velocity(S, S, G.astype(np.float32)), "gamma"),
    (lambda: _core.self_induced_velocity(S, G, "0.1"), "delta"),
    (lambda: _core.AeroCore(**_core_args(poses=np.zeros(4))), "poses"),
    (lambda: _core.AeroCore(**_core_args(panels=-1)), "panels"),
])
def test_raw_type_errors_name_the_argument(call, name):
    # pyo3 (0.30) leaves a conversion's message as it is and names the argument in a note
    # (PEP 678), which the traceback prints under the message.
    with pytest.raises((TypeError, OverflowError)) as info:
        call()
    assert f"while processing '{name}'" in getattr(info.value, "__notes__", []), info.value


@settings(max_examples=100, deadline=None)
@given(t=anything(ndim=2), s=anything(ndim=2), g=anything(ndim=1), d=_delta)
def test_public_functions_raise_only_value_errors(t, s, g, d):
    # Whatever the input, the public face either works or says which argument is wrong.
    try:
        out = ah.induced_velocity(t, s, g, d)
    except ValueError as e:
        assert any(name in str(e) for name in ("targets", "sources", "gamma", "delta")), str(e)
        return
    # (Finite inputs whose terms overflow raise a ValueError that says so; the oracle tests
    # cover the values.)
    _check(out, np.shape(t)[0])


def test_simulate_motion_checks_like_simulate():
    import numpy as np

    h = ah.Harvester.erturk2010()
    still = lambda t: np.zeros((1, 4))
    for kw, what in (({"delta": 5.0}, r"^delta must be a finite number in \[0, 0.25\] m"),
                     ({"delta": "a"}, r"^delta must be a finite number"),
                     ({"delta_plate": -1.0}, r"^delta_plate must be a finite number")):
        with pytest.raises(ValueError, match=what):
            ah.simulate_motion(ah.single(h), 8.7, 5, still, panels=6, **kw)
    m = np.zeros((6, 1, 4))
    m[3, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"^motion is not finite at step 3 \(t = "):
        ah.simulate_motion(ah.single(h), 8.7, 5, m, panels=6)


def test_staggered_needs_its_spacing():
    with pytest.raises(ValueError, match="spacing .* is required for a staggered layout"):
        ah.staggered(ah.Harvester.erturk2010(), 2, stagger=0.5)


# --- extreme scales ------------------------------------------------------------------------------

def _cloud(n=600, seed=3):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (n, 2)), rng.uniform(-1.0, 1.0, n)


@pytest.mark.parametrize("exponent", [-530, -200, 200, 530])
@pytest.mark.parametrize("method", ["direct", "fmm", "auto"])
@pytest.mark.parametrize("delta", [0.0, 0.01])
def test_velocities_do_not_depend_on_the_unit_of_length(exponent, method, delta):
    # u = Γ/(2π r) is unchanged when lengths and Γ are scaled alike. At 2^±530 the raw squared
    # distances under- or overflow (all NaN from the FMM's near field before the rescaling).
    p, g = _cloud()
    ref = ah.self_induced_velocity(p, g, delta, method="direct")
    scaled = ah.self_induced_velocity(np.ldexp(p, exponent), np.ldexp(g, exponent), math.ldexp(delta, exponent),
                                      method=method)
    if method == "direct":  # the unit is a power of two, so the cloud summed is exactly p again
        assert scaled.tobytes() == ref.tobytes()
    np.testing.assert_allclose(scaled, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    t = p[:50] + 0.013
    ref_t = ah.induced_velocity(t, p, g, delta, method="direct")
    scaled_t = ah.induced_velocity(np.ldexp(t, exponent), np.ldexp(p, exponent), np.ldexp(g, exponent),
                                   math.ldexp(delta, exponent), method=method)
    np.testing.assert_allclose(scaled_t, ref_t, rtol=0, atol=1e-9 * np.abs(ref_t).max())


def test_tiny_triangle_gives_its_large_finite_velocities():
    tiny = np.array([[0.0, 0.0], [1e-160, 0.0], [0.0, 1e-160]])
    u = ah.self_induced_velocity(tiny, [1.0, 1.0, 1.0])
    # the same triangle at unit size, scaled back by hand: |u| ~ 1/(2π · 1e-160)
    np.testing.assert_allclose(u, ah.self_induced_velocity(tiny * 1e160, [1.0, 1.0, 1.0]) * 1e160, rtol=1e-14)


def test_terms_beyond_double_precision_are_an_error():
    # (|v| = 1.59e308 would fit, but its term Γ/r² = 1e312 does not: the message says which)
    with pytest.raises(ValueError, match="beyond double precision"):
        ah.self_induced_velocity([[0.0, 0.0], [1e-3, 0.0]], [1e306, 1e306])
    with pytest.raises(ValueError, match="beyond double precision"):
        ah.self_induced_velocity([[1.0, 0.0], [1.0, 1e-160], [0.0, 0.0]], [1.0, 1.0, 1.0])


@pytest.mark.parametrize("bad", [np.float64(1.0), np.array(2.0)])
def test_zero_dimensional_points_report_their_shape(bad):
    with pytest.raises(ValueError, match=r"points must have shape \(n, 2\), got \(\)"):
        ah.self_induced_velocity(bad, G)


@pytest.mark.parametrize("name,kwargs", [("delta", {"delta": "0.1"}), ("tol", {"tol": "1e-8"}),
                                         ("delta", {"delta": b"0"}), ("delta", {"delta": 10**400})])
def test_numbers_as_strings_are_refused(name, kwargs):
    with pytest.raises(ValueError, match=name):
        ah.self_induced_velocity(S, G, **kwargs)


def test_masked_arrays_are_refused():
    with pytest.raises(ValueError, match="points is a masked array"):
        ah.self_induced_velocity(np.ma.masked_array(S, mask=[[1, 0], [0, 0]]), G)


# --- the aerodynamic core -----------------------------------------------------------------------

def _core_args(**change):
    args = {"b": np.array([0.125]), "a": np.array([-0.5]), "x_ref": np.array([0.0]), "y_ref": np.array([0.0]),
                "panels": 10, "u_inf": 8.0, "rho": 1.225, "delta_plate": 0.0, "delta_wake": 0.025,
                "poses": np.zeros((1, 4))}
    args.update(change)
    return args


@pytest.mark.parametrize("change,match", [
    ({"panels": 0}, r"panels must be in \[1, 1000\]"),
    ({"panels": 50_000}, r"panels must be in \[1, 1000\]"),
    ({"panels": 2**62}, r"panels must be in \[1, 1000\]"),
    ({"b": np.full(40, 0.1), "a": np.zeros(40), "x_ref": np.arange(40.0), "y_ref": np.zeros(40),
      "panels": 1000, "poses": np.zeros((40, 4))}, "circulations \\(bound and shed\\); at most 20000"),
    ({"b": np.array([1e308])}, "b: entry 0"),
    ({"b": np.array([1e-200])}, "b: entry 0"),
    ({"a": np.array([1e300])}, r"a\[0\] must be in \[-1, 1\]"),
    ({"a": np.array([1e17])}, r"a\[0\] must be in \[-1, 1\]"),  # gave NaN loads (0/0), found by a review
    ({"a": np.array([-1.5])}, r"a\[0\] must be in \[-1, 1\]"),
    ({"x_ref": np.array([-1e200])}, "x_ref: entry 0"),
    ({"u_inf": 1e300}, "u_inf"),
])
def test_aero_core_refuses_what_it_cannot_hold(change, match):
    # 50,000 panels asked for a 20 GB matrix (and aborted the interpreter), 2^62 panicked.
    with pytest.raises(ValueError, match=match):
        _core.AeroCore(**_core_args(**change))


def test_far_circulations_are_bounded_and_need_a_cutoff():
    with_cutoff = _core.AeroCore(**_core_args(wake_cutoff=5.0))
    with pytest.raises(ValueError, match="gamma: entry 0"):
        with_cutoff.set_far_circulation(np.array([1e300]))
    with_cutoff.set_far_circulation(np.array([0.5]))
    assert with_cutoff.far_circulation().tolist() == [0.5]
    plain = _core.AeroCore(**_core_args())  # no cutoff: no far vortex, whose Γ the flow would ignore
    with pytest.raises(ValueError, match="no far-wake cutoff"):
        plain.set_far_circulation(np.array([5.0]))
    plain.set_far_circulation(np.array([0.0]))


def test_the_core_kernels_refuse_lengths_whose_squares_overflow():
    p = np.array([[1e308, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match=r"points\[:, 0\]: entry 0 = 1e308"):
        _core.self_induced_velocity(p, np.ones(2), 0.0, "direct", 1e-10)
    with pytest.raises(ValueError, match=r"delta: entry 0"):
        _core.induced_velocity(p[1:], p[1:], np.ones(1), 1e200, "direct", 1e-10)
    # the public function sums such a cloud in a power-of-two unit
    assert np.isfinite(ah.self_induced_velocity(p, np.ones(2))).all()


def test_aero_core_influence_matrix_needs_a_positive_offset():
    core = _core.AeroCore(**_core_args())
    with pytest.raises(ValueError, match="tau must be > 0"):
        core.influence_matrix(np.zeros((1, 4)), 0.0)


def test_aero_core_step_count_cannot_wrap():
    core = _core.AeroCore(**_core_args())
    core.evaluate(np.zeros((1, 4)), 1e-3)
    core.commit()
    w = core.wake()
    core.restore(*w, core.bound_gamma(), core.poses(), 2**32 - 1)
    core.evaluate(np.zeros((1, 4)), 1e-3)
    with pytest.raises(ValueError, match="cannot exceed 4294967295 steps"):
        core.commit()
    assert core.step == 2**32 - 1


def test_empty_lists_are_empty_point_sets():
    u = ah.induced_velocity([[0.0, 1.0]], [], [])
    assert u.shape == (1, 2) and not u.any()
    assert ah.self_induced_velocity([], []).shape == (0, 2)
    assert ah.induced_velocity(np.zeros(0), [[0.0, 0.0]], [1.0]).shape == (0, 2)
    with pytest.raises(ValueError, match=r"sources must have shape \(n, 2\)"):
        ah.induced_velocity([[0.0, 1.0]], [1.0, 2.0], [1.0])


def test_a_staggered_layout_is_checked_as_staggered_not_as_its_vertical_stack():
    # 0.01 m between the reference points, 0.35 m of stagger: the plates are 0.1 m apart (0.4 chord),
    # which the stack without its stagger (0.01 m) had refused
    h = ah.Harvester.erturk2010()
    lay = ah.staggered(h, 2, spacing=0.01, stagger=0.35)
    assert lay == ah.Layout(h, [[0.0, -0.005], [0.35, 0.005]])
    assert lay.closest_pair()[0] == pytest.approx(0.1005, rel=1e-3)
    with pytest.raises(ValueError, match="are 0.01 m apart"):
        ah.staggered(h, 2, spacing=0.01, stagger=0.0)


def test_layouts_compare_and_hash_by_value():
    h = ah.Harvester.erturk2010()
    a, b = ah.vertical(h, 2, h.b), ah.vertical(h, 2, h.b)
    assert a == b and hash(a) == hash(b) and {a: 1}[b] == 1
    assert a != ah.vertical(h, 2, 2 * h.b) and a != ah.vertical(h.replace(R=1e4), 2, h.b) and a != "layout"
    assert a in [ah.single(h), b]
    # -0.0 == 0.0, so they must hash alike (a stagger of -0.3 puts the first plate at x = -0.0)
    c = ah.staggered(h, 2, spacing=0.5, stagger=-0.3)
    d = ah.Layout(h, np.abs(c.positions) * np.sign(c.positions + 0.0))
    assert c == d and hash(c) == hash(d) and len({c, d}) == 1


def test_a_prescribed_motion_of_the_wrong_shape_is_refused_not_reshaped():
    lay = ah.vertical(ah.Harvester.erturk2010(), 2, 0.5)
    transposed = np.array([[0, 0], [0.05, -0.05], [0, 0], [0, 0]])  # (4, K): would scramble h, θ, ḣ, θ̇
    with pytest.raises(ValueError, match=r"motion\(t\) must return shape \(2, 4\).*got shape \(4, 2\)"):
        ah.simulate_motion(lay, 8.7, 5, lambda t: transposed, panels=6)
    one = ah.simulate_motion(ah.single(), 8.7, 5, lambda t: np.array([0.01, 0, 0, 0]), panels=6)  # (4,) for one
    assert np.all(one.ds["h"].values == 0.01)


def test_a_prescribed_motion_keeps_a_snapshot_at_step_0_as_simulate_does():
    lay = ah.vertical(ah.Harvester.erturk2010(), 2, 0.5)
    r = ah.simulate_motion(lay, 8.7, 10, lambda t: np.zeros((2, 4)), panels=6, snapshots=[0, 5])
    s = ah.simulate(lay, 8.7, 10, panels=6, snapshots=[0, 5])
    assert list(r.ds["snapshot_step"].values) == list(s.ds["snapshot_step"].values) == [0, 5]


def test_positions_beyond_a_million_chords_are_refused():
    # at 1e16 m double precision no longer resolves a panel: a plate's plunge came out 3e-5 m off
    h = ah.Harvester.erturk2010()
    with pytest.raises(ValueError, match=r"positions must lie within 1e\+06 chords \(2\.5e\+05 m\) of the origin"):
        ah.Layout(h, [[0.0, 0.0], [0.0, 1e16]])
    assert ah.Layout(h, [[0.0, 0.0], [2e5, 0.0]]).n == 2  # far, but resolved


def test_a_huge_bad_value_is_quoted_shortened():
    """An int of 401 digits is quoted in a few dozen characters, not in full (reprlib)."""
    pts, g = np.random.default_rng(0).random((10, 2)), np.ones(10)
    with pytest.raises(ValueError, match=r"^delta must be a finite number in \[0, inf\) m, got 1000") as err:
        ah.self_induced_velocity(pts, g, delta=10**400)
    assert len(str(err.value)) < 120
    with pytest.raises(ValueError, match="steps") as err:
        ah.simulate(ah.single(ah.Harvester.erturk2010()), 8.7, 10**400)
    assert len(str(err.value)) < 120


@pytest.mark.parametrize("changes, expr", [
    ({"C_eq": 1e-320}, r"1/\(R C_eq\)"),
    ({"R": 1e-320}, r"1/\(R C_eq\)"),
    ({"span": 1e-320}, r"lam/\(span \(m \+ m_f\)\)"),
    ({"k_theta": 1e300, "I_p": 1e-10, "x_theta": 0.0}, "k_theta/I_p"),
    # one case per remaining rate (a review's mutants had zeroed them unseen)
    ({"k_h": 1e300, "m": 1e-10, "m_f": 0.0, "x_theta": 0.0}, r"k_h/\(m \+ m_f\)"),
    ({"d_h": 1e300, "k_h": 1e-300, "m": 1e-10, "m_f": 0.0, "x_theta": 0.0}, r"d_h/\(m \+ m_f\)"),
    ({"d_theta": 1e300, "k_theta": 1e-300, "I_p": 1e-10, "x_theta": 0.0}, "d_theta/I_p"),
    ({"lam": 1e300, "span": 1e-10}, r"lam/\(span \(m \+ m_f\)\)"),
    ({"lam": 1e10, "C_eq": 1e-300, "R": 1e300}, r"lam/\(span C_eq\)"),
    ({"lam": 1e160, "C_eq": 1.0, "R": 1.0, "m": 1e-5, "m_f": 0.0, "span": 1e10, "x_theta": 0.0},
     r"lam\^2/\(span C_eq \(m \+ m_f\)\)"),
])
def test_harvester_parameters_too_far_apart_are_refused(changes, expr):
    """Each field in range but a rate of the equations of motion beyond the double range: a
    ValueError naming it, not a ZeroDivisionError or LinAlgError inside simulate or flutter_speed."""
    with pytest.raises(ValueError, match=rf"^Harvester: {expr} overflows the double range"):
        ah.Harvester.erturk2010().replace(**changes)


@pytest.mark.parametrize("name", ["m", "I_p", "b", "span", "k_h", "k_theta", "C_eq", "R"])
def test_a_harvester_parameter_that_must_be_positive_is_refused_at_zero(name):
    # 0 had to be refused by the range check itself (R = 0 would divide by zero further on)
    with pytest.raises(ValueError, match=rf"^Harvester\.{name} must be > 0 "):
        ah.Harvester.erturk2010().replace(**{name: 0.0})


def test_an_open_or_short_circuit_load_says_how_to_give_it(tmp_path, capsys):
    """R = inf (open circuit) and R = 0 (short circuit) are outside the model's range; the message says
    the large or small R that stands for each (a fresh user's review, 2026-12-25), and that R works."""
    from aeroharvest import cli

    h = ah.Harvester.erturk2010()
    for R in (math.inf, 0.0):
        with pytest.raises(ValueError, match=r"\(an open circuit is a large R, e.g. 1e12 ohm, a short circuit a small"):
            h.replace(R=R)
        assert cli.main(["run", "--steps", "3", "--set", f"harvester.R={'inf' if R else 0}", "--no-plot",
                         "--out", str(tmp_path)]) == 2
        assert "an open circuit is a large R, e.g. 1e12 ohm" in capsys.readouterr().err
    for R in (1e12, 1e-3):  # the stand-ins run
        r = ah.simulate(ah.single(h.replace(R=R)), 9.0, 20, panels=6, q0=[[0.01, 0.0, 0.0]])
        assert r.completed and np.isfinite(r.ds.V.values).all()


def test_the_harvester_range_boundaries():
    h = ah.Harvester.erturk2010()
    for a in (-1.0, 1.0):  # the chord's ends are allowed
        assert h.replace(a=a).a == a
    with pytest.raises(ValueError, match=r"^Harvester\.a must lie in \[-1, 1\]"):
        h.replace(a=1.0 + 1e-12)
    for name in ("m_f", "d_h", "d_theta", "lam"):
        assert getattr(h.replace(**{name: 0.0}), name) == 0.0
    i_min = (h.m * h.x_theta * h.b) ** 2 / (h.m + h.m_f)
    with pytest.raises(ValueError, match="positive-definite mass matrix"):
        h.replace(I_p=i_min)  # singular: refused
    assert h.replace(I_p=i_min * (1 + 1e-9)).I_p > i_min

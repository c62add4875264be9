"""Bad input to the public kernels raises ValueError naming the argument; odd but valid input works;
the raw compiled functions never crash, whatever they are given."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import array_shapes, arrays

import aeroharvest as ah
from aeroharvest import _core

T = np.array([[0.0, 1.0], [2.0, -1.0], [0.5, 0.25]])
S = np.array([[0.1, 0.0], [-1.0, 0.5]])
G = np.array([1.0, -0.5])

BAD_SHAPES = [np.zeros(3), np.zeros((3, 3)), np.zeros((2, 1)), np.zeros((2, 2, 2)), 1.0, np.zeros((0,))]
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


@settings(max_examples=100, deadline=None)
@given(t=anything(ndim=2), s=anything(ndim=2), g=anything(ndim=1), d=_delta)
def test_public_functions_raise_only_value_errors(t, s, g, d):
    # Whatever the input, the public face either works or says which argument is wrong.
    try:
        out = ah.induced_velocity(t, s, g, d)
    except ValueError as e:
        assert any(name in str(e) for name in ("targets", "sources", "gamma", "delta")), str(e)
        return
    # (Finite inputs can still overflow, as in the plain formula: points closer than ~1e-154 with
    # δ = 0, or differences beyond ~1e308; the oracle tests cover the values.)
    _check(out, np.shape(t)[0])


def test_simulate_motion_checks_like_simulate():
    import numpy as np

    h = ah.Harvester.erturk2010()
    still = lambda t: np.zeros((1, 4))  # noqa: E731
    for kw, what in ((dict(delta=5.0), r"^delta must be a finite number in \[0, 0.25\] m"),
                     (dict(delta="a"), r"^delta must be a finite number"),
                     (dict(delta_plate=-1.0), r"^delta_plate must be a finite number")):
        with pytest.raises(ValueError, match=what):
            ah.simulate_motion(ah.single(h), 8.7, 5, still, panels=6, **kw)
    m = np.zeros((6, 1, 4))
    m[3, 0, 1] = np.nan
    with pytest.raises(ValueError, match=r"^motion is not finite at step 3 \(t = "):
        ah.simulate_motion(ah.single(h), 8.7, 5, m, panels=6)


def test_staggered_needs_its_spacing():
    with pytest.raises(ValueError, match="spacing .* is required for a staggered layout"):
        ah.staggered(ah.Harvester.erturk2010(), 2, stagger=0.5)

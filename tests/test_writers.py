"""Polyline writers: every number reads back to the same double (shortest form) or lies within half a unit
of the last decimal (fixed decimals); no "-0", no NaN, nothing written for a non-finite input."""

import io
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from toolpath.io import polyline

finite = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)


def tables(min_rows=0):
    return st.integers(1, 4).flatmap(
        lambda d: arrays(np.float64, st.tuples(st.integers(min_rows, 40), st.just(d)), elements=finite))


def parsed(text: str, dim: int) -> np.ndarray:
    lines = text.split("\n")
    assert lines[-1] == ""                               # ends with one line break
    header, body = lines[0], lines[1:-1]
    assert header == ",".join(polyline.AXES[:dim] if dim <= 3 else [f"c{i}" for i in range(dim)])
    rows = [[float(v) for v in line.split(",")] for line in body]
    assert all(len(r) == dim for r in rows)
    return np.array(rows, dtype=float).reshape(len(rows), dim)


@settings(max_examples=300, deadline=None)
@given(tables(), st.integers(1, 7))
def test_csv_reads_back_to_the_same_doubles(P, chunk):
    out = io.StringIO()
    polyline.write_polyline_csv(out, P, chunk=chunk)
    text = out.getvalue()
    Q = parsed(text, P.shape[1])
    assert np.array_equal(Q, P)                          # bit for bit, -0.0 == 0.0 aside
    assert not any(v.startswith("-0") and float(v) == 0 for v in text.replace("\n", ",").split(","))
    assert "nan" not in text.lower() and "inf" not in text.lower()


@pytest.mark.parametrize("decimals", range(10))
def test_fixed_decimals_at_the_zero_boundary(decimals):
    """Values at and beside half a unit of the last digit, either sign: what rounds to zero is "0.00…"
    without a sign (-0.5 at 0 decimals once printed "-0"), the rest as Python rounds it."""
    t = 0.5 * 10.0 ** -decimals
    near = [np.nextafter(t, 0), t, np.nextafter(t, 1), 2 * t, t / 3]
    P = np.array([[s * v] for v in near for s in (1, -1)])
    out = io.StringIO()
    polyline.write_polyline_csv(out, P, decimals)
    for v, text in zip(P[:, 0], out.getvalue().split("\n")[1:-1]):
        expected = format(v, f".{decimals}f")
        if float(expected) == 0:
            expected = expected.lstrip("-")
        assert text == expected, (v, text)


@settings(max_examples=400, deadline=None)
@given(tables(), st.integers(0, 9))
def test_csv_fixed_decimals(P, decimals):
    P = np.clip(P, -1e12, 1e12)
    out = io.StringIO()
    polyline.write_polyline_csv(out, P, decimals)
    text = out.getvalue()
    fields = [v for line in text.split("\n")[1:-1] for v in line.split(",")]
    for v in fields:
        assert "e" not in v.lower() and v != "-0" and not (v.startswith("-") and float(v) == 0)
        assert (len(v) - v.index(".") - 1 if "." in v else 0) == decimals
    Q = parsed(text, P.shape[1])
    assert np.all(np.abs(Q - P) <= 0.5 * 10.0 ** -decimals + 4 * np.spacing(np.abs(P)))


@settings(max_examples=150, deadline=None)
@given(tables(min_rows=1), st.booleans())
def test_json_reads_back_to_the_same_doubles(P, closed):
    out = io.StringIO()
    polyline.write_json(out, [(P, closed), (P[:1], False)], 0.5)
    text = out.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1
    doc = json.loads(text)
    assert doc["alpha"] == 0.5 and doc["pieces"][0]["closed"] is closed
    assert np.array_equal(np.array(doc["pieces"][0]["points"], dtype=float).reshape(P.shape), P)
    assert np.array_equal(np.array(doc["pieces"][1]["points"], dtype=float).reshape(1, -1), P[:1])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_is_refused_before_anything_is_written(bad):
    P = np.ones((5, 3))
    P[3, 1] = bad
    for write in (lambda s: polyline.write_polyline_csv(s, P),
                  lambda s: polyline.write_json(s, [(P, False)], 0.5)):
        out = io.StringIO()
        with pytest.raises(ValueError, match="non-finite"):
            write(out)
        assert out.getvalue() == ""


def test_extremes_are_plain_numbers():
    P = np.array([[5e-324, -1.7976931348623157e308, 1e-5], [-0.0, 123456789012345678.0, 0.1]])
    out = io.StringIO()
    polyline.write_polyline_csv(out, P)
    assert np.array_equal(parsed(out.getvalue(), 3), P)
    assert out.getvalue().split("\n")[2].split(",")[0] == "0.0"

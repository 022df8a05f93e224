"""Tests of the restricted expression language (anisomesh.expr)."""
import numpy as np
import pytest

from anisomesh.errors import ExpressionError
from anisomesh.expr import compile_expression

X = np.linspace(-1.0, 2.0, 7)
Y = np.linspace(0.5, 3.0, 7)


@pytest.mark.parametrize("text, ref", [
    ("1 + 2*x - y/4", lambda x, y: 1 + 2 * x - y / 4),
    ("x**2 + y**0.5 - -x", lambda x, y: x ** 2 + y ** 0.5 + x),
    ("x % 0.3", lambda x, y: np.mod(x, 0.3)),
    ("sin(pi*x) + cos(y) + tan(0.1*x)", lambda x, y: np.sin(np.pi * x) + np.cos(y) + np.tan(0.1 * x)),
    ("asin(x/3) + acos(x/3) + atan(x) + atan2(y, x)",
     lambda x, y: np.arcsin(x / 3) + np.arccos(x / 3) + np.arctan(x) + np.arctan2(y, x)),
    ("sinh(x) + cosh(x) + tanh(x) + exp(-x) + log(y) + log10(y) + sqrt(y) + abs(x)",
     lambda x, y: np.sinh(x) + np.cosh(x) + np.tanh(x) + np.exp(-x) + np.log(y) + np.log10(y)
     + np.sqrt(y) + np.abs(x)),
    ("min(x, y, 0.5) + max(x, 0) + hypot(x, y) + floor(x) + ceil(y)",
     lambda x, y: np.minimum(np.minimum(x, y), 0.5) + np.maximum(x, 0) + np.hypot(x, y)
     + np.floor(x) + np.ceil(y)),
    ("clip(x, 0, 1) + where(x > 0, 1, 2)", lambda x, y: np.clip(x, 0, 1) + np.where(x > 0, 1, 2)),
    ("0.1 if x < 0.5 else 0.2", lambda x, y: np.where(x < 0.5, 0.1, 0.2)),
    ("0 < x <= 1", lambda x, y: ((0 < x) & (x <= 1)).astype(float)),
    ("x > 0 and y < 2 or not x != 2", lambda x, y: ((x > 0) & (y < 2) | (x == 2)).astype(float)),
    ("e + pi", lambda x, y: np.e + np.pi + 0 * x),
])
def test_values_match_numpy(text, ref):
    f = compile_expression(text)
    with np.errstate(all="ignore"):
        assert np.allclose(f(X, Y), ref(X, Y), equal_nan=True)


def test_constants_broadcast_to_input_shape():
    f = compile_expression("0.25")
    out = f(np.zeros((3, 4)), np.zeros((3, 4)))
    assert out.shape == (3, 4) and np.all(out == 0.25) and out.dtype == float
    assert compile_expression("x")(np.arange(3), 0.0).shape == (3,)
    out[0, 0] = 1.0  # a writable copy, not a broadcast view


def test_custom_names():
    f = compile_expression("r * t", names=("r", "t"))
    assert f(2.0, 3.0) == 6.0
    with pytest.raises(ExpressionError, match="unknown name"):
        compile_expression("x", names=("r",))
    with pytest.raises(TypeError):
        f(1.0)


def test_floating_point_trouble_is_not_an_exception():
    f = compile_expression("1/x + log(x)")
    out = f(np.array([0.0, -1.0, 1.0]), 0.0)
    assert np.isinf(out[0]) or np.isnan(out[0])
    assert np.isnan(out[1]) and out[2] == 1.0


@pytest.mark.parametrize("text, pattern", [
    ("x.real", r"attribute access .*'x\.real' at column 1"),
    ("y + x.__class__", r"attribute access .*at column 5"),
    ("x[0]", "subscript"),
    ("(lambda: 1)()", "only plain function names"),
    ("lambda: 1", "lambda"),
    ("[x for x in y]", "comprehension"),
    ("sum(t for t in x)", "comprehension|unknown function"),
    ("__import__('os')", r"unknown function .*'__import__'"),
    ("open('f')", "unknown function"),
    ("eval('1')", "unknown function"),
    ("z + 1", r"unknown name \(allowed: x, y, pi, e\): 'z' at column 1"),
    ("sin", "function used without a call"),
    ("'abc'", "only numbers"),
    ("True", "only numbers"),
    ("x ** 1000", "exponent larger than 100"),
    ("2 ** -500", "exponent larger than 100"),
    ("2 ** 2 ** 10", "nested exponent"),
    ("min(x)", r"min\(\) takes at least 2"),
    ("atan2(x)", r"atan2\(\) takes 2"),
    ("clip(x, lo=0, hi=1)", "keyword arguments"),
    ("max(*x)", "starred"),
    ("x @ y", "operator not allowed"),
    ("x // y", "operator not allowed"),
    ("x << 2", "operator not allowed"),
    ("~x", "operator not allowed"),
    ("x is y", "comparison not allowed"),
    ("x in y", "comparison not allowed"),
    ("(x, y)", "tuple"),
    ("(y := 2)", "assignment expression"),
    ("f'{x}'", "f-string"),
    ("x +* 2", r"syntax error at column \d+ near '\*"),
    ("x + ", "syntax error"),
    ("import os", "syntax error"),
    ("", "empty"),
])
def test_rejections_name_the_token(text, pattern):
    with pytest.raises(ExpressionError, match=pattern):
        compile_expression(text)


def test_rejects_non_strings_and_huge_input():
    with pytest.raises(ExpressionError):
        compile_expression(1.0)
    with pytest.raises(ExpressionError, match="longer"):
        compile_expression("x+" * 3000 + "1")
    with pytest.raises(ExpressionError):
        compile_expression("(" * 500 + "x" + ")" * 500)
    with pytest.raises(ExpressionError, match="nested too deeply|recursion"):
        compile_expression("-" * 3000 + "x")

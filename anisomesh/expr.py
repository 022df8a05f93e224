"""A restricted, vectorised expression language for size fields, e.g. ``0.01 + 0.2*abs(x-0.5)``.

The text is parsed with Python's :mod:`ast` and checked against a whitelist; nothing is ever
passed to ``eval``.  Allowed: numbers; the variable names given (default ``x``, ``y``) and
the constants ``pi``, ``e``; ``+ - * / ** %``, unary ``-``/``+``; comparisons (chained too),
``and``/``or``/``not``; ``a if c else b``; and the functions

    sin cos tan asin acos atan atan2 sinh cosh tanh exp log log10 sqrt abs
    min max hypot floor ceil clip where

evaluated elementwise with numpy (``min``/``max`` take two or more arguments and are
elementwise; ``clip(v, lo, hi)``; ``where(c, a, b)``; ``a if c else b`` is ``where``).
Rejected, with :class:`anisomesh.errors.ExpressionError` naming the token and its column:
attribute access, subscripts, lambdas, comprehensions, keyword arguments, calls of
anything else, other names, strings, and constant exponents above ``MAX_EXPONENT``.
Floating-point trouble (division by zero, log of a negative number) gives inf/NaN, which
the metric validation reports with the point where it happened.
"""
from __future__ import annotations

import ast
import operator
from typing import Callable, Dict, Sequence, Tuple

import numpy as np

from .errors import ExpressionError

MAX_LENGTH = 4000
MAX_EXPONENT = 100.0
CONSTANTS: Dict[str, float] = {"pi": float(np.pi), "e": float(np.e)}


def _nary(fn):
    def call(*args):
        out = args[0]
        for a in args[1:]:
            out = fn(out, a)
        return out
    return call


# name -> (numpy function, minimum arity, maximum arity or None for unbounded)
FUNCTIONS: Dict[str, Tuple[Callable, int, object]] = {
    "sin": (np.sin, 1, 1), "cos": (np.cos, 1, 1), "tan": (np.tan, 1, 1),
    "asin": (np.arcsin, 1, 1), "acos": (np.arccos, 1, 1), "atan": (np.arctan, 1, 1),
    "atan2": (np.arctan2, 2, 2),
    "sinh": (np.sinh, 1, 1), "cosh": (np.cosh, 1, 1), "tanh": (np.tanh, 1, 1),
    "exp": (np.exp, 1, 1), "log": (np.log, 1, 1), "log10": (np.log10, 1, 1),
    "sqrt": (np.sqrt, 1, 1), "abs": (np.abs, 1, 1),
    "min": (_nary(np.minimum), 2, None), "max": (_nary(np.maximum), 2, None),
    "hypot": (np.hypot, 2, 2), "floor": (np.floor, 1, 1), "ceil": (np.ceil, 1, 1),
    "clip": (np.clip, 3, 3), "where": (lambda c, a, b: np.where(c, a, b), 3, 3),
}

_BINOPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
           ast.Div: np.true_divide, ast.Pow: np.power, ast.Mod: np.mod}
_UNARY = {ast.USub: np.negative, ast.UAdd: operator.pos, ast.Not: np.logical_not}
_COMPARE = {ast.Lt: np.less, ast.LtE: np.less_equal, ast.Gt: np.greater,
            ast.GtE: np.greater_equal, ast.Eq: np.equal, ast.NotEq: np.not_equal}

Node = Callable[[Dict[str, np.ndarray]], np.ndarray]


class _Compiler:
    """Turns a checked AST into a tree of closures ``env -> ndarray``."""

    def __init__(self, text: str, names: Sequence[str]):
        self.text, self.names = text, tuple(names)

    def fail(self, node: ast.AST, what: str) -> ExpressionError:
        seg = ast.get_source_segment(self.text, node) or type(node).__name__
        col = getattr(node, "col_offset", 0) + 1
        return ExpressionError(f"expression {self.text!r}: {what} {seg!r} at column {col}")

    def compile(self, node: ast.AST) -> Node:
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            raise self.fail(node, f"{_describe(node)} is not allowed:")
        return method(node)

    def _Expression(self, node: ast.Expression) -> Node:
        return self.compile(node.body)

    def _Constant(self, node: ast.Constant) -> Node:
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(node, "only numbers are allowed, not")
        value = float(v)
        return lambda env: value

    def _Name(self, node: ast.Name) -> Node:
        name = node.id
        if name in self.names:
            return lambda env: env[name]
        if name in CONSTANTS:
            value = CONSTANTS[name]
            return lambda env: value
        if name in FUNCTIONS:
            raise self.fail(node, "function used without a call:")
        allowed = ", ".join(self.names + tuple(CONSTANTS))
        raise self.fail(node, f"unknown name (allowed: {allowed}):")

    def _BinOp(self, node: ast.BinOp) -> Node:
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise self.fail(node, "operator not allowed in")
        if isinstance(node.op, ast.Pow):
            self._check_exponent(node.right)
        left, right = self.compile(node.left), self.compile(node.right)
        return lambda env: op(left(env), right(env))

    def _check_exponent(self, node: ast.AST) -> None:
        """Reject constant exponents beyond MAX_EXPONENT (also ``-c`` and nested powers)."""
        inner = node.operand if isinstance(node, ast.UnaryOp) else node
        if isinstance(inner, ast.Constant) and isinstance(inner.value, (int, float)) \
                and not isinstance(inner.value, bool) and abs(float(inner.value)) > MAX_EXPONENT:
            raise self.fail(node, f"exponent larger than {MAX_EXPONENT:g}:")
        if isinstance(inner, ast.BinOp) and isinstance(inner.op, ast.Pow):
            raise self.fail(node, "nested exponent (a**b**c) is not allowed:")

    def _UnaryOp(self, node: ast.UnaryOp) -> Node:
        op = _UNARY.get(type(node.op))
        if op is None:
            raise self.fail(node, "operator not allowed in")
        operand = self.compile(node.operand)
        return lambda env: op(operand(env))

    def _BoolOp(self, node: ast.BoolOp) -> Node:
        fn = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        parts = [self.compile(v) for v in node.values]
        return lambda env: _nary(fn)(*(p(env) for p in parts))

    def _Compare(self, node: ast.Compare) -> Node:
        ops = []
        for op in node.ops:
            fn = _COMPARE.get(type(op))
            if fn is None:
                raise self.fail(node, "comparison not allowed in")
            ops.append(fn)
        terms = [self.compile(node.left)] + [self.compile(c) for c in node.comparators]

        def compare(env):
            values = [t(env) for t in terms]
            out = ops[0](values[0], values[1])
            for k in range(1, len(ops)):
                out = np.logical_and(out, ops[k](values[k], values[k + 1]))
            return out
        return compare

    def _IfExp(self, node: ast.IfExp) -> Node:
        test, body, orelse = self.compile(node.test), self.compile(node.body), self.compile(node.orelse)
        return lambda env: np.where(test(env), body(env), orelse(env))

    def _Call(self, node: ast.Call) -> Node:
        if not isinstance(node.func, ast.Name):
            raise self.fail(node.func, "only plain function names may be called, not")
        name = node.func.id
        if name not in FUNCTIONS:
            raise self.fail(node.func, f"unknown function (allowed: {', '.join(sorted(FUNCTIONS))}):")
        if node.keywords:
            raise self.fail(node.keywords[0].value, f"keyword arguments are not allowed in {name}():")
        for a in node.args:
            if isinstance(a, ast.Starred):
                raise self.fail(a, "starred arguments are not allowed:")
        fn, lo, hi = FUNCTIONS[name]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            want = f"{lo}" if lo == hi else (f"at least {lo}" if hi is None else f"{lo} to {hi}")
            raise self.fail(node, f"{name}() takes {want} argument(s), got {n}:")
        args = [self.compile(a) for a in node.args]
        return lambda env: fn(*(a(env) for a in args))


def _describe(node: ast.AST) -> str:
    kinds = {ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Lambda: "lambda",
             ast.ListComp: "comprehension", ast.SetComp: "comprehension",
             ast.DictComp: "comprehension", ast.GeneratorExp: "comprehension",
             ast.List: "list", ast.Tuple: "tuple", ast.Dict: "dict", ast.Set: "set",
             ast.JoinedStr: "f-string", ast.NamedExpr: "assignment expression",
             ast.Await: "await", ast.Yield: "yield", ast.Starred: "starred expression"}
    return kinds.get(type(node), type(node).__name__)


def _syntax_error(text: str, exc: SyntaxError) -> ExpressionError:
    col = exc.offset or 1
    line = exc.text if exc.text is not None else text
    rest = line[col - 1:].strip() if 0 < col <= len(line) else ""
    token = rest.split()[0] if rest else "end of text"
    return ExpressionError(f"expression {text!r}: syntax error at column {col} near {token!r} "
                           f"({exc.msg})")


class Expression:
    """A compiled expression: call with one array per name; result broadcast to their shape."""

    def __init__(self, text: str, names: Sequence[str], node: Node):
        self.text, self.names, self._node = text, tuple(names), node

    def __call__(self, *args) -> np.ndarray:
        if len(args) != len(self.names):
            raise TypeError(f"expression {self.text!r} takes {len(self.names)} arguments "
                            f"({', '.join(self.names)}), got {len(args)}")
        arrays = [np.asarray(a, dtype=float) for a in args]
        shape = np.broadcast_shapes(*(a.shape for a in arrays)) if arrays else ()
        with np.errstate(all="ignore"):
            out = self._node(dict(zip(self.names, arrays)))
        return np.array(np.broadcast_to(np.asarray(out, dtype=float), shape))

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"


def compile_expression(text: str, names: Sequence[str] = ("x", "y")) -> Expression:
    """Compile ``text`` into a vectorised callable ``f(*arrays) -> ndarray``.

    ``names`` are the variable names, in argument order.  Raises
    :class:`ExpressionError` (which token, which column) for anything outside the language
    described in the module docstring.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"expression must be a string, got {type(text).__name__}")
    bad = [n for n in names if not n.isidentifier() or n in CONSTANTS or n in FUNCTIONS]
    if bad:
        raise ExpressionError(f"invalid variable name(s) {bad}")
    if not text.strip():
        raise ExpressionError("expression is empty")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise _syntax_error(text.strip(), exc) from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(f"expression {text!r}: cannot parse ({exc})") from None
    try:
        node = _Compiler(text.strip(), names).compile(tree)
    except RecursionError:
        raise ExpressionError(f"expression {text!r}: nested too deeply") from None
    return Expression(text.strip(), names, node)

"""The orbit formula language: a safe parser of ξ̄(θ̄, ω̄) formulas into expression trees, their
symbolic derivatives and NumPy evaluation — nothing is ever evaluated as Python code."""

from __future__ import annotations

import ast
import math

import numpy as np

from vddo.exceptions import ConfigError

FUNCTIONS = (
    "sin",
    "cos",
    "tan",
    "exp",
    "log",
    "sqrt",
    "abs",
    "sign",
    "tanh",
    "sinh",
    "cosh",
    "arctan",
    "atan",
)
_VARS = {"theta_bar": "tb", "tb": "tb", "omega_bar": "wb", "wb": "wb"}
_CONSTS = {"pi": math.pi, "e": math.e}

# expression tree: ("num", c) | ("var", "tb"/"wb") | (op, a, b) op in + - * / ** | ("neg", a)
# | ("fn", name, a)


def parse_formula(text: str):
    """Parse a formula into an expression tree; raise ConfigError on anything not allowed."""
    if not isinstance(text, str) or not text.strip():
        raise ConfigError("orbit formula must be a non-empty string")
    if len(text) > 2000:
        raise ConfigError("orbit formula is longer than 2000 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ConfigError(f"orbit formula {text!r} is not valid syntax: {e.msg}") from None
    try:
        expr = _convert(tree.body, text)
        with np.errstate(all="ignore"):
            folded = simplify(expr)
    except RecursionError:
        raise ConfigError(f"orbit formula {text[:60]!r}... is nested too deeply") from None
    bad = _nonfinite_constant(folded)
    if bad is not None:
        raise ConfigError(
            f"orbit formula {text!r}: a constant part evaluates to {bad} (overflow or an "
            "undefined operation)"
        )
    return expr


def _nonfinite_constant(e):
    """The first non-finite folded constant of an expression tree, or None."""
    if e[0] == "num":
        return None if math.isfinite(e[1]) else e[1]
    for sub in e[1:]:
        if isinstance(sub, tuple):
            bad = _nonfinite_constant(sub)
            if bad is not None:
                return bad
    return None


def _convert(node, text):
    ops = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
    if (
        isinstance(node, ast.Constant)
        and isinstance(node.value, int | float)
        and not isinstance(node.value, bool)
    ):
        return ("num", float(node.value))
    if isinstance(node, ast.Name):
        if node.id in _VARS:
            return ("var", _VARS[node.id])
        if node.id in _CONSTS:
            return ("num", _CONSTS[node.id])
        raise ConfigError(
            f"orbit formula {text!r}: unknown name {node.id!r}; allowed variables: theta_bar, "
            f"omega_bar (tb, wb), constants: pi, e, functions: {', '.join(FUNCTIONS)}"
        )
    if isinstance(node, ast.BinOp) and type(node.op) in ops:
        return (ops[type(node.op)], _convert(node.left, text), _convert(node.right, text))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        a = _convert(node.operand, text)
        return ("neg", a) if isinstance(node.op, ast.USub) else a
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            what = ast.unparse(node.func)
            raise ConfigError(
                f"orbit formula {text!r}: call of {what!r} is not allowed; functions: "
                f"{', '.join(FUNCTIONS)}"
            )
        if len(node.args) != 1 or node.keywords:
            raise ConfigError(f"orbit formula {text!r}: {node.func.id} takes exactly one argument")
        name = "arctan" if node.func.id == "atan" else node.func.id
        return ("fn", name, _convert(node.args[0], text))
    raise ConfigError(
        f"orbit formula {text!r}: {type(node).__name__} ({ast.unparse(node)!r}) is not allowed; "
        "only numbers, theta_bar/omega_bar, + - * / ** and elementary functions"
    )


def derivative(e, x):
    """Symbolic ∂e/∂x of an expression tree."""
    k = e[0]
    if k == "num":
        return ("num", 0.0)
    if k == "var":
        return ("num", 1.0 if e[1] == x else 0.0)
    if k == "neg":
        return ("neg", derivative(e[1], x))
    if k in ("+", "-"):
        return (k, derivative(e[1], x), derivative(e[2], x))
    if k == "*":
        return ("+", ("*", derivative(e[1], x), e[2]), ("*", e[1], derivative(e[2], x)))
    if k == "/":
        a, b = e[1], e[2]
        return (
            "/",
            ("-", ("*", derivative(a, x), b), ("*", a, derivative(b, x))),
            ("**", b, ("num", 2.0)),
        )
    if k == "**":
        a, b = e[1], e[2]
        if b[0] == "num":  # d(a^c) = c a^(c-1) a'
            return ("*", ("*", ("num", b[1]), ("**", a, ("num", b[1] - 1.0))), derivative(a, x))
        # general: a^b (b' log a + b a'/a)
        return (
            "*",
            e,
            ("+", ("*", derivative(b, x), ("fn", "log", a)), ("/", ("*", b, derivative(a, x)), a)),
        )
    if k == "fn":
        f, a = e[1], e[2]
        da = derivative(a, x)
        outer = {
            "sin": ("fn", "cos", a),
            "cos": ("neg", ("fn", "sin", a)),
            "tan": ("+", ("num", 1.0), ("**", ("fn", "tan", a), ("num", 2.0))),
            "exp": ("fn", "exp", a),
            "log": ("/", ("num", 1.0), a),
            "sqrt": ("/", ("num", 0.5), ("fn", "sqrt", a)),
            "abs": ("fn", "sign", a),
            "sign": ("num", 0.0),
            "tanh": ("-", ("num", 1.0), ("**", ("fn", "tanh", a), ("num", 2.0))),
            "sinh": ("fn", "cosh", a),
            "cosh": ("fn", "sinh", a),
            "arctan": ("/", ("num", 1.0), ("+", ("num", 1.0), ("**", a, ("num", 2.0)))),
        }[f]
        return ("*", outer, da)
    raise AssertionError(k)


def simplify(e):
    """Fold constants and drop ×0, ×1, +0 so derived formulas stay small."""
    k = e[0]
    if k in ("num", "var"):
        return e
    if k == "neg":
        a = simplify(e[1])
        return ("num", -a[1]) if a[0] == "num" else ("neg", a)
    if k == "fn":
        a = simplify(e[2])
        if a[0] == "num":
            return ("num", float(evaluate(("fn", e[1], a), 0.0, 0.0)))
        return ("fn", e[1], a)
    a, b = simplify(e[1]), simplify(e[2])
    if a[0] == "num" and b[0] == "num":
        return ("num", float(evaluate((k, a, b), 0.0, 0.0)))
    zero = ("num", 0.0)
    one = ("num", 1.0)
    if k == "*":
        if a == zero or b == zero:
            return zero
        if a == one:
            return b
        if b == one:
            return a
    if k == "+":
        if a == zero:
            return b
        if b == zero:
            return a
    if k == "-" and b == zero:
        return a
    if k == "**" and b == one:
        return a
    if k == "/" and b == one:
        return a
    return (k, a, b)


_NP = {
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "sign": np.sign,
    "tanh": np.tanh,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "arctan": np.arctan,
}


def evaluate(e, tb, wb):
    """Evaluate an expression tree with numpy at (θ̄, ω̄) (arrays broadcast)."""
    k = e[0]
    if k == "num":
        return np.full(np.broadcast(np.asarray(tb), np.asarray(wb)).shape, e[1])
    if k == "var":
        return np.asarray(tb if e[1] == "tb" else wb, float) + 0.0 * np.asarray(
            wb if e[1] == "tb" else tb, float
        )
    if k == "neg":
        return -evaluate(e[1], tb, wb)
    if k == "fn":
        return _NP[e[1]](evaluate(e[2], tb, wb))
    a, b = evaluate(e[1], tb, wb), evaluate(e[2], tb, wb)
    with np.errstate(all="ignore"):
        if k == "+":
            return a + b
        if k == "-":
            return a - b
        if k == "*":
            return a * b
        if k == "/":
            return a / b
        return np.power(a, b)


def tape(e, ops: dict[str, int]) -> tuple[list[int], list[float]]:
    """The expression tree ``e`` as a postfix tape for the compiled core
    (``vddo/core/tape.hpp``): (operation codes, the numbers in the order the ``num`` codes take
    them); ``ops`` maps the operation names (``_core.TapeOp``'s: num, theta, omega, neg, add,
    sub, mul, div, pow and the functions of the trees) to their codes."""
    names = {"+": "add", "-": "sub", "*": "mul", "/": "div", "**": "pow"}
    code: list[int] = []
    values: list[float] = []

    def emit(n) -> None:
        k = n[0]
        if k == "num":
            code.append(ops["num"])
            values.append(float(n[1]))
        elif k == "var":
            code.append(ops["theta" if n[1] == "tb" else "omega"])
        elif k == "neg":
            emit(n[1])
            code.append(ops["neg"])
        elif k == "fn":
            emit(n[2])
            code.append(ops[n[1]])
        else:
            emit(n[1])
            emit(n[2])
            code.append(ops[names[k]])

    emit(e)
    return code, values

"""Parameter expressions: a small arithmetic language, read without running any code.

A numeric field of a vehicle description may be an expression in the declared parameters
(``"-b_4"``, ``"m_T + 2*m_1"``). Its text is parsed by :mod:`ast` and the SymPy expression is
built node by node from a whitelist: nothing is evaluated as Python and SymPy never reads the
text. The grammar::

    expression := number | name | pi | "(" expression ")" | ("+" | "-") expression
                | expression ("+" | "-" | "*" | "/") expression
                | expression "**" exponent
                | f "(" expression ")"                           f: sqrt sin cos tan exp log abs
                | m "(" expression "," expression {"," expression} ")"          m: min max
    exponent   := an expression without names

A number is a finite int or float literal; a float stands for the exact rational it spells
(``2.15`` is 43/20). A name is a declared parameter. Anything else (attributes, other calls,
keywords, subscripts, strings, comparisons, conditionals, lambdas, …) is refused, naming it.

Every node is also evaluated in floats, at the parameters' values where they have them, so an
expression that overflows, divides by zero or leaves the reals is refused before SymPy computes
with it. ``exp`` of an expression with ``log`` or ``exp`` is refused as well: SymPy would turn
``exp(n*log(x))`` into a power beyond the exponent limit, and evaluate an exponential of an
exponential at other parameter values (a runtime override) to unbounded precision. The limits
below keep reading and deriving bounded; a real vehicle needs a fraction of each.
"""

from __future__ import annotations

import ast
import math
import operator
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy

from .errors import InputError

#: Characters of one expression: a field is a handful of parameters (``b_31 + 0.5*b_32``).
MAX_LENGTH = 400
#: Numbers, names, operations and calls in one expression.
MAX_NODES = 200
#: Nesting of operations and calls (a chain ``a + b - c`` or ``a*b/c`` is one level).
MAX_DEPTH = 32
#: Largest exponent, and largest product of the exponents of nested powers, each counted as at
#: least 1: vehicle mechanics is quadratic; ``9**9**9**9`` and ``x**1e9`` are refused at once.
MAX_EXPONENT = 8
#: Terms one expression may expand to (an upper bound, :func:`expanded_terms`): SymPy expands
#: every field into the energies, where a sum raised to a power multiplies the work.
MAX_TERMS = 64
#: Terms the energies of one vehicle may expand to (``mechanics.derive`` refuses more before
#: expanding them): the derivation's work grows with them. The paper truck has 138; twelve
#: bodies pinned to one tractor on 20 axles 703; nine bodies pinned one behind the other on 20
#: axles 3536; ten such bodies are refused (the README gives the derivation times).
MAX_DERIVED_TERMS = 4000

Function = tuple[Callable, Callable]
#: The functions of one argument: how SymPy builds each and how a float evaluates it.
FUNCTIONS: Mapping[str, Function] = {
    "sqrt": (sympy.sqrt, math.sqrt), "sin": (sympy.sin, math.sin),
    "cos": (sympy.cos, math.cos), "tan": (sympy.tan, math.tan),
    "exp": (sympy.exp, math.exp), "log": (sympy.log, math.log), "abs": (sympy.Abs, abs)}
#: The functions of two or more arguments.
VARIADIC: Mapping[str, Function] = {"min": (sympy.Min, min), "max": (sympy.Max, max)}
CONSTANTS: Mapping[str, tuple[sympy.Expr, float]] = {"pi": (sympy.pi, math.pi)}
#: The language's own names: no parameter may be called so.
NAMES = frozenset({*FUNCTIONS, *VARIADIC, *CONSTANTS})

ALLOWED = ("an expression of numbers, the declared parameters, + - * / ** (exponent a number, "
           f"at most {MAX_EXPONENT}), parentheses, pi, {' '.join(FUNCTIONS)} (one argument) "
           f"and {' '.join(VARIADIC)} (two or more)")


@dataclass(frozen=True)
class Language:
    """The names an expression may call or use, and how large it may be."""

    functions: Mapping[str, Function]
    variadic: Mapping[str, Function]
    constants: Mapping[str, tuple[sympy.Expr, float]]
    max_length: int
    max_nodes: int
    max_depth: int
    max_exponent: int
    max_terms: int


#: What the fields of a vehicle description are written in.
DESCRIPTION = Language(FUNCTIONS, VARIADIC, CONSTANTS, MAX_LENGTH, MAX_NODES, MAX_DEPTH,
                       MAX_EXPONENT, MAX_TERMS)

#: SymPy's ``str`` of what the derivation makes of such fields (the intermediate form): also
#: its spellings ``Abs``, ``Min``, ``Max``, ``E``. An expanded matrix entry has up to all the
#: energies' terms and nests a sum of products of powers per level of a field; it multiplies
#: up to three fields (mass × lever arm × lever arm), each of a degree in one parameter of at
#: most MAX_EXPONENT per occurrence of the name (``x**8*x**8`` is x¹⁶).
PRINTED = Language({**FUNCTIONS, "Abs": FUNCTIONS["abs"]},
                   {**VARIADIC, "Min": VARIADIC["min"], "Max": VARIADIC["max"]},
                   {**CONSTANTS, "E": (sympy.E, math.e)},
                   max_length=2_000_000, max_nodes=1_000_000, max_depth=4 * MAX_DEPTH,
                   max_exponent=3 * MAX_EXPONENT * MAX_NODES, max_terms=MAX_DERIVED_TERMS)

#: How a refused piece of syntax is named, by its node type.
_PIECES = {
    ast.Attribute: "an attribute access", ast.Subscript: "a subscript",
    ast.Lambda: "a lambda", ast.IfExp: "a conditional expression",
    ast.Compare: "a comparison", ast.BoolOp: "a boolean operation",
    ast.NamedExpr: "an assignment expression", ast.Starred: "a starred expression",
    ast.ListComp: "a comprehension", ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension", ast.GeneratorExp: "a comprehension",
    ast.JoinedStr: "an f-string", ast.List: "a list", ast.Tuple: "a tuple", ast.Set: "a set",
    ast.Dict: "a dict", ast.Await: "an await", ast.Slice: "a slice",
}
_CONSTANT_KINDS = {bool: "a boolean", str: "a string", bytes: "a string",
                   complex: "a complex number"}
_OPERATORS = {ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.LShift: "<<",
              ast.RShift: ">>", ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^",
              ast.Not: "not", ast.Invert: "~"}
_ARITHMETIC = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
               ast.Div: operator.truediv}
_NOT_FINITE = (sympy.zoo, sympy.oo, -sympy.oo, sympy.nan)


def parse_field(field: str, text: object, symbols: Mapping[str, sympy.Symbol],
                values: Mapping[str, float]) -> tuple[sympy.Expr, float]:
    """A description field's expression in the parameters ``symbols`` and its value at
    ``values`` (one for each name); InputError naming ``field`` and the offending piece."""
    term = _Builder(field, text, symbols, values, DESCRIPTION).build()
    return term.expr, term.value


def parse_printed(field: str, text: object, symbols: Mapping[str, sympy.Symbol]) -> sympy.Expr:
    """SymPy's ``str`` of an expression the generator derived, back as SymPy."""
    return _Builder(field, text, symbols, {}, PRINTED).build().expr


def expanded_terms(expr: sympy.Basic) -> int:
    """An upper bound on the terms of ``sympy.expand(expr)``, found without expanding.

    Sums add, products multiply; a power ``b**e`` has as many terms as the multinomial
    expansion of ``b`` to the integer part n ≥ 1 of |e|, C(t + n − 1, n); any other
    operation, a function say, counts as the sum of its arguments, which SymPy expands too.
    The bound of a node is never below its parts', so bounding the whole bounds them all."""
    if isinstance(expr, sympy.Mul):
        return math.prod(expanded_terms(a) for a in expr.args)
    if isinstance(expr, sympy.Pow) and expr.exp.is_Number:
        n = max(1, math.floor(abs(expr.exp)))
        return math.comb(expanded_terms(expr.base) + n - 1, n)
    return sum(expanded_terms(a) for a in expr.args) if expr.args else 1


@dataclass(frozen=True)
class _Term:
    """A built node: its SymPy expression and float value (None: it has a name without one)."""

    expr: sympy.Expr
    value: float | None


class _Builder:
    """Builds one expression's SymPy form and float value from its syntax tree."""

    def __init__(self, field: str, text: object, symbols: Mapping[str, sympy.Symbol],
                 values: Mapping[str, float], language: Language):
        self.field, self.text, self.language = field, text, language
        self.symbols, self.values = symbols, values

    def refuse(self, piece: str, expected: str = ALLOWED):
        text = self.text
        shown = text if len(text) <= 80 else f"{text[:60]}… ({len(text)} characters)"
        raise InputError(self.field, shown, f"{expected}, not {piece}")

    def build(self) -> _Term:
        if not isinstance(self.text, str):
            raise InputError(self.field, self.text, "an expression in a string")
        limits = self.language
        if len(self.text) > limits.max_length:
            self.refuse(f"{len(self.text)} characters",
                        f"an expression of at most {limits.max_length} characters")
        try:
            with warnings.catch_warnings():     # the tokenizer's (an invalid escape, …):
                warnings.simplefilter("ignore")             # a refusal says more
                tree = ast.parse(self.text, mode="eval")
        except SyntaxError as error:
            self.refuse(f"text that does not parse ({error.msg})")
        except ValueError as error:                     # null bytes, on older Pythons
            self.refuse(f"text that does not parse ({error})")
        except (RecursionError, MemoryError):
            self.refuse("text nested too deeply to parse",
                        f"an expression nested at most {limits.max_depth} deep")
        nodes = sum(isinstance(node, ast.expr) for node in ast.walk(tree))
        if nodes > limits.max_nodes:
            self.refuse(f"{nodes} of them", f"an expression of at most {limits.max_nodes} "
                                            "numbers, names, operations and calls")
        term = self.node(tree.body, depth=1, degree=1.0)
        if term.expr.has(*_NOT_FINITE):
            self.refuse(f"`{term.expr}`, which is not finite", "an expression with a finite "
                                                               "value")
        if term.expr.has(sympy.I):
            self.refuse(f"`{term.expr}`, which is not real", "an expression with a real value")
        terms = expanded_terms(term.expr)
        if terms > limits.max_terms:
            self.refuse(f"one of up to {terms}", "an expression that expands to at most "
                                                 f"{limits.max_terms} terms")
        return term

    def segment(self, node: ast.AST) -> str:
        text = ast.get_source_segment(self.text, node) or type(node).__name__
        return text if len(text) <= 40 else f"{text[:37]}..."

    def node(self, node: ast.expr, depth: int, degree: float) -> _Term:
        """Build ``node``; ``degree``: the product of the exponents of the powers whose base
        holds it."""
        if depth > self.language.max_depth:
            self.refuse(f"`{self.segment(node)}` at depth {depth}",
                        f"an expression nested at most {self.language.max_depth} deep")
        if isinstance(node, ast.Constant):
            return self.number(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.node(node.operand, depth + 1, degree)
            if isinstance(node.op, ast.UAdd):
                return operand
            return _Term(-operand.expr, None if operand.value is None else -operand.value)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
            return self.chain(node, (ast.Add, ast.Sub), depth, degree)
        if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
            return self.chain(node, (ast.Mult, ast.Div), depth, degree)
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            return self.power(node, depth, degree)
        if isinstance(node, ast.Call):
            return self.call(node, depth, degree)
        if isinstance(node, (ast.UnaryOp, ast.BinOp)):
            self.refuse(f"the operator `{_OPERATORS[type(node.op)]}` in `{self.segment(node)}`")
        self.refuse(f"{_PIECES.get(type(node), 'the construct')} `{self.segment(node)}`")

    def number(self, node: ast.Constant) -> _Term:
        literal = node.value
        if isinstance(literal, bool) or not isinstance(literal, (int, float)):
            self.refuse(f"{_CONSTANT_KINDS.get(type(literal), 'the constant')} "
                        f"`{self.segment(node)}`")
        try:
            value = float(literal)
        except OverflowError:                           # an int beyond the floats
            value = math.inf
        if not math.isfinite(value):
            self.refuse(f"the number `{self.segment(node)}`, beyond the range of a float")
        exact = sympy.Integer(literal) if isinstance(literal, int) else \
            sympy.Rational(repr(literal))
        return _Term(exact, value)

    def name(self, node: ast.Name) -> _Term:
        if node.id in self.symbols:
            return _Term(self.symbols[node.id], self.values.get(node.id))
        if node.id in self.language.constants:
            return _Term(*self.language.constants[node.id])
        if node.id in self.language.functions or node.id in self.language.variadic:
            self.refuse(f"the function `{node.id}` without its arguments")
        self.refuse(f"the undeclared name `{node.id}`",
                    f"{ALLOWED}; the parameters are {sorted(self.symbols)}")

    def chain(self, node: ast.BinOp, ops: tuple, depth: int, degree: float) -> _Term:
        """A left-leaning chain ``a + b - c`` or ``a * b / c``: its operands are gathered in a
        loop (a long chain does not recurse), built as one SymPy sum or product, and folded
        left to right in floats as Python would."""
        chain, start = [], node
        while isinstance(start, ast.BinOp) and isinstance(start.op, ops):
            chain.append((start.op, start.right))
            start = start.left
        chain.append((None, start))
        operands = [(op, self.node(operand, depth + 1, degree)) for op, operand in reversed(chain)]
        if ast.Add in ops:
            expr = sympy.Add(*(-t.expr if isinstance(op, ast.Sub) else t.expr
                               for op, t in operands))
        else:
            if any(isinstance(op, ast.Div) and t.expr == 0 for op, t in operands):
                self.refuse(f"`{self.segment(node)}`, a division by zero",
                            "an expression that does not divide by zero")
            expr = sympy.Mul(*(1 / t.expr if isinstance(op, ast.Div) else t.expr
                               for op, t in operands))

        def value() -> float:
            result = operands[0][1].value
            for op, t in operands[1:]:
                result = _ARITHMETIC[type(op)](result, t.value)
            return result
        return _Term(expr, self.evaluate(node, [t for _, t in operands], value))

    def power(self, node: ast.BinOp, depth: int, degree: float) -> _Term:
        exponent = self.node(node.right, depth + 1, 1.0)
        if exponent.expr.free_symbols:
            self.refuse(f"the exponent `{self.segment(node.right)}`, which has a parameter",
                        f"{ALLOWED}; an exponent is a number")
        degree *= max(1.0, abs(exponent.value))
        if degree > self.language.max_exponent:
            self.refuse(f"the power `{self.segment(node)}`, of degree {degree:g}",
                        f"exponents of at most {self.language.max_exponent}, their product "
                        "over nested powers too")
        base = self.node(node.left, depth + 1, degree)
        if base.expr == 0 and exponent.value < 0:
            self.refuse(f"`{self.segment(node)}`, a division by zero",
                        "an expression that does not divide by zero")
        return _Term(base.expr ** exponent.expr,
                     self.evaluate(node, [base], lambda: base.value ** exponent.value))

    def call(self, node: ast.Call, depth: int, degree: float) -> _Term:
        if not isinstance(node.func, ast.Name):
            self.refuse(f"{_PIECES.get(type(node.func), 'a call to')} "
                        f"`{self.segment(node.func)}`")
        name = node.func.id
        one = name in self.language.functions
        if not one and name not in self.language.variadic:
            self.refuse(f"a call to `{name}`")
        if node.keywords:
            self.refuse(f"a keyword argument `{self.segment(node.keywords[0])}` of `{name}`")
        for arg in node.args:
            if isinstance(arg, ast.Starred):
                self.refuse(f"a starred argument `{self.segment(arg)}` of `{name}`")
        if len(node.args) != 1 if one else len(node.args) < 2:
            self.refuse(f"`{self.segment(node)}`: `{name}` takes "
                        f"{'one argument' if one else 'two or more arguments'}")
        args = [self.node(a, depth + 1, degree) for a in node.args]
        symbolic, numeric = (self.language.functions if one else self.language.variadic)[name]
        if symbolic is sympy.exp and args[0].expr.has(sympy.exp, sympy.log):
            self.refuse(f"`{self.segment(node)}`, an exp of an exp or a log",
                        f"{ALLOWED}; a power is written with **")
        expr = symbolic(*(a.expr for a in args))
        if not one:  # SymPy's Min/Max may factor out an inner Max/Min left unevaluated
            expr = expr.doit()  # (Max(Min(x, 0), Min(x, 1)) → Min(x, Max(0, 1)) → Min(1, x))
        return _Term(expr, self.evaluate(node, args, lambda: numeric(*(a.value for a in args))))

    def evaluate(self, node: ast.expr, operands: list[_Term],
                 value: Callable[[], float]) -> float | None:
        """The node's float ``value()``, refused where it overflows, divides by zero, leaves
        the reals or is undefined; None where an operand has none."""
        if any(t.value is None for t in operands):
            return None
        try:
            result = value()
        except ZeroDivisionError:
            problem = "divides by zero"
        except OverflowError:
            problem = "overflows"
        except ValueError:
            problem = "is undefined"
        else:
            if isinstance(result, complex):
                problem = "is not real"
            elif not math.isfinite(result):
                problem = "overflows"
            else:
                return float(result)
        self.refuse(f"`{self.segment(node)}`, which {problem} there",
                    "an expression with a finite real value at the parameters' values")

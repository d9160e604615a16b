"""The expression language of numeric fields: what it builds, what it refuses, and that reading
never runs code nor hangs.

Refusals are asserted on the InputError's field and on the words naming the offending piece.
Every hostile input runs under a hang guard (HANG_GUARD_S, generous: it catches a hang, it does
not measure speed). Hypothesis examples are few by default; a profile named in
HYPOTHESIS_PROFILE, loaded by the test configuration, decides instead.
"""

import builtins
import copy
import dataclasses
import json
import math
import os
import time

import mpmath
import pytest
import sympy
from guards import guard_each_test
from hypothesis import assume, event, example, given, settings
from hypothesis import strategies as st
from vbigen.modelgen import expressions
from vbigen.modelgen.description import load_description, parse_description
from vbigen.modelgen.errors import InputError
from vbigen.modelgen.expressions import (
    MAX_DEPTH,
    MAX_DERIVED_TERMS,
    MAX_LENGTH,
    MAX_NODES,
    MAX_TERMS,
    expanded_terms,
    parse_field,
    parse_printed,
)
from vbigen.modelgen.ir import ModelIR, to_ir
from vbigen.modelgen.mechanics import derive
from vbigen.modelgen.render import render_vehicle


@pytest.fixture(autouse=True)
def _guarded(request):
    """Every input of this module under the memory cap and an alarm (tests/guards.py)."""
    with guard_each_test(request):
        yield


HANG_GUARD_S = 5.0


def fuzz_settings(examples: int) -> settings:
    """``examples`` per fuzz test, unless a Hypothesis profile is chosen."""
    if os.environ.get("HYPOTHESIS_PROFILE"):
        return settings(deadline=None)
    return settings(max_examples=examples, deadline=None)


NAMES = ("m", "x1", "x2")
SYMBOLS = {n: sympy.Symbol(n, real=True) for n in NAMES}
m, x1, x2 = SYMBOLS.values()
VALUES = {"m": 12000.0, "x1": 1.5, "x2": 2.5}


def truck() -> dict:
    """A valid two-axle truck whose numeric fields take the texts under test."""
    return {
        "name": "truck",
        "parameters": dict(VALUES),
        "bodies": [{"name": "body", "mass": "m", "pitch_inertia": 30000.0}],
        "suspensions": [
            {"name": "s1", "body": "body", "position": "-x1", "stiffness": 5e5,
             "damping": 1e4},
            {"name": "s2", "body": "body", "position": "x2", "stiffness": 1e6}],
        "axles": [
            {"name": "a1", "suspension": "s1", "unsprung_mass": 600.0, "tyre_stiffness": 1.75e6},
            {"name": "a2", "suspension": "s2", "unsprung_mass": 900.0, "tyre_stiffness": 3.5e6,
             "tyre_damping": 0.0}]}


# --- what it builds ---------------------------------------------------------------------------

# (text, SymPy expression, value at VALUES)
VALID = [
    ("m", m, 12000.0),
    ("-x1", -x1, -1.5),
    ("+x1", x1, 1.5),
    ("((x1))", x1, 1.5),
    ("(" * 199 + "x1" + ")" * 199, x1, 1.5),          # parentheses are no nesting
    ("2.15", sympy.Rational(43, 20), 2.15),
    ("1.75e6", sympy.Integer(1750000), 1.75e6),
    ("1e-3", sympy.Rational(1, 1000), 1e-3),
    ("m + 2*x1 - 3/4", m + 2 * x1 - sympy.Rational(3, 4), 12002.25),
    ("x1 - x2 - m", x1 - x2 - m, -12001.0),
    ("m / x1 / x2", m / (x1 * x2), 3200.0),
    ("x1**2", x1 ** 2, 2.25),
    ("x1**-1", 1 / x1, 1 / 1.5),
    ("x1**0.5", sympy.sqrt(x1), math.sqrt(1.5)),
    ("x1**(1/3)", x1 ** sympy.Rational(1, 3), 1.5 ** (1 / 3)),
    ("(x1**2)**4", x1 ** 8, 1.5 ** 8),
    ("2**-3", sympy.Rational(1, 8), 0.125),
    ("2**pi", 2 ** sympy.pi, 2 ** math.pi),
    ("sqrt(x1**2 + x2**2)", sympy.sqrt(x1 ** 2 + x2 ** 2), math.hypot(1.5, 2.5)),
    ("sin(pi/6) * m", m / 2, 6000.0),
    ("cos(x1) + tan(x2)", sympy.cos(x1) + sympy.tan(x2), math.cos(1.5) + math.tan(2.5)),
    ("exp(1)", sympy.E, math.e),
    ("exp(-x1) * log(m)", sympy.exp(-x1) * sympy.log(m), math.exp(-1.5) * math.log(12000)),
    ("abs(x1 - x2)", sympy.Abs(x1 - x2), 1.0),
    ("min(m, x1, 3)", sympy.Min(m, x1, 3), 1.5),
    ("max(x1, x2)", sympy.Max(x1, x2), 2.5),
]


@pytest.mark.parametrize(("text", "expr", "value"), VALID, ids=[v[0] for v in VALID])
def test_valid_expressions_build_their_sympy_form_and_value(text, expr, value):
    built, number = parse_field("f", text, SYMBOLS, VALUES)
    assert sympy.simplify(built - expr) == 0
    assert number == pytest.approx(value, rel=1e-14)


def test_floats_are_the_exact_rationals_they_spell():
    """As sympify(rational=True) read them before: no binary float enters the model."""
    expr, _ = parse_field("f", "0.1*m + 2.15", SYMBOLS, VALUES)
    assert expr == sympy.Rational(1, 10) * m + sympy.Rational(43, 20)
    assert not expr.atoms(sympy.Float)


# --- what it refuses --------------------------------------------------------------------------

#: The fields of ``truck`` the hostile texts are put in, in turn.
FIELDS = ["bodies[0].mass", "bodies[0].pitch_inertia", "suspensions[0].position",
          "suspensions[1].stiffness", "suspensions[0].damping", "axles[0].unsprung_mass",
          "axles[1].tyre_stiffness", "axles[1].tyre_damping"]

# (id, text, words the message must hold)
HOSTILE = [
    # running code
    ("os.system through __import__", "__import__('os').system('true') + 4000",
     "not an attribute access `__import__('os').system`"),
    ("__import__", "__import__('os')", "not a call to `__import__`"),
    ("exec", "exec('x = 1')", "not a call to `exec`"),
    ("eval", "eval('4000')", "not a call to `eval`"),
    ("open", "open('/etc/passwd')", "not a call to `open`"),
    ("compile", "compile('1', 'f', 'eval')", "not a call to `compile`"),
    ("getattr", "getattr(m, 'real')", "not a call to `getattr`"),
    ("globals", "globals()", "not a call to `globals`"),
    ("breakpoint", "breakpoint()", "not a call to `breakpoint`"),
    ("a SymPy function", "Abs(m)", "not a call to `Abs`"),
    ("a parameter called", "m(1)", "not a call to `m`"),
    ("a number called", "(2)(3)", "not a call to `2`"),
    ("a dunder attribute", "().__class__", "not an attribute access `().__class__`"),
    ("the subclasses trick", "().__class__.__bases__[0].__subclasses__()",
     "not an attribute access `().__class__.__bases__[0].__subclasses__`"),
    ("an attribute of a parameter", "m.real", "not an attribute access `m.real`"),
    ("os.system", "os.system('ls')", "not an attribute access `os.system`"),
    ("a lambda", "lambda: 0", "not a lambda `lambda: 0`"),
    ("a lambda called", "(lambda: __import__('os'))()",
     "not a lambda `lambda: __import__('os')`"),
    ("a list comprehension", "[c for c in ()]", "not a comprehension `[c for c in ()]`"),
    ("a dict comprehension", "{c: 1 for c in ()}", "not a comprehension"),
    ("a generator", "sum(c for c in ())", "not a call to `sum`"),
    ("a generator argument", "sqrt(c for c in ())", "not a comprehension `(c for c in ())`"),
    ("an f-string", "f'{m}'", "not an f-string `f'{m}'`"),
    ("a walrus", "(y := 4000)", "not an assignment expression `y := 4000`"),
    ("a conditional", "m if m else x1", "not a conditional expression `m if m else x1`"),
    ("a comparison", "m > 1", "not a comparison `m > 1`"),
    ("a boolean operation", "m and x1", "not a boolean operation `m and x1`"),
    ("not", "not m", "not the operator `not` in `not m`"),
    ("~", "~m", "not the operator `~` in `~m`"),
    ("^ for a power", "m ^ 2", "not the operator `^` in `m ^ 2`"),
    ("%", "m % 3", "not the operator `%` in `m % 3`"),
    ("//", "m // 3", "not the operator `//` in `m // 3`"),
    ("@", "m @ x1", "not the operator `@` in `m @ x1`"),
    ("a subscript", "m[0]", "not a subscript `m[0]`"),
    ("a list", "[m]", "not a list `[m]`"),
    ("a tuple", "m, x1", "not a tuple `m, x1`"),
    ("a dict", "{}", "not a dict `{}`"),
    ("a string", "'4000'", "not a string `'4000'`"),
    ("bytes", "b'4000'", "not a string `b'4000'`"),
    ("a boolean", "True", "not a boolean `True`"),
    ("None", "None", "not the constant `None`"),
    ("an ellipsis", "...", "not the constant `...`"),
    ("a complex number", "m*1j", "not a complex number `1j`"),
    ("an await", "await m", "not an await `await m`"),
    ("a starred argument", "max(*[m, x1])", "not a starred argument `*[m, x1]` of `max`"),
    ("a keyword argument", "sqrt(x=m)", "not a keyword argument `x=m` of `sqrt`"),
    ("two arguments of sqrt", "sqrt(m, x1)", "`sqrt` takes one argument"),
    ("no argument", "sqrt()", "`sqrt` takes one argument"),
    ("min of one", "min(m)", "`min` takes two or more arguments"),
    ("a bare function", "sqrt", "not the function `sqrt` without its arguments"),
    # names SymPy or Python would have read as something
    ("E", "E", "not the undeclared name `E`"),
    ("I", "I", "not the undeclared name `I`"),
    ("S", "S", "not the undeclared name `S`"),
    ("oo", "oo", "not the undeclared name `oo`"),
    ("nan", "nan", "not the undeclared name `nan`"),
    ("zoo", "zoo", "not the undeclared name `zoo`"),
    ("gravity", "m*g", "not the undeclared name `g`"),
    ("__builtins__", "__builtins__", "not the undeclared name `__builtins__`"),
    ("Symbol", "Symbol", "not the undeclared name `Symbol`"),
    ("an unknown parameter", "m + m_cargo", "not the undeclared name `m_cargo`"),
    # sizes
    ("9**9**9**9", "9**9**9**9", "not the power `9**9`, of degree 9"),
    ("a huge exponent", "m**1e9", "not the power `m**1e9`, of degree 1e+09"),
    ("a parameter exponent", "2**m", "not the exponent `m`, which has a parameter"),
    ("nested powers", "(m**2)**5", "of degree 10"),
    ("a power of a root of a power", "sqrt(m**8)**2", "of degree 16"),
    ("an exp of a log", "exp(100*log(m))", "an exp of an exp or a log"),
    ("an exp of an exp", "exp(exp(exp(exp(-x1))))", "not `exp(exp(-x1))`, an exp of an exp"),
    ("10 000 parentheses", "(" * 10000 + "m" + ")" * 10000,
     f"at most {MAX_LENGTH} characters, not 20001 characters"),
    ("a 20 000-term sum", "+".join(["m"] * 20000), "not 39999 characters"),
    ("too many nodes", "m" + "+m" * 199, f"at most {MAX_NODES} numbers, names, operations"),
    ("deep negation", "-" * 100 + "m", f"an expression nested at most {MAX_DEPTH} deep"),
    ("deep calls", "sqrt(" * 40 + "m" + ")" * 40, f"nested at most {MAX_DEPTH} deep"),
    ("a power of a long sum", "(m + x1 + x2 + 1)**8",
     f"an expression that expands to at most {MAX_TERMS} terms, not one of up to 165"),
    ("1e999", "1e999", "not the number `1e999`, beyond the range of a float"),
    ("-1e999", "-1e999", "beyond the range of a float"),
    ("an int beyond the floats", "1" + "0" * 309, "beyond the range of a float"),
    # values at the default parameters
    ("log(-1)", "log(-1)", "not `log(-1)`, which is undefined there"),
    ("log(0)", "log(0)", "not `log(0)`, which is undefined there"),
    ("sqrt of a negative", "sqrt(-m)", "not `sqrt(-m)`, which is undefined there"),
    ("a division by zero", "m/0", "not `m/0`, a division by zero"),
    ("a division by a difference of one parameter", "m/(x1 - x1)", "a division by zero"),
    ("a division by an exact zero", "1/(0.1 + 0.2 - 0.3)", "a division by zero"),
    ("0**-1", "0**-1", "not `0**-1`, a division by zero"),
    ("a division by zero at the defaults", "m/(x2 - x1 - 1)", "which divides by zero there"),
    ("an overflow", "exp(1000)", "not `exp(1000)`, which overflows there"),
    ("an overflow of a product", "m**8*1e300", "which overflows there"),
    ("a pole", "tan(pi/2)", "not `zoo`, which is not finite"),
    ("a complex root", "(-8)**(1/3)", "not `(-8)**(1/3)`, which is not real there"),
    # text that is not an expression
    ("an incomplete expression", "m *", "not text that does not parse (invalid syntax)"),
    ("empty", "", "not text that does not parse"),
    ("blank", "   ", "not text that does not parse"),
    ("a null byte", "m\0", "not text that does not parse"),
    ("a statement", "import os", "not text that does not parse (invalid syntax)"),
    ("two statements", "m; import os", "not text that does not parse"),
    ("an assignment", "x1 = 1", "not text that does not parse"),
    ("a yield", "yield m", "not text that does not parse"),
    ("a byte-order mark", "\ufeffm", "not text that does not parse"),
]


def put(raw: dict, field: str, value) -> dict:
    """Set the field ``bodies[0].mass`` of a raw description."""
    table, key = field.split(".")
    name, index = table.rstrip("]").split("[")
    raw[name][int(index)][key] = value
    return raw


@pytest.mark.parametrize(("field", "text", "words"),
                         [(FIELDS[i % len(FIELDS)], *case[1:]) for i, case in enumerate(HOSTILE)],
                         ids=[case[0] for case in HOSTILE])
def test_hostile_expressions_are_refused_at_once_naming_the_piece(field, text, words):
    raw = put(truck(), field, text)
    start = time.perf_counter()
    with pytest.raises(InputError) as refused:
        parse_description(raw)
    assert time.perf_counter() - start < HANG_GUARD_S
    assert refused.value.field == field
    assert words in refused.value.valid
    assert str(refused.value).startswith(f"{field} = ")


def test_the_message_names_the_allowed_forms_and_a_long_text_shortly():
    with pytest.raises(InputError) as refused:
        parse_field("f", "x1 + " * 60 + "os.system", SYMBOLS, VALUES)
    message = str(refused.value)
    assert "sqrt sin cos tan exp log abs (one argument) and min max (two or more)" in message
    assert "(309 characters)" in message and len(message) < 500


def test_parameters_may_not_take_the_languages_names():
    for name in sorted(expressions.NAMES):
        raw = truck()
        raw["parameters"][name] = 1.0
        with pytest.raises(InputError) as refused:
            parse_description(raw)
        assert refused.value.field == f"parameters.{name}"
        assert "nor one of the expressions' ['abs', 'cos'" in refused.value.valid


def test_the_expanded_terms_bound_holds_and_grows_with_its_parts():
    a, b, c = sympy.symbols("a b c")
    for expr in ((a + b) ** 3 * (c + 1), sympy.sin(a + b) * (a - c) ** 2, (a + b) ** -2,
                 sympy.Max(a + b, c) * (a + 1), sympy.sqrt(a + b + c) ** 5):
        assert len(sympy.Add.make_args(sympy.expand(expr))) <= expanded_terms(expr)
        for part in sympy.preorder_traversal(expr):
            assert expanded_terms(part) <= expanded_terms(expr)
    assert expanded_terms((a + b + c) ** 2) == 6 and expanded_terms(a * b) == 1


# --- reading never runs code ------------------------------------------------------------------

#: Texts that would create a file or set a global if Python evaluated them ({path}: the file).
SIDE_EFFECTS = [
    "__import__('pathlib').Path({path!r}).touch()",
    "open({path!r}, 'w').close() or 4000",
    "exec(\"open({path!r}, 'w')\")",
    "__import__('os').system('touch ' + {path!r})",
    "setattr(__import__('builtins'), 'VBIGEN_SENTINEL', 1)",
    "exec('import builtins; builtins.VBIGEN_SENTINEL = 1')",
    "globals().__setitem__('VBIGEN_SENTINEL', 1)",
    "(lambda: __import__('builtins').__setattr__('VBIGEN_SENTINEL', 1))()",
    "[__import__('builtins').__setattr__('VBIGEN_SENTINEL', 1) for _ in (1,)]",
    "(VBIGEN_SENTINEL := 1)",
]


def no_side_effect(path) -> bool:
    return not path.exists() and not hasattr(builtins, "VBIGEN_SENTINEL") and \
        not hasattr(expressions, "VBIGEN_SENTINEL")


def test_the_sentinels_would_have_their_side_effect(tmp_path):
    """The check below can fail: evaluated, one of the texts does create its file."""
    path = tmp_path / "control"
    eval(SIDE_EFFECTS[0].format(path=str(path)))
    assert not no_side_effect(path)


@pytest.mark.parametrize("template", SIDE_EFFECTS)
def test_code_in_a_field_is_refused_and_not_run(template, tmp_path):
    path = tmp_path / "sentinel"
    text = template.format(path=str(path))
    with pytest.raises(InputError):
        parse_description(put(truck(), "bodies[0].mass", text))
    toml = tmp_path / "hostile.toml"
    toml.write_text(f'name = "hostile"\n[[axles]]\nname = "load"\ncontact = "rigid"\n'
                    f"mass = {json.dumps(text)}\n")
    with pytest.raises(InputError) as refused:
        load_description(toml)
    assert refused.value.field == "axles[0].mass"
    assert no_side_effect(path)


@pytest.fixture(scope="module")
def truck_ir() -> ModelIR:
    return to_ir(derive(parse_description(truck())))


@pytest.mark.parametrize("template", SIDE_EFFECTS)
def test_code_in_the_intermediate_form_is_refused_and_not_run(template, tmp_path, truck_ir):
    """A tampered intermediate form, even one whose hash was made to match, cannot run code:
    neither in a matrix entry (read, and rendered) nor in the total mass."""
    path = tmp_path / "sentinel"
    text = template.format(path=str(path))
    matrices = copy.deepcopy(truck_ir.matrices)
    matrices["mass_matrix"][0][0] = text
    stored = dataclasses.replace(truck_ir, matrices=matrices).to_json()
    with pytest.raises(InputError) as refused:
        render_vehicle(ModelIR.from_json(stored))
    assert refused.value.field == "mass_matrix[0][0]"
    data = json.loads(truck_ir.to_json())
    data["total_mass"] = text
    with pytest.raises(InputError) as refused:
        ModelIR.from_json(json.dumps(data))
    assert refused.value.field == "total_mass"
    assert no_side_effect(path)


def test_printed_text_reads_back_as_the_expression(truck_ir):
    """SymPy's spellings of what the derivation made: Abs, Min, Max, E and rationals."""
    a, b = sympy.symbols("a b", real=True)
    for expr in (sympy.Abs(a) / 2 + sympy.Min(a, b) * sympy.E, sympy.Max(a, 3) ** 2 - a / 3,
                 sympy.exp(a) * sympy.sqrt(b) + sympy.pi, 4 * a ** 6 * b ** 16):
        assert parse_printed("entry", str(expr), {"a": a, "b": b}) == expr
    matrix = truck_ir.matrix("stiffness_matrix")
    assert [[str(e) for e in matrix.row(i)] for i in range(matrix.rows)] == \
        truck_ir.matrices["stiffness_matrix"]


def test_the_generator_reads_back_what_a_field_of_high_degree_derives():
    """A field may hold x1¹⁶ without nesting powers; the energy squares it into x1³²."""
    raw = put(truck(), "suspensions[0].position", "-x1**8*x1**8/656.8")
    ir = to_ir(derive(parse_description(raw)))
    assert "x1**32" in ir.matrices["stiffness_matrix"][1][1]
    assert "x1**32" in render_vehicle(ir)


# --- fuzzing ----------------------------------------------------------------------------------

GRAMMAR_TOKENS = ["m", "x1", "x2", "0", "1", "2", "2.5", "1e3", "8", "9", "pi", "+", "-", "*",
                  "/", "**", "(", ")", ",", "sqrt(", "sin(", "cos(", "tan(", "exp(", "log(",
                  "abs(", "min(", "max("]
FORBIDDEN_TOKENS = ["__import__", "os", ".", "system", "[", "]", "{", "}", "lambda", ":",
                    "if", "else", "for", "in", "'s'", '"', "E", "I", "S", "oo", "nan", "==",
                    "<", "%", "//", "@", "^", "~", "not", "and", "=", ":=", "*", "1j", "1e999",
                    "True", "None", "...", "f'", "\\", "#", "\n", "\0", ";", "yield", "await"]


def check_parsed_or_refused(text: str) -> None:
    """The only exception is InputError; what is accepted is a finite real expression in the
    parameters, with a finite value."""
    start = time.perf_counter()
    try:
        expr, value = parse_field("f", text, SYMBOLS, VALUES)
    except InputError as error:
        assert error.field == "f"
    else:
        assert math.isfinite(value)
        assert expr.free_symbols <= set(SYMBOLS.values())
        assert not expr.has(sympy.I, sympy.zoo, sympy.oo, sympy.nan)
    assert time.perf_counter() - start < HANG_GUARD_S


@fuzz_settings(300)
@given(st.text(max_size=80) | st.text(alphabet="mx12+-*/()., e9sqrtpi_", max_size=80))
def test_random_text_is_parsed_or_refused(text):
    check_parsed_or_refused(text)


@fuzz_settings(300)
@given(st.lists(st.sampled_from(GRAMMAR_TOKENS) | st.sampled_from(FORBIDDEN_TOKENS),
                max_size=30), st.sampled_from(["", " "]))
def test_random_token_sequences_are_parsed_or_refused(tokens, separator):
    check_parsed_or_refused(separator.join(tokens))


# Trees of the grammar, within the limits: ten leaves at most (a product of sums of them
# expands to at most 3·3·4 = 36 terms), powers of leaves only, exp of leaves only.
LEAVES = st.sampled_from(NAMES) | st.sampled_from(["0", "1", "2", "3", "0.5", "2.25", "0.1"])
FUNCTIONS = ["sqrt", "sin", "cos", "tan", "log", "abs"]


def grow(children):
    return (st.tuples(st.sampled_from("+-*/"), children, children)
            | st.tuples(st.just("neg"), children)
            | st.tuples(st.sampled_from(FUNCTIONS), children)
            | st.tuples(st.sampled_from(["min", "max"]),
                        st.lists(children, min_size=2, max_size=3).map(tuple))
            | st.tuples(st.just("**"), LEAVES, st.sampled_from(["2", "3", "-1", "0.5"]))
            | st.tuples(st.just("exp"), LEAVES))


TREES = st.recursive(LEAVES, grow, max_leaves=10)


def text_of(tree) -> str:
    if isinstance(tree, str):
        return tree
    head, *rest = tree
    if head == "neg":
        return f"(-{text_of(rest[0])})"
    if head in ("min", "max"):
        return f"{head}({', '.join(text_of(t) for t in rest[0])})"
    if head in ("+", "-", "*", "/", "**"):
        return f"({text_of(rest[0])} {head} {text_of(rest[1])})"
    return f"{head}({text_of(rest[0])})"


def evaluate(tree, leaf, ops) -> object:
    """The tree's value: ``leaf(text)`` for a leaf, ``ops[head](*values)`` for a node."""
    if isinstance(tree, str):
        return leaf(tree)
    head, *rest = tree
    if head in ("min", "max"):
        return ops[head](*(evaluate(t, leaf, ops) for t in rest[0]))
    return ops[head](*(evaluate(t, leaf, ops) for t in rest))


FLOAT_OPS = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
             "/": lambda a, b: a / b, "**": lambda a, b: a ** b, "neg": lambda a: -a,
             "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tan": math.tan,
             "exp": math.exp, "log": math.log, "abs": abs, "min": min, "max": max}
MP_OPS = {**FLOAT_OPS, "sqrt": mpmath.sqrt, "sin": mpmath.sin, "cos": mpmath.cos,
          "tan": mpmath.tan, "exp": mpmath.exp, "log": mpmath.log, "abs": mpmath.fabs}


def real(op):
    """``op``, failing where its value leaves the reals (a power of a negative number)."""
    def apply(*args):
        value = op(*args)
        if isinstance(value, complex) or not math.isfinite(value):
            raise ValueError(f"{op} gives {value}")
        return value
    return apply


REAL_OPS = {head: real(op) for head, op in FLOAT_OPS.items()}


def float_value(tree, values: dict) -> float | None:
    """The tree in floats, as Python computes it; None where a step fails or leaves the
    finite reals."""
    try:
        return evaluate(tree, lambda t: values[t] if t in values else float(t), REAL_OPS)
    except (ArithmeticError, ValueError):
        return None


@fuzz_settings(300)
@given(TREES, st.fixed_dictionaries({n: st.floats(1e-3, 10) | st.floats(-10, -1e-3)
                                     for n in NAMES}))
def test_generated_expressions_agree_with_a_reference_evaluation(tree, values):
    """The parser's value is the tree's, computed apart in floats; its SymPy expression is
    the tree's too, compared at 30 digits with mpmath's evaluation of the tree."""
    text = text_of(tree)
    expected = float_value(tree, values)
    if expected is None:
        event("undefined in floats: refused")
        with pytest.raises(InputError):
            parse_field("f", text, SYMBOLS, values)
        return
    try:
        expr, value = parse_field("f", text, SYMBOLS, values)
    except InputError as error:        # exactly zero or infinite where floats round otherwise
        event("exactly undefined: refused")
        assert "divide by zero" in error.valid or "finite value" in error.valid
        return
    event("accepted: values compared")
    assert value == expected
    with mpmath.workdps(50):
        exact = evaluate(tree, lambda t: mpmath.mpf(values[t]) if t in values else
                         mpmath.mpf(t), MP_OPS)
        assume(isinstance(exact, mpmath.mpf))
        at = {SYMBOLS[n]: sympy.Float(v, 53) for n, v in values.items()}
        assert complex(expr.xreplace(at).evalf(30)) == pytest.approx(
            float(exact), rel=1e-12, abs=1e-12)


@fuzz_settings(100)
@given(st.recursive(LEAVES, grow, max_leaves=4), st.recursive(LEAVES, grow, max_leaves=4))
@example(mass="m", lever=("max", (("min", ("x1", "0")), ("min", ("x1", "1")))))  # SymPy's
def test_what_sympy_prints_of_accepted_fields_reads_back(mass, lever):  # unevaluated Max(0, 1)
    """A matrix entry is an expanded product of fields, mass × lever arm²: its printed text
    is read back as the same expression."""
    try:
        m_expr, _ = parse_field("f", text_of(mass), SYMBOLS, VALUES)
        d_expr, _ = parse_field("f", text_of(lever), SYMBOLS, VALUES)
    except InputError:
        assume(False)
    entry = m_expr * d_expr ** 2
    assume(expanded_terms(entry) <= MAX_DERIVED_TERMS)
    expanded = sympy.expand(entry)
    assert parse_printed("entry", str(expanded), SYMBOLS) == expanded


# TOML values of every kind, and texts a field or a reference might hold.
TEXTS = st.sampled_from(["m", "-x1", "x1 + x2", "body", "s1", "a1", "rigid", "tyre", "none",
                         "vertical", "__import__('os')", "9**9**9", "E", "1e999", ""])
SCALARS = (st.integers(-2 ** 63, 2 ** 63 - 1) | st.floats() | st.booleans() | TEXTS
           | st.text(max_size=12) | st.datetimes() | st.dates() | st.times())
KEYS = st.sampled_from(["name", "mass", "pitch_inertia", "body", "on", "position",
                        "position_on", "stiffness", "damping", "suspension", "unsprung_mass",
                        "tyre_stiffness", "tyre_damping", "contact", "inertia", "m", "x1"])
VALUES_OF_TOML = st.recursive(SCALARS, lambda c: st.lists(c, max_size=3)
                              | st.dictionaries(KEYS | st.text(max_size=6), c, max_size=3),
                              max_leaves=6)


def positions(node, path=()):
    """Every (container, key) of a raw description, and a new key of each table."""
    if isinstance(node, dict):
        yield from ((path, key) for key in [*node, "extra"])
        for key, child in node.items():
            yield from positions(child, (*path, key))
    elif isinstance(node, list):
        yield from ((path, i) for i in range(len(node)))
        for i, child in enumerate(node):
            yield from positions(child, (*path, i))


@fuzz_settings(200)
@given(st.data())
def test_fuzzed_description_tables_are_parsed_or_refused(data):
    """Random TOML values in random positions of a valid description (values replaced,
    keys added or deleted): parse_description returns or raises InputError, nothing else."""
    raw = copy.deepcopy(truck())
    for _ in range(data.draw(st.integers(1, 3))):
        path, key = data.draw(st.sampled_from(list(positions(raw))))
        node = raw
        for step in path:
            node = node[step]
        if data.draw(st.booleans()) and (isinstance(node, dict) and key in node
                                         or isinstance(node, list)):
            del node[key]
        else:
            node[key] = data.draw(VALUES_OF_TOML)
    start = time.perf_counter()
    try:
        parse_description(raw)
    except InputError:
        pass
    assert time.perf_counter() - start < HANG_GUARD_S

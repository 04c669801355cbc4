"""Corrections to pymoca 0.12's CasADi back end and parser, applied once by :func:`apply`.

Each patch is small and wraps pymoca's own code rather than replacing it; each has a test in
``tests/test_pymoca_compat.py``:

- ``/`` maps to ``MX.__div__``, which CasADi 3.8 no longer has (it is ``__truediv__``);
- ``asin``, ``acos``, ``atan``, ``atan2`` are unknown (CasADi spells them ``arcsin`` ...), and
  ``size(a, k)`` calls CasADi's ``MX.size`` with an MX: it is the declared dimension;
- ``v*w`` of two vectors and ``v*A`` of a vector and a matrix become matrix products that CasADi
  refuses (pymoca keeps vectors as columns): they are the scalar product and A'v;
- ``noEvent(e)`` and ``smooth(n, e)`` are unknown: both are ``e`` for a continuous solver;
- ``homotopy(actual, simplified)`` is unknown, and named arguments of any call are dropped by
  the parser: the homotopy is ``actual`` (what a tool gives once the homotopy has finished), and
  named arguments of the built-in operators are put in their positional order;
- an ``assert(condition, message)`` equation stops the generator: assertions are collected into
  ``model.assertions`` as (condition, message) pairs for the FMU to check;
- a function of a package (``P.f``) gives CasADi a dotted Function name, which it refuses;
- a name in an array (``{g, 2*g}``, in an equation or a binding) is a bare ``KeyError``: pymoca
  looks an array's elements up among the nodes already translated, where names are not;
- nested ``for`` equations are not supported (and every loop becomes a CasADi map that the
  SX expansion has to undo): for-equations with ranges known at translation time are unrolled
  in the flattened tree, the index replaced by its value.

pymoca caches parsed files by their text and its version; the patched parser keeps its own
cache database, so that a tree parsed without the patches is never reused.
"""
from __future__ import annotations

import copy

import casadi as ca
import pymoca.ast as ast
import pymoca.backends.casadi.generator as generator
import pymoca.parser as parser

#: Modelica names of built-in functions whose CasADi method has another name.
_RENAMED_FUNCTIONS = {"/": "__truediv__", "asin": "arcsin", "acos": "arccos", "atan": "arctan",
                      "atan2": "__arctan2__"}
#: Positional order of the arguments of the built-in operators that take named arguments.
_BUILTIN_SIGNATURES = {"homotopy": ("actual", "simplified"), "smooth": ("order", "expression"),
                       "noEvent": ("expression",)}
#: Bump when a parser patch changes the tree it gives, so that no stale tree is reused.
_PARSER_CACHE_DB = "model_cache_dipc_compat_1.db"
_applied = False


def apply() -> None:
    """Install the patches (idempotent)."""
    global _applied
    if _applied:
        return
    generator.OP_MAP.update(_RENAMED_FUNCTIONS)
    _wrap_function_call_operands()
    _own_parser_cache()
    _wrap_exit_expression()
    _wrap_exit_class()
    _wrap_get_function()
    _wrap_exit_array()
    _unroll_for_equations()
    _applied = True


def _wrap_function_call_operands() -> None:
    """Keep the named arguments of built-in operators, in their positional order."""
    original = parser.ASTListener._function_call_operands

    def function_call_operands(self, func_call_args_ctx):
        operands = original(self, func_call_args_ctx)
        func_args = func_call_args_ctx.function_arguments()
        named = func_args.named_arguments() if func_args is not None else None
        if named is None:
            return operands
        call = func_call_args_ctx.parentCtx
        callee = call.component_reference().getText() if hasattr(call, "component_reference") else ""
        signature = _BUILTIN_SIGNATURES.get(callee)
        if signature is None:
            return operands
        by_name = {argument.IDENT().getText(): self._function_argument_ast(argument.function_argument())
                   for argument in named.named_argument()}
        positional = list(operands)
        for name in signature[len(positional):]:
            if name in by_name:
                positional.append(by_name[name])
        return positional

    parser.ASTListener._function_call_operands = function_call_operands


def _own_parser_cache() -> None:
    original = parser.parse

    def parse(txt, /, **options):
        options.setdefault("cache_db", _PARSER_CACHE_DB)
        return original(txt, **options)

    parser.parse = parse


def _wrap_exit_expression() -> None:
    """noEvent, smooth and homotopy by their continuous meaning, size by the declared dimension;
    other operators unchanged."""
    original = generator.Generator.exitExpression

    def exit_expression(self, tree):
        operator = tree.operator.name if isinstance(tree.operator, ast.ComponentRef) else tree.operator
        if operator == "noEvent" and len(tree.operands) == 1:
            self.src[tree] = self.get_mx(tree.operands[0])
        elif operator == "smooth" and len(tree.operands) == 2:
            self.src[tree] = self.get_mx(tree.operands[1])
        elif operator == "homotopy" and len(tree.operands) == 2:
            self.src[tree] = self.get_mx(tree.operands[0])
        elif operator == "size" and _integer(tree, self.current_class.symbols) is not None:
            self.src[tree] = _integer(tree, self.current_class.symbols)
        elif operator == "*" and len(tree.operands) == 2 and _vector_product(self, tree) is not None:
            self.src[tree] = _vector_product(self, tree)
        else:
            original(self, tree)

    generator.Generator.exitExpression = exit_expression


def _vector_product(self, tree):
    """v*w (scalar product) and v*A (A'v) for Modelica vectors v, w; None for other products."""
    left, right = (ca.MX(self.get_mx(operand)) for operand in tree.operands)
    if left.size2() != 1 or left.size1() < 2 or left.size1() != right.size1():
        return None
    return ca.dot(left, right) if right.size2() == 1 else ca.mtimes(right.T, left)


def _wrap_exit_class() -> None:
    """Take ``assert`` equations out of the equations into ``model.assertions``."""
    original = generator.Generator.exitClass

    def exit_class(self, tree):
        if tree.type != "function":
            kept = []
            assertions = []
            for equation in tree.equations:
                if isinstance(equation, ast.Function) and equation.name == "assert":
                    condition = ca.MX(self.get_mx(equation.arguments[0]))
                    message = equation.arguments[1].value if len(equation.arguments) > 1 else "assertion failed"
                    assertions.append((condition, str(message)))
                else:
                    kept.append(equation)
            tree.equations = kept
            self.model.assertions = assertions
        original(self, tree)

    generator.Generator.exitClass = exit_class


def _wrap_get_function() -> None:
    """A CasADi-valid Function name for functions of packages (``P.f`` -> ``P_f``)."""
    original = generator.Generator.get_function

    def get_function(self, function_name):
        function_class = self.root.classes.get(function_name)
        if function_class is not None:
            function_class.name = function_class.name.replace(".", "_")
        return original(self, function_name)

    generator.Generator.get_function = get_function


def _wrap_exit_array() -> None:
    """An array's names translated on demand, as pymoca does for an expression's operands; an
    array of symbolic elements is a CasADi vector (matrix for an array of vectors), which
    arithmetic and equations take, where pymoca's Python list would not be."""
    def exit_array(self, tree):
        elements = [self.get_mx(value) if isinstance(value, ast.ComponentRef) else self.src[value]
                    for value in tree.values]
        if not any(isinstance(element, ca.MX) for element in elements):
            self.src[tree] = elements  # numbers (or lists of them): pymoca's own list
            return
        columns = [ca.MX(element if isinstance(element, ca.MX) else ca.DM(element)) for element in elements]
        if all(column.is_scalar() for column in columns):
            self.src[tree] = ca.vertcat(*columns)
        elif all(column.is_column() for column in columns):  # {{a, b}, {c, d}}: rows
            self.src[tree] = ca.horzcat(*columns).T
        else:
            self.src[tree] = elements

    generator.Generator.exitArray = exit_array


def _unroll_for_equations() -> None:
    """Unroll the for-equations of the class being generated before pymoca walks it."""
    original = generator.Generator.__init__

    def init(self, root, class_name, options):
        original(self, root, class_name, options)
        flat_class = root.classes[class_name]
        flat_class.equations = unrolled(flat_class.equations, flat_class.symbols)
        flat_class.initial_equations = unrolled(flat_class.initial_equations, flat_class.symbols)

    generator.Generator.__init__ = init


def unrolled(equations: list, symbols: dict) -> list:
    """``equations`` with every for-equation whose range is known replaced by its iterations."""
    result = []
    for equation in equations:
        if isinstance(equation, ast.ForEquation):
            ranges = [_index_values(index.expression, symbols) for index in equation.indices]
            if all(values is not None for values in ranges):
                result += unrolled(_iterations(equation, ranges), symbols)
                continue
        result.append(equation)
    return result


def _iterations(loop, ranges: list[list[int]]) -> list:
    equations = list(loop.equations)
    for index, values in reversed(list(zip(loop.indices, ranges))):
        equations = [_substituted(e, index.name, value) for value in values for e in equations]
    return equations


def _index_values(expression, symbols: dict) -> list[int] | None:
    """The values of a for-index range (``a:b``, ``a:s:b``, ``{...}``); None when not known."""
    if isinstance(expression, ast.Slice):
        start, step, stop = (_integer(e, symbols) for e in (expression.start, expression.step, expression.stop))
        if None in (start, step, stop) or step == 0:
            return None
        return list(range(start, stop + (1 if step > 0 else -1), step))
    if isinstance(expression, ast.Array):
        values = [_integer(e, symbols) for e in expression.values]
        return None if None in values else values
    return None


def _integer(node, symbols: dict) -> int | None:
    """An Integer expression of literals, Integer parameters and size(); None otherwise."""
    if isinstance(node, ast.Primary):
        return node.value if isinstance(node.value, int) and not isinstance(node.value, bool) else None
    if isinstance(node, ast.ComponentRef) and not node.child and node.name in symbols:
        symbol = symbols[node.name]
        if getattr(symbol.type, "name", None) != "Integer" or not {"parameter", "constant"} & set(symbol.prefixes):
            return None
        return _integer(symbol.value, symbols)
    if not isinstance(node, ast.Expression):
        return None
    operator = node.operator.name if isinstance(node.operator, ast.ComponentRef) else node.operator
    if operator == "size" and len(node.operands) == 2 and isinstance(node.operands[0], ast.ComponentRef):
        symbol = symbols.get(node.operands[0].name)
        dimension = _integer(node.operands[1], symbols)
        if symbol is None or dimension is None:
            return None
        sizes = [d for row in symbol.dimensions for d in row]
        return _integer(sizes[dimension - 1], symbols) if 0 < dimension <= len(sizes) else None
    values = [_integer(operand, symbols) for operand in node.operands]
    if None in values:
        return None
    if operator == "-" and len(values) == 1:
        return -values[0]
    arithmetic = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b}
    return arithmetic[operator](*values) if operator in arithmetic and len(values) == 2 else None


def _substituted(node, name: str, value: int):
    """A copy of ``node`` with the loop index ``name`` replaced by ``value``."""
    if isinstance(node, ast.ComponentRef) and node.name == name and not node.child and \
            all(index is None for row in node.indices for index in row):
        return ast.Primary(value=value)
    if isinstance(node, list):
        return [_substituted(item, name, value) for item in node]
    if isinstance(node, ast.ForEquation) and any(index.name == name for index in node.indices):
        return node  # an inner loop over the same name hides the outer one
    if isinstance(node, ast.Node):
        result = copy.copy(node)
        for attribute, child in vars(node).items():
            setattr(result, attribute, _substituted(child, name, value))
        return result
    return node

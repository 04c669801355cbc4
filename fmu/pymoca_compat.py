"""Corrections to pymoca 0.12's CasADi back end and parser, applied once by :func:`apply`.

Each patch is small and wraps pymoca's own code rather than replacing it; each has a test in
``tests/test_pymoca_compat.py``:

- ``/`` maps to ``MX.__div__``, which CasADi 3.8 no longer has (it is ``__truediv__``);
- ``asin``, ``acos``, ``atan``, ``atan2`` are unknown (CasADi spells them ``arcsin`` ...);
- ``noEvent(e)`` and ``smooth(n, e)`` are unknown: both are ``e`` for a continuous solver;
- ``homotopy(actual, simplified)`` is unknown, and named arguments of any call are dropped by
  the parser: the homotopy is ``actual`` (what a tool gives once the homotopy has finished), and
  named arguments of the built-in operators are put in their positional order;
- an ``assert(condition, message)`` equation stops the generator: assertions are collected into
  ``model.assertions`` as (condition, message) pairs for the FMU to check;
- a function of a package (``P.f``) gives CasADi a dotted Function name, which it refuses.

pymoca caches parsed files by their text and its version; the patched parser keeps its own
cache database, so that a tree parsed without the patches is never reused.
"""
from __future__ import annotations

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
    """noEvent, smooth and homotopy by their continuous meaning; other operators unchanged."""
    original = generator.Generator.exitExpression

    def exit_expression(self, tree):
        operator = tree.operator.name if isinstance(tree.operator, ast.ComponentRef) else tree.operator
        if operator == "noEvent" and len(tree.operands) == 1:
            self.src[tree] = self.get_mx(tree.operands[0])
        elif operator == "smooth" and len(tree.operands) == 2:
            self.src[tree] = self.get_mx(tree.operands[1])
        elif operator == "homotopy" and len(tree.operands) == 2:
            self.src[tree] = self.get_mx(tree.operands[0])
        else:
            original(self, tree)

    generator.Generator.exitExpression = exit_expression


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

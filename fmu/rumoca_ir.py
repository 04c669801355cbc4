"""rumoca's flat DAE IR (``Model.to_dict("dae")``, schema 43) read into CasADi SX.

rumoca flattens and checks the Modelica source and hands out the model as a typed DAG: variables
with their role (state, algebraic, output, input, parameter, constant, discrete), attributes and
source spans, and expressions whose operands live in one shared ``operands`` list (a node with
``operand_count`` n takes the next n entries) and whose subscripts live in ``subscripts`` alike.
Arrays are not scalarised there; here every variable becomes one SX symbol per element (FMI
names ``x[1]``, ``q[2,3]``) and every expression a :class:`numpy.ndarray` of SX scalars (shape
``()`` for a scalar), so that Modelica's array operations are numpy's on object arrays.

Functions are inlined by executing their statements symbolically (loops over ranges known at
translation unrolled), as the previous front end did.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .errors import UnsupportedModelError

SCHEMA_VERSION = 43

class SourceMap:
    """File and line of a rumoca source span (file id, byte offsets)."""

    def __init__(self, files: list):
        self._files = {identifier: (path, text) for identifier, path, text in files}

    def where(self, span: dict | None) -> str:
        """``file:line`` of ``span``, or "" when the span is unknown."""
        if not span or span.get("source") not in self._files:
            return ""
        path, text = self._files[span["source"]]
        line = text.encode()[:span.get("start", 0)].count(b"\n") + 1
        return f"{path}:{line}"

    def text(self, span: dict | None) -> str:
        """The source text a span covers (one line, shortened), for equation descriptions."""
        if not span or span.get("source") not in self._files:
            return ""
        _, text = self._files[span["source"]]
        covered = text.encode()[span["start"]:span["end"]].decode(errors="replace")
        return " ".join(covered.split())[:160]


def _provenance_span(provenance: dict | None) -> dict | None:
    return (provenance or {}).get("span")


@dataclass
class IrVariable:
    """One (possibly array) variable of the IR with its SX elements."""

    index: int
    name: str
    role: str
    shape: tuple[int, ...]
    scalar_type: str  # real, integer, boolean, enumeration, string
    attributes: dict
    span: dict | None
    elements: np.ndarray  # of SX scalars, shape ``shape``
    derivatives: np.ndarray | None = None


class IrUnsupported(UnsupportedModelError):
    """A construct of the IR the translation does not handle, with where it is in the source."""


@dataclass
class _FunctionFrame:
    """The values of one inlined function call: inputs, outputs and locals by ordinal."""

    function: int
    parameters: list
    values: dict = field(default_factory=dict)  # target ordinal (outputs, then locals) -> value
    binders: dict = field(default_factory=dict)


class IrTranslator:
    """Expressions of one model's IR as SX arrays.

    Parameters
    ----------
    document : dict
        ``Model.to_dict("dae")``.
    model_name : str
        For messages.
    """

    def __init__(self, document: dict, model_name: str):
        if document.get("schema_version") != SCHEMA_VERSION:
            raise UnsupportedModelError(
                f"{model_name}: rumoca's IR has schema {document.get('schema_version')}, this front end reads "
                f"schema {SCHEMA_VERSION} (rumoca 0.10.2)")
        self.model_name = model_name
        self.storage = document["storage"]
        self.sources = SourceMap(document.get("source_map", {}).get("files", []))
        expressions = self.storage["expressions"]
        self.nodes = expressions["nodes"]
        self.provenance = expressions.get("provenance", [])
        self._operand_offsets, self._subscript_offsets = self._offsets(expressions)
        self._operands = expressions["operands"]
        self._subscripts = expressions["subscripts"]
        self.value_types = self.storage["value_types"]
        self.domains = self.storage.get("domains", [])
        self.functions = self.storage.get("functions", [])
        self.time = ca.SX.sym("time")
        self.variables = [self._variable(i, v) for i, v in enumerate(self.storage["variables"])]
        self._memo: dict[int, np.ndarray] = {}
        self._binders: dict = {}  # (domain, ordinal) -> value of the loop variables bound now
        self._calls: dict = {}
        self.function_assertions: list[tuple[ca.SX, str]] = []  # asserts inside inlined functions
        self.substitutions: dict[int, np.ndarray] = {}  # variable index -> value (constants, folded parameters)
        self.relation_values: dict[int, np.ndarray] = {}  # relation index -> its symbol (frozen relations)
        self.condition_values: dict[int, np.ndarray] = {}

    def substitute(self, values: dict[int, np.ndarray]) -> None:
        """Replace variables (by index) by values in every expression read from now on."""
        self.substitutions.update(values)
        self._memo.clear()  # values read before hold the replaced symbols
        self._calls.clear()

    # -- structure ----------------------------------------------------------------------------
    def _offsets(self, expressions: dict) -> tuple[list[int], list[int]]:
        operand_offsets, subscript_offsets = [], []
        operands = subscripts = 0
        for node in expressions["nodes"]:
            (_, body), = node.items()
            operand_offsets.append(operands)
            subscript_offsets.append(subscripts)
            if isinstance(body, dict):
                operands += body.get("operand_count", 0) or 0
                subscripts += body.get("subscript_count", 0) or 0
        return operand_offsets, subscript_offsets

    def _variable(self, index: int, raw: dict) -> IrVariable:
        value_type = self.value_types[raw["value_type"]]
        shape = tuple(int(d) for d in value_type.get("dimensions") or [])
        name = raw["name"]
        elements = np.empty(shape, dtype=object)
        for position in np.ndindex(*shape):
            label = name if not shape else f"{name}[{','.join(str(i + 1) for i in position)}]"
            elements[position] = ca.SX.sym(label)
        variable = IrVariable(index, name, raw["role"], shape, value_type.get("scalar", "real"), raw["attributes"],
                              _provenance_span(raw.get("declaration")), elements)
        if raw["role"] == "state":
            derivatives = np.empty(shape, dtype=object)
            for position, symbol in np.ndenumerate(elements):
                derivatives[position] = ca.SX.sym(f"der({symbol.name()})")
            variable.derivatives = derivatives
        if value_type.get("record_name"):
            raise self.unsupported(f"variable {name!r} is a record ({value_type['record_name']})",
                                   variable.span)
        return variable

    def operands(self, node_index: int, count: int) -> list[int]:
        start = self._operand_offsets[node_index]
        return self._operands[start:start + count]

    def subscripts(self, node_index: int, count: int) -> list[dict]:
        start = self._subscript_offsets[node_index]
        return self._subscripts[start:start + count]

    def where(self, node_index: int | None = None, span: dict | None = None) -> str:
        """``file:line`` of a node (from its provenance) or of a span."""
        if span is None and node_index is not None and node_index < len(self.provenance):
            span = _provenance_span(self.provenance[node_index])
        return self.sources.where(span)

    def unsupported(self, what: str, span: dict | None = None, node_index: int | None = None) -> IrUnsupported:
        location = self.where(node_index, span)
        return IrUnsupported(f"{location + ': ' if location else ''}{self.model_name}: {what}")

    # -- expressions --------------------------------------------------------------------------
    def value(self, node_index: int, frame: _FunctionFrame | None = None) -> np.ndarray:
        """The node's value as an object array of SX scalars (shape () for a scalar)."""
        memoised = frame is None and not self._binders  # under a loop variable a node has many values
        if memoised and node_index in self._memo:
            return self._memo[node_index]
        result = self._evaluate(node_index, frame)
        if not isinstance(result, np.ndarray):  # numpy gives a bare element for operations on 0-d arrays
            result = _array(result)
        if memoised:
            self._memo[node_index] = result
        return result

    def scalar(self, node_index: int, frame: _FunctionFrame | None = None) -> ca.SX:
        value = self.value(node_index, frame)
        if value.shape not in ((), (1,)):
            raise self.unsupported(f"expected a scalar, got an array of shape {value.shape}", node_index=node_index)
        return value.reshape(())[()]

    def _evaluate(self, node_index: int, frame: _FunctionFrame | None) -> np.ndarray:
        (kind, body), = self.nodes[node_index].items()
        handler = getattr(self, f"_node_{kind}", None)
        if handler is None:
            raise self.unsupported(f"the IR construct {kind!r} is not supported", node_index=node_index)
        return handler(node_index, body, frame)

    def _node_literal(self, node_index, body, frame):
        (kind, value), = body.items()
        if kind == "string":
            raise self.unsupported("String values are not supported", node_index=node_index)
        return _array(ca.SX(float(value)))

    def _node_coordinate(self, node_index, body, frame):
        if body == "time":
            return _array(self.time)
        (kind, reference), = body.items()
        if kind == "function_parameter":
            if frame is None or reference["function"] != frame.function:
                raise self.unsupported("a function parameter outside its function", node_index=node_index)
            return frame.parameters[reference["ordinal"]]
        if kind == "binder":
            key = (reference["domain"], reference["ordinal"])
            binders = frame.binders if frame is not None else self._binders
            if key not in binders:
                raise self.unsupported("a loop variable outside its loop", node_index=node_index)
            return _array(ca.SX(float(binders[key])))
        if kind == "derivative":
            variable = self.variables[reference]
            if variable.derivatives is None:
                raise self.unsupported(f"der({variable.name}) of a variable that is not a state", node_index=node_index)
            return variable.derivatives
        if kind in ("state", "algebraic", "input", "parameter", "discrete_real", "discrete_value", "constant"):
            if reference in self.substitutions:
                return self.substitutions[reference]
            return self.variables[reference].elements
        if kind in ("pre_discrete_real", "pre_discrete_value"):
            # within an event iteration pre(v) is the value before the update: the current symbol
            return self.variables[reference].elements
        if kind == "condition":
            return self.condition(reference)
        raise self.unsupported(f"the reference kind {kind!r} is not supported", node_index=node_index)

    def _node_unary(self, node_index, body, frame):
        operand = self.value(body["operand"], frame)
        operator = body["operator"]
        if operator == "negate":
            return -operand
        if operator == "plus":
            return operand
        if operator == "not":
            return _elementwise(ca.logic_not, operand)
        raise self.unsupported(f"unary operator {operator!r}", node_index=node_index)

    def _node_binary(self, node_index, body, frame):
        left, right = self.value(body["lhs"], frame), self.value(body["rhs"], frame)
        operator = body["operator"]
        if operator in _ELEMENTWISE:
            return _broadcast(_ELEMENTWISE[operator], left, right)
        if operator == "multiply":
            if left.ndim == 0 or right.ndim == 0:
                return left * right
            if left.ndim == 1 and right.ndim == 1:
                return _array(sum((a * b for a, b in zip(left, right)), ca.SX(0)))
            return np.dot(left, right)
        if operator == "divide":
            return _broadcast(lambda a, b: a / b, left, right)
        if operator == "power":
            if left.ndim == 2 and right.ndim == 0:
                exponent = int(_constant(right.reshape(())[()], "matrix power exponent"))
                result = np.identity(left.shape[0], dtype=object) * ca.SX(1)
                for _ in range(exponent):
                    result = np.dot(result, left)
                return result
            return _broadcast(_power, left, right)
        raise self.unsupported(f"binary operator {operator!r}", node_index=node_index)

    def _node_conditional(self, node_index, body, frame):
        operands = self.operands(node_index, body["operand_count"])
        # (condition, value) pairs, then the else value
        result = self.value(operands[-1], frame)
        for position in range(len(operands) - 3, -1, -2):
            condition = self.scalar(operands[position], frame)
            branch = self.value(operands[position + 1], frame)
            if condition.is_constant():
                result = branch if float(condition) else result
            else:
                result = _broadcast(lambda a, b: ca.if_else(condition, a, b), branch, result)
        return result

    def _node_array(self, node_index, body, frame):
        values = [self.value(o, frame) for o in self.operands(node_index, body["operand_count"])]
        if not values:
            return np.empty((0,), dtype=object)
        return np.stack(np.broadcast_arrays(*values)) if len({v.shape for v in values}) > 1 else np.stack(values)

    def _node_index(self, node_index, body, frame):
        base = self.value(body["base"], frame)
        selection = []
        for subscript in self.subscripts(node_index, body["subscript_count"]):
            kind = subscript["kind"]
            if kind == "whole":
                selection.append(slice(None))
                continue
            (subscript_kind, expression), = kind.items()
            if subscript_kind != "index":
                raise self.unsupported(f"subscript {subscript_kind!r}", node_index=node_index)
            position = self.value(expression, frame)
            if position.ndim == 0:
                selection.append(int(_constant(position[()], "array subscript")) - 1)
            else:  # a vector of positions (a range)
                selection.append([int(_constant(p, "array subscript")) - 1 for p in position.ravel()])
        try:
            return np.asarray(base[tuple(selection)], dtype=object)
        except IndexError as error:
            raise self.unsupported(f"subscript out of range ({error})", node_index=node_index) from None

    def _ranges(self, domain_index: int) -> list[range]:
        return [range(int(b["lower"]), int(b["upper"]) + (1 if b["step"] > 0 else -1), int(b["step"]))
                for b in self.domains[domain_index]["domain"]["binders"]]

    def over_domain(self, domain_index: int, evaluate, frame: _FunctionFrame | None = None) -> list:
        """``evaluate()`` once per point of a domain (for-equation, comprehension), its loop
        variables bound, in row-major order."""
        ranges = self._ranges(domain_index)
        values = []
        for combination in np.ndindex(*[len(r) for r in ranges]):
            bound = {(domain_index, b): ranges[b][k] for b, k in enumerate(combination)}
            if frame is None:
                saved = self._binders
                self._binders = {**saved, **bound}
                values.append(evaluate())
                self._binders = saved
            else:
                frame.binders.update(bound)
                values.append(evaluate())
        return values

    def _node_comprehension(self, node_index, body, frame):
        ranges = self._ranges(body["domain"])
        values = self.over_domain(body["domain"], lambda: self.value(body["body"], frame), frame)
        shape = tuple(len(r) for r in ranges)
        stacked = np.stack(values) if values else np.empty((0,), dtype=object)
        return stacked.reshape(shape + stacked.shape[1:])

    def _node_builtin(self, node_index, body, frame):
        name = body["builtin"]
        arguments = [self.value(o, frame) for o in self.operands(node_index, body.get("operand_count") or 0)]
        handler = _BUILTINS.get(name)
        if handler is None:
            raise self.unsupported(f"the built-in function {name!r} is not supported", node_index=node_index)
        try:
            return handler(*arguments)
        except (TypeError, ValueError) as error:
            raise self.unsupported(f"{name}(…): {error}", node_index=node_index) from None

    def _node_call(self, node_index, body, frame):
        # every output of one call names the node that carries its arguments (its owner)
        return self._call_outputs(body["owner"], frame)[body["output"]]

    def _call_outputs(self, node_index: int, frame: _FunctionFrame | None) -> list[np.ndarray]:
        key = ("call", node_index)
        cache = self._calls if frame is None and not self._binders else {}
        if key in cache:
            return cache[key]
        body = self.nodes[node_index]["call"]
        function = self.functions[body["function"]]
        arguments = [self.value(o, frame) for o in self.operands(node_index, body["operand_count"])]
        if function.get("external"):
            # Modelica.Math's elementary functions are external C calls of the C library: CasADi's own
            elementary = _BUILTINS.get(function["name"].removeprefix("Modelica.Math."))
            if not function["name"].startswith("Modelica.Math.") or elementary is None:
                raise self.unsupported(f"external function {function['name']} is not supported", node_index=node_index)
            cache[key] = [elementary(*arguments)]
            return cache[key]
        if len(arguments) < len(function["parameters"]):
            raise self.unsupported(f"{function['name']} called with {len(arguments)} arguments, it takes "
                                   f"{len(function['parameters'])}", node_index=node_index)
        callee = _FunctionFrame(body["function"], arguments)
        self._execute(function["statements"], callee, function)
        results = []
        for ordinal, output in enumerate(function["outputs"]):
            value = callee.values.get(ordinal)
            if value is None:
                raise self.unsupported(f"output {output['name']} of {function['name']} is never assigned",
                                       span=_provenance_span(output.get("declaration")))
            results.append(value)
        cache[key] = results
        return results

    def _node_function_value(self, node_index, body, frame):
        if frame is None:
            raise self.unsupported("a function's local value outside the function", node_index=node_index)
        value = frame.values.get(body["value"])
        if value is None:
            function = self.functions[frame.function]
            names = [d["name"] for d in function["outputs"] + function["locals"]]
            raise self.unsupported(f"{function['name']}: {names[body['value']]} is used before it is assigned",
                                   node_index=node_index)
        return value

    def _execute(self, statements: list, frame: _FunctionFrame, function: dict) -> None:
        for statement in statements:
            (kind, body), = statement.items()
            if kind == "assignment":
                frame.values[body["target"]] = self.value(body["rhs"], frame)
            elif kind == "for":
                domain = self.domains[body["domain"]]["domain"]
                (binder,) = domain["binders"]
                for position in range(int(binder["lower"]), int(binder["upper"]) + 1, int(binder["step"])):
                    frame.binders[(body["domain"], 0)] = position
                    self._execute(body["statements"], frame, function)
            elif kind == "assertion":
                # checked where the call is evaluated, as the model's own asserts; a warning only logs
                span = _provenance_span(body.get("provenance"))
                if body.get("level", "error") == "error":
                    condition = self.value(body["condition"], frame).reshape(())[()]
                    self.function_assertions.append(
                        (condition, f"assertion in {function['name']} ({self.sources.where(span)}): "
                                    f"{self.sources.text(span)}"))
            else:
                span = _provenance_span(body.get("provenance")) if isinstance(body, dict) else None
                raise self.unsupported(f"{function['name']}: the statement {kind!r} is not supported", span=span)

    def _node_record(self, node_index, body, frame):
        fields = [self.value(o, frame) for o in self.operands(node_index, body["operand_count"])]
        record = np.empty((), dtype=object)
        record[()] = _Record(fields)
        return record

    def _node_field(self, node_index, body, frame):
        record = self.value(body["base"], frame)
        if record.shape != () or not isinstance(record[()], _Record):
            raise self.unsupported("a field of something that is not a record", node_index=node_index)
        return record[()].fields[body["field"]]

    # -- conditions ---------------------------------------------------------------------------
    def condition(self, index: int) -> np.ndarray:
        """The value of condition ``index`` (relations frozen by :attr:`relation_values`)."""
        if index in self.condition_values:
            return self.condition_values[index]
        node = self.storage["conditions"][index]["node"]
        if node == "always":
            value = _array(ca.SX(1))
        elif node == "initial":
            value = _array(self.initial_flag)
        elif isinstance(node, dict):
            (kind, reference), = node.items()
            if kind == "relation":
                value = self.relation(reference)
            elif kind == "discrete":
                value = self.value(reference)
            elif kind == "not":
                value = _elementwise(ca.logic_not, self.condition(reference))
            elif kind in ("or", "and"):
                operation = ca.logic_or if kind == "or" else ca.logic_and
                parts = [self.condition(r).reshape(())[()] for r in reference]
                combined = parts[0]
                for part in parts[1:]:
                    combined = operation(combined, part)
                value = _array(combined)
            else:
                raise self.unsupported(f"condition kind {kind!r}",
                                       span=_provenance_span(self.storage["conditions"][index].get("provenance")))
        else:
            raise self.unsupported(f"condition {node!r}",
                                   span=_provenance_span(self.storage["conditions"][index].get("provenance")))
        self.condition_values[index] = value
        return value

    initial_flag = ca.SX.sym("initial()")

    def relation(self, index: int) -> np.ndarray:
        if index in self.relation_values:
            return self.relation_values[index]
        return self.value(self.storage["relations"][index]["relation"]["expression"])


@dataclass
class _Record:
    """A record value: its fields' values in declaration order."""

    fields: list


_ELEMENTWISE = {
    "add": lambda a, b: a + b,
    "subtract": lambda a, b: a - b,
    "less": lambda a, b: a < b,
    "less_equal": lambda a, b: a <= b,
    "greater": lambda a, b: a > b,
    "greater_equal": lambda a, b: a >= b,
    "equal": lambda a, b: a == b,
    "not_equal": lambda a, b: a != b,
    "and": lambda a, b: ca.logic_and(a, b),
    "or": lambda a, b: ca.logic_or(a, b),
}


def _array(value) -> np.ndarray:
    result = np.empty((), dtype=object)
    result[()] = value if isinstance(value, ca.SX) else ca.SX(value)
    return result


def _elementwise(operation, value: np.ndarray) -> np.ndarray:
    result = np.empty(value.shape, dtype=object)
    for position, element in np.ndenumerate(value):
        result[position] = operation(element)
    return result


def _broadcast(operation, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    left, right = np.broadcast_arrays(left, right)
    result = np.empty(left.shape, dtype=object)
    for position in np.ndindex(*left.shape):
        result[position] = operation(left[position], right[position])
    return result


def _power(base: ca.SX, exponent: ca.SX) -> ca.SX:
    if exponent.is_constant():
        value = float(exponent)
        if value == int(value) and abs(value) <= 8:
            return ca.constpow(base, value)  # x^2 of a negative x stays defined
    return base ** exponent


def _constant(value: ca.SX, what: str) -> float:
    simplified = ca.evalf(value) if value.is_constant() else None
    if simplified is None:
        try:
            simplified = ca.evalf(ca.simplify(value))
        except RuntimeError:
            raise UnsupportedModelError(f"{what} must be known at translation ({value})") from None
    return float(simplified)


def _unary(operation):
    return lambda value: _elementwise(operation, value)


def _size(array: np.ndarray, dimension: np.ndarray | None = None) -> np.ndarray:
    if dimension is None:
        return np.array([_array(n)[()] for n in array.shape], dtype=object)
    return _array(float(array.shape[int(_constant(dimension[()], "size dimension")) - 1]))


def _fill(value: np.ndarray, *dimensions: np.ndarray) -> np.ndarray:
    shape = tuple(int(_constant(d[()], "fill dimension")) for d in dimensions)
    result = np.empty(shape, dtype=object)
    for position in np.ndindex(*shape):
        result[position] = value[()]
    return result


def _sum(value: np.ndarray) -> np.ndarray:
    return _array(sum(value.ravel(), ca.SX(0)))


def _product(value: np.ndarray) -> np.ndarray:
    result = ca.SX(1)
    for element in value.ravel():
        result = result * element
    return _array(result)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]], dtype=object)


def _skew(a: np.ndarray) -> np.ndarray:
    zero = ca.SX(0)
    return np.array([[zero, -a[2], a[1]], [a[2], zero, -a[0]], [-a[1], a[0], zero]], dtype=object)


def _identity(n: np.ndarray) -> np.ndarray:
    size = int(_constant(n[()], "identity size"))
    return np.array([[ca.SX(1.0 if i == j else 0.0) for j in range(size)] for i in range(size)], dtype=object)


def _diagonal(values: np.ndarray) -> np.ndarray:
    size = values.shape[0]
    return np.array([[values[i] if i == j else ca.SX(0) for j in range(size)] for i in range(size)], dtype=object)


def _concatenate(axis: int):
    def concatenate(*values: np.ndarray) -> np.ndarray:
        parts = [v if v.ndim > axis else v.reshape(v.shape + (1,) * (axis + 1 - v.ndim)) for v in values]
        return np.concatenate(parts, axis=axis)
    return concatenate


def _promoted_concatenate(axis: int):
    """Modelica's cat along ``axis`` after promoting scalars and vectors to matrices ([a, b; c, d])."""
    def concatenate(*values: np.ndarray) -> np.ndarray:
        parts = []
        for v in values:
            if v.ndim == 0:
                v = v.reshape((1, 1))
            elif v.ndim == 1:
                v = v.reshape((v.shape[0], 1))
            parts.append(v)
        return np.concatenate(parts, axis=axis)
    return concatenate


def _homotopy(actual: np.ndarray, simplified: np.ndarray | None = None) -> np.ndarray:
    return actual


def _smooth(order: np.ndarray, value: np.ndarray) -> np.ndarray:
    return value


def _integer(value: np.ndarray) -> np.ndarray:
    return _elementwise(ca.floor, value)


def _mod(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _broadcast(lambda x, y: x - ca.floor(x / y) * y, a, b)


def _rem(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _broadcast(ca.fmod, a, b)  # x - div(x, y)*y: C's fmod, the sign of x


def _div(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return _broadcast(lambda x, y: ca.if_else(x / y >= 0, ca.floor(x / y), ca.ceil(x / y)), a, b)


def _vector(value: np.ndarray) -> np.ndarray:
    return value.reshape((-1,))


def _transpose(value: np.ndarray) -> np.ndarray:
    return value.T


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([[x * y for y in b] for x in a], dtype=object)


def _min_max(operation):
    def extreme(*values: np.ndarray) -> np.ndarray:
        if len(values) == 2 and values[0].ndim == 0 and values[1].ndim == 0:
            return _array(operation(values[0][()], values[1][()]))
        elements = [e for v in values for e in v.ravel()]
        result = elements[0]
        for element in elements[1:]:
            result = operation(result, element)
        return _array(result)
    return extreme


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    return _broadcast(ca.atan2, y, x)


_BUILTINS = {
    "sin": _unary(ca.sin), "cos": _unary(ca.cos), "tan": _unary(ca.tan),
    "asin": _unary(ca.asin), "acos": _unary(ca.acos), "atan": _unary(ca.atan), "atan2": _atan2,
    "sinh": _unary(ca.sinh), "cosh": _unary(ca.cosh), "tanh": _unary(ca.tanh),
    "exp": _unary(ca.exp), "log": _unary(ca.log), "log10": _unary(lambda x: ca.log(x) / math.log(10)),
    "sqrt": _unary(ca.sqrt), "abs": _unary(ca.fabs), "sign": _unary(ca.sign),
    "floor": _unary(ca.floor), "ceil": _unary(ca.ceil), "integer": _integer,
    "min": _min_max(ca.fmin), "max": _min_max(ca.fmax),
    "mod": _mod, "rem": _rem, "div": _div,
    "no_event": lambda value: value, "smooth": _smooth, "homotopy": _homotopy,
    "size": _size, "zeros": lambda *d: _fill(_array(0.0), *d), "ones": lambda *d: _fill(_array(1.0), *d),
    "fill": _fill, "sum": _sum, "product": _product, "cross": _cross, "skew": _skew,
    "identity": _identity, "diagonal": _diagonal, "transpose": _transpose, "outer_product": _outer,
    "vector": _vector, "scalar": lambda v: v.reshape(()) if v.size == 1 else v,
    "cat1": _concatenate(0), "cat2": _concatenate(1),
    "promoted_cat1": _promoted_concatenate(0), "promoted_cat2": _promoted_concatenate(1),
}

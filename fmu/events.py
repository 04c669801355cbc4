"""Events: when/elsewhen, reinit, pre, edge, change, initial(), terminal(), sample, and event indicators.

pymoca 0.12's CasADi back end knows none of these ("Unknown function pre"). This module wraps
its model generation: it takes the when-equations out of the flattened model, rewrites the event
operators into variables of its own, lets pymoca translate the rest (and, with the same
generator, the expressions taken out), and gives the pieces the FMU needs:

- the discrete variables (assigned in when-equations): known to the continuous equations,
  changed only at events;
- relations outside ``noEvent`` (``a > b``), in the continuous equations and the
  when-conditions, are frozen between events (a discrete variable each, updated at events);
  each gives an event indicator, a - b shifted by a small hysteresis ε = 1e-9 (1 + |a| + |b|)
  away from the side the relation is on, so that at the located crossing the relation has
  changed by ε, not by rounding. Model Exchange declares them; the embedded Co-Simulation
  integrator locates their zero crossings;
- the event update: one iteration of the event iteration, new discrete values and reinit'ed
  states from the current ones, which the generated C repeats until the discrete values settle;
- time events of ``sample(start, interval)``.

Semantics, as in the Modelica specification: a when-clause fires when its condition becomes
true (it was false in the previous iteration); ``elsewhen`` branches fire only when no earlier
branch does; ``pre(v)`` is v before the current iteration (the left limit at the first one);
``edge(b) = b and not pre(b)``, ``change(v) = v <> pre(v)``; at initialisation no condition
fires except through ``initial()`` and samples due at the start time; ``terminal()`` is true in
the update that ``fmiTerminate`` runs. Within one event, a value computed in an iteration is
seen by the next (fixed-point iteration until nothing changes).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field

import casadi as ca
import pymoca.ast as ast
import pymoca.tree
from pymoca.backends.casadi import generator as pymoca_generator
from pymoca.backends.casadi._options import _merge_default_options

from .errors import UnsupportedModelError

RELATIONS = ("<", "<=", ">", ">=")
INITIAL_FLAG, TERMINAL_FLAG = "initial()", "terminal()"


def _sample_name(index: int) -> str:
    return f"sample[{index + 1}]"


def _relation_name(index: int) -> str:
    return f"relation[{index + 1}]"


#: Hysteresis of the event indicators, relative to 1 + |a| + |b|.
HYSTERESIS = 1e-9


@dataclass
class _Branch:
    condition: object  # ast, then MX
    assignments: list = field(default_factory=list)  # (variable name, ast value, then MX)
    reinits: list = field(default_factory=list)  # (state name, ast value, then MX)


@dataclass
class HybridSource:
    """What the wrapped generation took out of the model, as pymoca MX expressions.

    Attributes
    ----------
    discrete : list[str]
        Variables assigned in when-equations (pymoca sees them as inputs).
    memories : dict[str, object]
        Name of a memory variable -> the expression it remembers (for edge, change).
    whens : list[list[_Branch]]
        One list of branches (when, elsewhen …) per when-equation.
    relations : list[tuple]
        (operator, a, b) of each relation outside noEvent, which becomes a frozen variable.
    samples : list[tuple]
        (start, interval) of each sample() call, s.
    """

    discrete: list[str] = field(default_factory=list)
    memories: dict[str, object] = field(default_factory=dict)
    whens: list[list[_Branch]] = field(default_factory=list)
    relations: list = field(default_factory=list)
    samples: list[tuple] = field(default_factory=list)

    @property
    def event_input_names(self) -> set[str]:
        """The pymoca inputs that are this module's variables, not the model's inputs."""
        return ({INITIAL_FLAG, TERMINAL_FLAG} | set(self.memories) | set(self.discrete)
                | {_sample_name(i) for i in range(len(self.samples))}
                | {_relation_name(i) for i in range(len(self.relations))})

    @property
    def empty(self) -> bool:
        return not (self.discrete or self.whens or self.relations or self.samples)


def generate_model(tree, model_name: str, options: dict):
    """pymoca's ``generate_model`` with the event operators taken out; returns (model, HybridSource)."""
    options = _merge_default_options(options)
    flat = pymoca.tree.flatten(tree, ast.ComponentRef.from_string(model_name))
    flat_class = flat.classes[model_name]  # the functions it calls are classes of the flat tree too
    source = HybridSource()
    rewriter = _Rewriter(source)
    whens = [e for e in flat_class.equations if isinstance(e, ast.WhenEquation)]
    flat_class.equations = [rewriter.equation(e) for e in flat_class.equations if not isinstance(e, ast.WhenEquation)]
    for when in whens:
        source.whens.append([rewriter.branch(model_name, c, b) for c, b in zip(when.conditions, when.blocks)])
    for name in source.discrete:
        symbol = flat_class.symbols[name]
        symbol.prefixes = [p for p in symbol.prefixes if p not in ("discrete", "state")] + ["input"]
    for name in sorted(source.event_input_names - set(source.discrete)):
        flat_class.symbols[name] = ast.Symbol(name=name, type=ast.ComponentRef(name="Real"), prefixes=["input"],
                                              start=ast.Primary(value=0.0))
    for name, symbol in flat_class.symbols.items():
        if "discrete" in symbol.prefixes and name not in source.discrete:
            raise UnsupportedModelError(f"{model_name}: discrete variable {name!r} is not assigned in any "
                                        "when-equation")

    generator = pymoca_generator.Generator(flat, model_name, options)
    walker = pymoca_generator.GeneratorWalker()
    walker.walk(generator, flat)
    generator.entered_classes.append(flat_class)  # the context in which names are looked up

    def mx(node):
        walker.walk(generator, node)
        return generator.get_mx(node)

    for branches in source.whens:
        for branch in branches:
            branch.condition = mx(branch.condition)
            branch.assignments = [(name, mx(value)) for name, value in branch.assignments]
            branch.reinits = [(name, mx(value)) for name, value in branch.reinits]
    source.memories = {name: mx(node) for name, node in source.memories.items()}
    source.relations = [(operator, mx(a), mx(b)) for operator, a, b in source.relations]
    source.samples = [(mx(start), mx(interval)) for start, interval in source.samples]
    generator.entered_classes.pop()

    model = generator.model
    if options["check_balanced"]:
        model.check_balanced()
    model.simplify(options)
    model._post_checks()
    return model, source


class _Rewriter:
    """Rewrites the event operators of the flattened equations into plain expressions."""

    def __init__(self, source: HybridSource):
        self.source = source
        self.memory_of: dict[str, str] = {}  # expression text -> name of its memory
        self.relation_of: dict[str, str] = {}  # relation text -> name of its frozen variable

    def equation(self, equation):
        result = copy.copy(equation)
        if isinstance(equation, ast.Equation):
            result.left = self.expression(equation.left)
            result.right = self.expression(equation.right)
        elif isinstance(equation, ast.IfEquation):
            result.conditions = [self.expression(c) for c in equation.conditions]
            result.blocks = [[self.equation(e) for e in block] for block in equation.blocks]
        elif isinstance(equation, ast.ForEquation):
            result.equations = [self.equation(e) for e in equation.equations]
        return result

    def branch(self, model_name: str, condition, block) -> _Branch:
        branch = _Branch(condition=self.expression(condition))
        for equation in block:
            if isinstance(equation, ast.Function) and equation.name == "reinit":
                target = equation.arguments[0]
                branch.reinits.append((target.name if isinstance(target, ast.ComponentRef) else str(target),
                                       self.expression(equation.arguments[1])))
            elif isinstance(equation, ast.Equation) and isinstance(equation.left, ast.ComponentRef):
                name = equation.left.name
                if name not in self.source.discrete:
                    self.source.discrete.append(name)
                branch.assignments.append((name, self.expression(equation.right)))
            else:
                raise UnsupportedModelError(
                    f"{model_name}: in a when-equation only 'variable = expression' and reinit(state, "
                    f"expression) are supported, not {equation!r}")
        return branch

    def expression(self, node, in_no_event: bool = False):
        if isinstance(node, ast.IfExpression):
            result = copy.copy(node)
            result.conditions = [self.expression(c, in_no_event) for c in node.conditions]
            result.expressions = [self.expression(e, in_no_event) for e in node.expressions]
            return result
        if isinstance(node, ast.Array):
            result = copy.copy(node)
            result.values = [self.expression(v, in_no_event) for v in node.values]
            return result
        if not isinstance(node, ast.Expression):
            return node
        operator = node.operator.name if isinstance(node.operator, ast.ComponentRef) else node.operator
        operands = node.operands
        if operator == "noEvent":
            return self.expression(operands[0], in_no_event=True)
        if operator == "pre":
            return operands[0]  # the current value is the one before this iteration's update
        if operator in ("edge", "change"):
            value = self.expression(operands[0], in_no_event)
            memory = ast.ComponentRef(name=self._remember(value))
            if operator == "edge":
                return ast.Expression(operator="and", operands=[value, ast.Expression(operator="not", operands=[memory])])
            return ast.Expression(operator="!=", operands=[value, memory])
        if operator == "initial" and not operands:
            return ast.ComponentRef(name=INITIAL_FLAG)
        if operator == "terminal" and not operands:
            return ast.ComponentRef(name=TERMINAL_FLAG)
        if operator == "sample":
            self.source.samples.append(tuple(self.expression(o, True) for o in operands))
            return ast.ComponentRef(name=_sample_name(len(self.source.samples) - 1))
        result = copy.copy(node)
        result.operands = [self.expression(o, in_no_event) for o in operands]
        if operator in RELATIONS and not in_no_event:  # one frozen variable per distinct relation
            key = repr((operator, result.operands))
            if key not in self.relation_of:
                self.source.relations.append((operator, *result.operands))
                self.relation_of[key] = _relation_name(len(self.source.relations) - 1)
            return ast.ComponentRef(name=self.relation_of[key])
        return result

    def _remember(self, value) -> str:
        """The memory (the value in the previous iteration) of an expression of edge() or change()."""
        text = repr(value)
        if text not in self.memory_of:
            self.memory_of[text] = f"pre[{len(self.memory_of) + 1}]"
            self.source.memories[self.memory_of[text]] = value
        return self.memory_of[text]


@dataclass
class EventSystem:
    """The events of an explicit model on SX symbols of (t, x, u, p, d).

    Attributes
    ----------
    discrete : list[fmu.symbolic.Variable]
        The model's discrete variables (the first entries of d).
    hidden_names, hidden_starts : list
        Further entries of d the FMU keeps but does not export: the last value of each
        when-condition, of each remembered expression and of each relation, and the index of
        each sample's next instant.
    d : ca.SX
        All discrete symbols, the model's first.
    indicators : ca.SX
        Event indicators; an event is where one changes sign.
    new_states, new_discrete : ca.SX
        One event iteration: the states after reinit and d after the update, from the current
        values and the flags ``initial`` and ``terminal`` (0 or 1).
    reset_discrete : ca.SX
        d with the memories set from the current values as if no event were happening (the
        start of the initialisation's event iteration).
    next_time : ca.SX
        The next sample instant (s), inf without samples.
    quiet : ca.SX
        The symbols of initial(), terminal() and the samples, which are 0 between events.
    """

    discrete: list
    hidden_names: list[str]
    hidden_starts: list[float]
    d: ca.SX
    initial: ca.SX
    terminal: ca.SX
    indicators: ca.SX
    new_states: ca.SX
    new_discrete: ca.SX
    reset_discrete: ca.SX
    next_time: ca.SX
    quiet: ca.SX


def event_symbols(source: HybridSource, pymoca_inputs) -> dict[str, ca.SX]:
    """SX symbols for the pymoca inputs that are event variables, by name."""
    return {v.symbol.name(): ca.SX.sym(v.symbol.name()) for v in pymoca_inputs
            if v.symbol.name() in source.event_input_names}


def build_event_system(model_name: str, source: HybridSource, dae, symbols: dict[str, ca.SX], residual_inputs: list,
                       substitute_from: ca.SX, substitute_to: ca.SX, states: list[ca.SX], state_names: list[str],
                       time: ca.SX, discrete_variables: list) -> EventSystem:
    """Translate ``source`` to SX over (t, x, u, p, d).

    ``discrete_variables`` describe ``source.discrete`` (fmu.symbolic.Variable, same order).

    ``residual_inputs`` are the SX arguments with which pymoca's residual function was called
    (time, x, der(x), z, u, constants, p); ``substitute_from``/``substitute_to`` replace
    der(x) and the algebraic variables by their solution.
    """
    pymoca_inputs = [
        dae.time,
        ca.veccat(*[v.symbol for v in dae.states]),
        ca.veccat(*[v.symbol for v in dae.der_states]),
        ca.veccat(*[v.symbol for v in dae.alg_states]),
        ca.veccat(*[v.symbol for v in dae.inputs]),
        ca.veccat(*[v.symbol for v in dae.constants]),
        ca.veccat(*[v.symbol for v in dae.parameters]),
    ]
    expressions: list = []

    def register(expression) -> int:
        expressions.append(expression)
        return len(expressions) - 1

    when_slots = [[(register(b.condition), [(n, register(v)) for n, v in b.assignments],
                    [(n, register(v)) for n, v in b.reinits]) for b in branches] for branches in source.whens]
    memory_slots = {name: register(value) for name, value in source.memories.items()}
    relation_slots = [(operator, register(a), register(b)) for operator, a, b in source.relations]
    sample_slots = [(register(start), register(interval)) for start, interval in source.samples]
    if not expressions:
        values = []
    else:
        function = ca.Function("events", pymoca_inputs, [ca.veccat(*[ca.MX(e) for e in expressions])])
        values = function(*residual_inputs)
        values = ca.substitute(values, substitute_from, substitute_to)
        values = [values[i] for i in range(values.numel())]

    discrete = [symbols[name] for name in source.discrete]
    condition_memory = [[ca.SX.sym(f"pre[when {w + 1}.{b + 1}]") for b in range(len(branches))]
                        for w, branches in enumerate(source.whens)]
    sample_next = [ca.SX.sym(f"{_sample_name(i)}.next") for i in range(len(source.samples))]
    memories = [symbols[name] for name in source.memories]
    relations = [symbols[_relation_name(i)] for i in range(len(source.relations))]
    hidden = [m for row in condition_memory for m in row] + memories + relations + sample_next
    hidden_names = [m.name() for m in hidden]
    d = ca.vertcat(*discrete, *hidden)

    # sample i is due when the time reaches its next instant (relative rounding allowance)
    due = []
    next_instants = []
    for i, (start_slot, interval_slot) in enumerate(sample_slots):
        start, interval = values[start_slot], values[interval_slot]
        instant = start + sample_next[i] * interval
        next_instants.append(instant)
        due.append(time >= instant - 1e-12 * (1 + ca.fabs(instant)))
    sample_symbols = [symbols[_sample_name(i)] for i in range(len(sample_slots))]
    flags = [symbols[name] for name in (INITIAL_FLAG, TERMINAL_FLAG) if name in symbols]
    initial = symbols.get(INITIAL_FLAG, ca.SX.sym(INITIAL_FLAG))
    terminal = symbols.get(TERMINAL_FLAG, ca.SX.sym(TERMINAL_FLAG))

    def at_event(expression: ca.SX) -> ca.SX:
        return ca.substitute(expression, ca.vertcat(*sample_symbols), ca.vertcat(*due)) if sample_symbols else expression

    def between_events(expression: ca.SX) -> ca.SX:
        quiet = sample_symbols + flags
        return ca.substitute(expression, ca.vertcat(*quiet), ca.SX.zeros(len(quiet))) if quiet else expression

    new_state_values = {name: symbol for name, symbol in zip(state_names, states)}
    new_discrete_values = {name: symbol for name, symbol in zip(source.discrete, discrete)}
    for w, branches in enumerate(when_slots):
        earlier_fired = ca.SX(0)
        for b, (condition_slot, assignments, reinits) in enumerate(branches):
            condition = at_event(values[condition_slot])
            fires = ca.logic_and(ca.logic_and(condition, ca.logic_not(condition_memory[w][b])),
                                 ca.logic_not(earlier_fired))
            earlier_fired = ca.logic_or(earlier_fired, fires)
            for name, slot in assignments:
                new_discrete_values[name] = ca.if_else(fires, at_event(values[slot]), new_discrete_values[name])
            for name, slot in reinits:
                if name not in new_state_values:
                    raise UnsupportedModelError(f"{model_name}: reinit({name}, …): {name!r} is not a state")
                new_state_values[name] = ca.if_else(fires, at_event(values[slot]), new_state_values[name])
    conditions_now = [[at_event(values[slot]) for slot, _, _ in branches] for branches in when_slots]
    comparisons = {"<": lambda a, b: a < b, "<=": lambda a, b: a <= b, ">": lambda a, b: a > b,
                   ">=": lambda a, b: a >= b}
    relations_now = [comparisons[operator](values[a], values[b]) for operator, a, b in relation_slots]
    new_discrete = ca.vertcat(
        *[new_discrete_values[name] for name in source.discrete],
        *[c for row in conditions_now for c in row],
        *[at_event(values[slot]) for slot in memory_slots.values()],
        *[at_event(r) for r in relations_now],
        *[ca.if_else(due[i], ca.floor((time - values[s]) / values[k] + 1e-9) + 1, sample_next[i])
          for i, (s, k) in enumerate(sample_slots)],
    )
    def settled(expression: ca.SX) -> ca.SX:
        """The value with no event happening and every relation at its current value."""
        quiet = between_events(expression)
        if not relations:
            return quiet
        return ca.substitute(quiet, ca.vertcat(*relations), ca.vertcat(*[between_events(r) for r in relations_now]))

    quiet_conditions = [[settled(values[slot]) for slot, _, _ in branches] for branches in when_slots]
    reset_discrete = ca.vertcat(
        *discrete,
        *[c for row in quiet_conditions for c in row],
        *[settled(values[slot]) for slot in memory_slots.values()],
        *[between_events(r) for r in relations_now],
        *sample_next,
    )
    indicators = []
    for relation, (operator, a, b) in zip(relations, relation_slots):
        # away from the relation's side by the hysteresis: rising through +eps (">") or -eps ("<")
        side = 2 * relation - 1 if operator in (">", ">=") else 1 - 2 * relation
        difference = values[a] - values[b]
        indicators.append(difference + side * HYSTERESIS * (1 + ca.fabs(values[a]) + ca.fabs(values[b])))
    hidden_starts = [0.0] * len(hidden)
    return EventSystem(
        discrete=list(discrete_variables),
        hidden_names=hidden_names,
        hidden_starts=hidden_starts,
        d=d,
        initial=initial,
        terminal=terminal,
        indicators=ca.vertcat(*[between_events(z) for z in indicators]),
        new_states=ca.vertcat(*[new_state_values[name] for name in state_names]),
        new_discrete=new_discrete,
        reset_discrete=reset_discrete,
        next_time=ca.mmin(ca.vertcat(*next_instants)) if next_instants else ca.SX(float("inf")),
        quiet=ca.vertcat(*sample_symbols, *flags),
    )

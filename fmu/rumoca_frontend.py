"""Modelica front end on rumoca: flatten with rumoca (isolated), translate its IR to the explicit model.

rumoca parses, flattens and checks the source, the Modelica Standard Library included, and gives
the flat DAE (``fmu.rumoca_ir``). It runs in a worker process of its own: it may crash on some
models (a segmentation fault on some ``redeclare`` + class-extends models), and a crash must be
that model's refusal, not the end of ``dipc build``. The worker keeps one rumoca Session per set
of roots, so a library is parsed once for every model built from it.

What rumoca does not give through its IR — the list of a package's models, their ``experiment``
annotation and description — is read from the source files by :mod:`fmu.class_index`.
"""
from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np

from .errors import ModelNotFoundError, UnsupportedModelError
from .class_index import ClassEntry, scan_file, scan_folder
from .frontend import Experiment
from .index_reduction import (STATE_SELECT_ALWAYS, STATE_SELECT_AVOID, STATE_SELECT_DEFAULT, STATE_SELECT_NEVER,
                              STATE_SELECT_PREFER, reduce_index)
from .rumoca_ir import IrTranslator, IrVariable
from .symbolic import (AlgebraicLoop, ExplicitModel, Variable, VariableAttributes, _column, _solve_sorted,
                       initialisation_problem, resolve_bindings)

#: A model's flattening may take this long (s) before the worker is deemed hung.
FLATTEN_TIME_LIMIT = 300.0


def _serve() -> None:
    """The worker's loop: a request per line on stdin (JSON: roots, path, model), an answer on
    stdout (a JSON header line with status and length, then the payload)."""
    import rumoca  # only in the worker: a crash of its native code ends this process alone

    sessions: dict[tuple[str, ...], object] = {}
    for line in sys.stdin.buffer:
        roots, path, model = json.loads(line)
        try:
            session = sessions.get(tuple(roots))
            if session is None:
                session = sessions[tuple(roots)] = rumoca.Session(roots=list(roots))
            status, payload = "ok", session.load(path, model=model).to_json("dae").encode()
        except Exception as error:  # rumoca's CompileError, ParseError …: the model's refusal, in its words
            message = f"{type(error).__name__}: {error}"
            if "Failed to load source root" in message:  # a file that does not parse: name it
                message = _syntax_errors(rumoca, roots) or message
            status, payload = "error", message.encode()
        sys.stdout.buffer.write(json.dumps({"status": status, "length": len(payload)}).encode() + b"\n")
        sys.stdout.buffer.write(payload)
        sys.stdout.buffer.flush()


_DIAGNOSTIC_PLACE = re.compile(r"╭─\[(?P<file>.+?):(?P<line>\d+):(?P<column>\d+)\]")
_DIAGNOSTIC_TEXT = re.compile(r"×\s*(?P<text>[^\n]+)")


def _syntax_errors(rumoca, roots: list[str]) -> str:
    """The first syntax error of each file under ``roots`` that does not parse, as ``file:line:
    column: what``; "" when every file parses. rumoca refuses a whole root for one such file
    ("Failed to load source root"), without naming it."""
    found = []
    for root in roots:
        for path in sorted(Path(root).rglob("*.mo")):
            for diagnostic in rumoca.validate(str(path)):
                if diagnostic.level != "error":
                    continue
                place, text = _DIAGNOSTIC_PLACE.search(diagnostic.message), _DIAGNOSTIC_TEXT.search(diagnostic.message)
                where = f"{place['file']}:{place['line']}:{place['column']}" if place else f"{path}:{diagnostic.line}"
                found.append(f"{where}: syntax error: {text['text'] if text else diagnostic.message.splitlines()[0]}")
                break
    return "; ".join(found)


class RumocaWorker:
    """One rumoca process (``python -m fmu.rumoca_frontend``), restarted after a crash."""

    def __init__(self):
        self._process: subprocess.Popen | None = None

    def flatten(self, roots: list[Path], path: Path, model: str) -> dict:
        """rumoca's DAE IR of ``model`` (``to_dict("dae")``).

        Raises
        ------
        UnsupportedModelError
            rumoca's refusal (its message: file, line and what is wrong), its crash or a hang.
        """
        if self._process is None or self._process.poll() is not None:
            self._process = subprocess.Popen([sys.executable, "-m", "fmu.rumoca_frontend"], stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, cwd=Path(__file__).resolve().parent.parent)
        request = [[str(Path(r).resolve()) for r in roots], str(Path(path).resolve()), model]
        process = self._process
        timer = threading.Timer(FLATTEN_TIME_LIMIT, process.kill)
        timer.start()
        try:
            process.stdin.write(json.dumps(request).encode() + b"\n")
            process.stdin.flush()
            header = process.stdout.readline()
            answer = json.loads(header) if header else None
            payload = process.stdout.read(answer["length"]) if answer else b""
        except (BrokenPipeError, ValueError):
            answer = None
        finally:
            timer.cancel()
        if answer is None:
            code = process.wait()
            self._process = None
            reason = (f"did not flatten the model within {FLATTEN_TIME_LIMIT:.0f} s" if code == -9
                      else f"crashed while flattening the model (exit {code})")
            raise UnsupportedModelError(f"{model}: rumoca {reason}; the model is refused")
        if answer["status"] == "error":
            raise UnsupportedModelError(f"{model}: rumoca refused the model: {payload.decode(errors='replace')}")
        return json.loads(payload)


_WORKER = RumocaWorker()


def flatten(roots: list[Path], path: Path, model: str) -> dict:
    """rumoca's DAE IR of ``model`` from the shared worker (see :class:`RumocaWorker`)."""
    return _WORKER.flatten(roots, path, model)


# ---------------------------------------------------------------------------------------------
_TYPE_NAMES = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "enumeration": "Integer"}


def _attribute_number(translator: IrTranslator, node: int | None, position) -> float | None:
    if node is None:
        return None
    value = translator.value(node)
    element = value[position] if value.shape else value[()]
    if not element.is_constant():
        return None
    number = float(element)
    return number if np.isfinite(number) else None


def _fixed(attributes: dict, position, count: int) -> bool:
    fixed = attributes.get("fixed")
    if not fixed:
        return False
    flat = np.broadcast_to(np.array(fixed, dtype=bool), (count,)) if len(fixed) in (1, count) else None
    if flat is None:
        return bool(fixed[0])
    return bool(flat[position])


@dataclass
class _Scalars:
    """The scalar elements of a group of IR variables, with their Variables."""

    variables: list[Variable]
    symbols: list[ca.SX]
    starts: list[ca.SX]
    sources: list[IrVariable]


def explicit_model_from_ir(document: dict, model_name: str, description: str = "") -> ExplicitModel:
    """Translate rumoca's DAE IR of ``model_name`` into an :class:`ExplicitModel`.

    Raises
    ------
    UnsupportedModelError
        For constructs outside the supported subset (naming the file and line), an unbalanced,
        singular or under-/over-determined model (naming equations and variables).
    """
    translator = IrTranslator(document, model_name)
    storage = translator.storage
    by_role: dict[str, list[IrVariable]] = {}
    for variable in translator.variables:
        by_role.setdefault(variable.role, []).append(variable)
    always_bound = _always_bound(translator)
    for role, variables in by_role.items():
        unassigned = [v for v in variables if v.index not in always_bound]
        if role not in ("state", "algebraic", "output", "input", "parameter", "constant") and unassigned:
            variable = unassigned[0]
            raise translator.unsupported(f"variable {variable.name!r} ({role.replace('_', ' ')}): discrete variables "
                                         "changed at events are not yet translated from rumoca's IR", span=variable.span)
    for key in ("relations", "discrete_real_equations", "time_events", "clocks", "delays"):
        if storage.get(key):
            raise translator.unsupported(f"{key.replace('_', ' ')} (events) are not yet translated from rumoca's IR",
                                         span=_first_span(storage[key][0]))
    # constants and parameters that cannot be FMU parameters (enumerations, structural) are folded
    folded = [v for v in by_role.get("parameter", []) + by_role.get("constant", [])
              if v.scalar_type != "string"
              and (v.role == "constant" or v.scalar_type not in ("real", "integer", "boolean")
                   or v.attributes.get("evaluable"))]
    _fold(translator, folded)
    translator.substitute({index: translator.value(node) for index, node in always_bound.items()})
    assertions = _assertions(translator)

    def scalars(variables: list[IrVariable], start_key: str = "start") -> _Scalars:
        result = _Scalars([], [], [], [])
        for variable in variables:
            attributes = variable.attributes
            start = translator.value(attributes[start_key]) if attributes.get(start_key) is not None else None
            count = int(np.prod(variable.shape)) if variable.shape else 1
            for k, (position, symbol) in enumerate(np.ndenumerate(variable.elements)):
                start_value = ca.SX(0) if start is None else (start[position] if start.shape else start[()])
                result.variables.append(Variable(
                    name=symbol.name(),
                    start=0.0,
                    attributes=VariableAttributes(
                        unit=attributes.get("unit") or "",
                        description=attributes.get("description") or "",
                        type_name=_TYPE_NAMES.get(variable.scalar_type, "Real"),
                        minimum=_attribute_number(translator, attributes.get("min"), position),
                        maximum=_attribute_number(translator, attributes.get("max"), position),
                        nominal=_attribute_number(translator, attributes.get("nominal"), position),
                        final=not attributes.get("is_tunable", True) and variable.role == "parameter",
                    ),
                    fixed=_fixed(attributes, k, count),
                ))
                result.symbols.append(symbol)
                result.starts.append(start_value)
                result.sources.append(variable)
        return result

    # String parameters (labels, file names) are neither FMU parameters nor in equations
    parameters = scalars([v for v in by_role.get("parameter", []) if v not in folded and v.scalar_type != "string"],
                         "binding")
    states = scalars(by_role.get("state", []))
    algebraics = scalars(by_role.get("algebraic", []) + by_role.get("output", []))
    inputs = scalars(by_role.get("input", []))
    outputs = {v.name for group in (states, algebraics) for v, source in zip(group.variables, group.sources)
               if source.attributes.get("causality") == "output"}

    # a parameter whose binding is a number is tunable; one bound to an expression is calculated
    tunable = [i for i, start in enumerate(parameters.starts)
               if start.is_constant() and parameters.sources[i].attributes.get("is_tunable", True)]
    calculated = [i for i in range(len(parameters.variables)) if i not in tunable]
    p_tunable = [parameters.symbols[i] for i in tunable]
    p_calculated = [parameters.symbols[i] for i in calculated]
    calculated_values = resolve_bindings(model_name, p_calculated, [parameters.starts[i] for i in calculated])

    def with_tunable_parameters(expression: ca.SX) -> ca.SX:
        if not p_calculated:
            return expression
        return ca.substitute(expression, ca.vertcat(*p_calculated), ca.vertcat(*calculated_values))

    defaults = ca.DM([float(parameters.starts[i]) for i in tunable])

    def default_value(expression: ca.SX, name: str) -> float:
        expression = with_tunable_parameters(ca.SX(expression))
        moving = ca.vertcat(translator.time, *states.symbols, *algebraics.symbols, *inputs.symbols)
        if ca.depends_on(expression, moving):
            raise UnsupportedModelError(f"{model_name}: variable {name!r}: start or binding value {expression} "
                                        "depends on variables; it may use parameters and constants only")
        return float(ca.Function("default", [ca.vertcat(*p_tunable)], [expression])(defaults))

    def with_defaults(group: _Scalars, values=None) -> list[Variable]:
        values = group.starts if values is None else values
        return [replace(v, start=default_value(value, v.name)) for v, value in zip(group.variables, values)]

    residuals, texts = _equations(translator, storage["continuous_equation_operations"])
    residual = with_tunable_parameters(_column(residuals))
    state_variables = with_defaults(states)
    algebraic_variables = with_defaults(algebraics)
    parameter_variables = [replace(parameters.variables[i], start=float(parameters.starts[i])) for i in tunable]
    calculated_variables = [replace(parameters.variables[i], start=default_value(value, parameters.variables[i].name),
                                    attributes=replace(parameters.variables[i].attributes, final=True))
                            for i, value in zip(calculated, calculated_values)]

    x_symbols = list(states.symbols)
    dx_symbols = [d for variable in by_role.get("state", []) for d in variable.derivatives.ravel()]
    z_symbols = list(algebraics.symbols)
    unknown_symbols = dx_symbols + z_symbols
    state_selects = {name: _STATE_SELECT[source.attributes.get("state_select", "Default")]
                     for group in (states, algebraics) for name, source in
                     zip((v.name for v in group.variables), group.sources)}
    reduced = reduce_index(lambda: state_selects, model_name, residual, texts, translator.time, state_variables,
                           x_symbols, dx_symbols, algebraic_variables, z_symbols, inputs.symbols, parameter_variables)
    if reduced is not None:
        state_variables, algebraic_variables, x_symbols = (reduced.state_variables, reduced.algebraic_variables,
                                                           reduced.states)
        residual, texts, unknown_symbols = reduced.residual, reduced.equation_texts, reduced.unknowns()
    unknown_names = [str(s) for s in unknown_symbols]
    loops: list[AlgebraicLoop] = []
    solution = _solve_sorted(model_name, residual, unknown_symbols, unknown_names, texts,
                             {v.name: v.start for v in algebraic_variables}, loops)
    unknown_column, solution_column = _column(unknown_symbols), _column(solution)

    def to_explicit(expression: ca.SX) -> ca.SX:
        expression = with_tunable_parameters(ca.SX(expression))
        return ca.substitute(expression, unknown_column, solution_column) if unknown_column.numel() else expression

    n_states = len(state_variables)
    model = ExplicitModel(
        name=model_name,
        description=description,
        time=translator.time,
        states=state_variables,
        inputs=with_defaults(inputs),
        parameters=parameter_variables,
        algebraics=algebraic_variables,
        outputs=outputs,
        x=_column(x_symbols),
        u=_column(inputs.symbols),
        p=_column(p_tunable),
        state_derivatives=_column(solution[:n_states]),
        algebraic_values=_column(solution[n_states:n_states + len(algebraic_variables)]),
        equation_texts=texts,
        calculated_parameters=calculated_variables,
        calculated_parameter_values=_column(calculated_values),
        loops=loops,
        assertions=[(to_explicit(condition), message)
                    for condition, message in assertions + translator.function_assertions],
    )
    initial_residuals, initial_texts = _equations(translator, storage.get("initialization_equation_operations", []))
    state_starts = [with_tunable_parameters(s) for s in states.starts]
    if reduced is not None:
        if initial_residuals or any(not s.is_constant() for s in state_starts):
            raise UnsupportedModelError(
                f"{model_name}: initial equations and start values given by expressions are not supported in a "
                "model that needs index reduction")
        return model
    fixed_algebraics = [(index, algebraics.starts[index], f"{variable.name} = {algebraics.starts[index]}")
                        for index, variable in enumerate(algebraics.variables) if variable.fixed]
    model.initialisation = initialisation_problem(model, initial_residuals, initial_texts, fixed_algebraics,
                                                  state_starts, to_explicit)
    return model


def _first_span(entry) -> dict | None:
    """The first source span found in an IR entry (its own provenance or a nested one)."""
    if isinstance(entry, dict):
        if isinstance(entry.get("span"), dict) and "source" in entry["span"]:
            return entry["span"]
        values = entry.values()
    elif isinstance(entry, list):
        values = entry
    else:
        return None
    return next((span for span in map(_first_span, values) if span), None)


def _always_bound(translator: IrTranslator) -> dict[int, int]:
    """Discrete variables bound for all time (``discrete_value_owners`` with one ``always`` branch,
    as a binding equation of an Integer or Boolean): variable index -> the node of its value."""
    bound = {}
    for owner in translator.storage.get("discrete_value_owners", []):
        branches = owner["branches"]
        if len(owner["targets"]) == 1 and len(branches) == 1 and branches[0]["activation"] == "always" \
                and len(branches[0]["values"]) == 1:
            bound[owner["targets"][0]] = branches[0]["values"][0]["value"]
    return bound


def _assertions(translator: IrTranslator) -> list[tuple[ca.SX, str]]:
    """The model's ``assert``s as (condition that must hold, message); other event actions are refused."""
    assertions = []
    for action in translator.storage.get("event_actions", []):
        (kind, body), = action["kind"].items() if isinstance(action["kind"], dict) else ((action["kind"], None),)
        span = (action.get("provenance") or {}).get("span")
        always = translator.storage["conditions"][action["trigger"]]["node"] == "always"
        if kind != "assert" or not always:
            raise translator.unsupported(f"event action {kind!r} (events) is not yet translated from rumoca's IR",
                                         span=span)
        # the action fires while its guard holds: the guard is the negated assertion
        holds = ca.logic_not(translator.condition(action["guard"]).reshape(())[()])
        assertions.append((holds, f"assertion at {translator.sources.where(span)}: {translator.sources.text(span)}"))
    return assertions


_STATE_SELECT = {"Never": STATE_SELECT_NEVER, "Avoid": STATE_SELECT_AVOID, "Default": STATE_SELECT_DEFAULT,
                 "Prefer": STATE_SELECT_PREFER, "Always": STATE_SELECT_ALWAYS}


def _fold(translator: IrTranslator, variables: list[IrVariable]) -> None:
    """Replace ``variables`` (constants, structural parameters) by their bindings' values, which
    must be known at translation."""
    bindings = []
    for variable in variables:
        binding = variable.attributes.get("binding")
        binding = variable.attributes.get("start") if binding is None else binding
        if binding is None:
            raise translator.unsupported(f"constant or structural parameter {variable.name!r} has no value",
                                         span=variable.span)
        bindings.append(np.broadcast_to(translator.value(binding), variable.shape).ravel())
    symbols = [e for variable in variables for e in variable.elements.ravel()]
    resolved = iter(resolve_bindings(translator.model_name, symbols, [e for value in bindings for e in value]))
    values = {}
    for variable in variables:
        value = np.empty(variable.shape, dtype=object)
        for position in np.ndindex(*variable.shape):
            value[position] = next(resolved)
        unknown = [e for e in value.ravel() if not e.is_constant()]
        if unknown:
            raise translator.unsupported(f"the value of {variable.name!r} is not known at translation ({unknown[0]}; "
                                         "constants and structural parameters must be)", span=variable.span)
        values[variable.index] = value
    translator.substitute(values)


def _equations(translator: IrTranslator, operations: list) -> tuple[list[ca.SX], list[str]]:
    residuals, texts = [], []
    for operation in operations:
        (kind, body), = operation.items()
        span = (body.get("provenance") or {}).get("span")
        if kind == "residual":
            values = [translator.value(body["residual"])]
        elif kind == "structured" and body.get("scalar_view") == "BinderSubstitution":  # a for-equation
            values = [value for point in translator.over_domain(
                body["domain"], lambda: [translator.value(b) for b in body["bodies"]]) for value in point]
        else:
            raise translator.unsupported(f"equation form {kind!r} is not supported", span=span)
        text = translator.sources.text(span) or f"equation {len(texts) + 1}"
        where = translator.sources.where(span)
        for number, (position, element) in enumerate((p, e) for value in values for p, e in np.ndenumerate(value)):
            residuals.append(element)
            label = text if len(values) == 1 and not position else f"{text} [{number + 1}]"
            texts.append(f"{label} ({where})" if where else label)
    return residuals, texts


def package_roots(folder: Path, libraries: list[Path]) -> list[Path]:
    """rumoca's roots (MODELICAPATH entries) for a package folder and its libraries."""
    roots = []
    for entry in [Path(folder), *map(Path, libraries)]:
        root = entry.parent if (entry / "package.mo").exists() else entry
        if root.resolve() not in roots:
            roots.append(root.resolve())
    return roots


def top_package_file(roots: list[Path], model_name: str) -> Path:
    """The file rumoca loads for ``model_name``: its top-level package's package.mo (or P.mo)."""
    top = model_name.split(".")[0]
    for root in roots:
        for candidate in (root / top / "package.mo", root / f"{top}.mo"):
            if candidate.exists():
                return candidate
    raise ModelNotFoundError(f"no package {top!r} for model {model_name} in {', '.join(map(str, roots))}")


@dataclass
class RumocaPackage:
    """A package folder and its libraries, built through rumoca.

    The interface :mod:`fmu.build` uses (model names, experiments, source hash, translation) over
    the class index of the package's own files (:mod:`fmu.class_index`); library classes are
    looked up in the one file that holds them, on use.
    """

    folder: Path
    libraries: tuple[Path, ...] = ()

    def __post_init__(self):
        self.folder = Path(self.folder)
        if not self.folder.is_dir():
            raise FileNotFoundError(f"Modelica folder {self.folder} does not exist")
        for library in self.libraries:
            if not Path(library).exists():
                raise FileNotFoundError(f"library {library} does not exist")
        self.roots = package_roots(self.folder, list(self.libraries))
        self.own = {entry.name: entry for entry in scan_folder(self.folder)}
        self._library_entries: dict[str, ClassEntry] = {}

    def source_hash(self) -> str:
        """SHA-256 over the package's files (names and contents) and the libraries' names."""
        digest = hashlib.sha256()
        for path in sorted(self.folder.rglob("*.mo")):
            digest.update(str(path.relative_to(self.folder)).encode())
            digest.update(path.read_bytes())
        for library in self.libraries:
            digest.update(str(Path(library).resolve()).encode())
        return digest.hexdigest()

    def model_names(self, kinds: tuple[str, ...] = ("model",)) -> list[str]:
        """The package's own non-partial classes of ``kinds``, in file order."""
        return [name for name, entry in self.own.items() if entry.kind in kinds and not entry.partial]

    def models_with_experiment(self) -> list[str]:
        """The package's own non-partial models with an ``experiment`` annotation."""
        return [name for name in self.model_names() if self.own[name].experiment() is not None]

    def entry(self, name: str) -> ClassEntry:
        """The class ``name`` of the package or of a library."""
        if name in self.own:
            return self.own[name]
        if name not in self._library_entries:
            parts = name.split(".")
            for root in self.roots:
                for depth in range(len(parts), 0, -1):
                    folder = root.joinpath(*parts[:depth - 1])
                    for candidate in (folder / f"{parts[depth - 1]}.mo", folder / parts[depth - 1] / "package.mo"):
                        if candidate.exists():
                            self._library_entries.update({e.name: e for e in scan_file(candidate)})
                if name in self._library_entries:
                    break
        if name not in self._library_entries:
            raise ModelNotFoundError(f"model {name} not found in {self.folder} or its libraries "
                                     f"({', '.join(map(str, self.libraries)) or 'none given'})")
        return self._library_entries[name]

    def resolve_model_name(self, name: str) -> str:
        """``name`` itself (the package's or a library's), or the package's one model ending in ``.name``."""
        own = self.model_names(("model", "block", "class"))
        if name in own:
            return name
        matches = [model for model in own if model.endswith("." + name)]
        if len(matches) == 1:
            return matches[0]
        if len(matches) > 1:
            raise ModelNotFoundError(f"model name {name!r} is ambiguous: {', '.join(matches)}")
        entry = self.entry(name)
        if entry.kind not in ("model", "block", "class") or entry.partial:
            raise ModelNotFoundError(f"{name} is a {'partial ' if entry.partial else ''}{entry.kind}, not a model")
        return name

    def experiment(self, name: str) -> Experiment:
        """The model's ``experiment`` annotation, defaults when it has none."""
        return self.entry(name).experiment() or Experiment()

    def model_description_text(self, name: str) -> str:
        return self.entry(name).description

    def explicit_model(self, name: str) -> ExplicitModel:
        """The model translated by rumoca and the symbolic middle."""
        document = flatten(self.roots, top_package_file(self.roots, name), name)
        return explicit_model_from_ir(document, name, self.model_description_text(name))


if __name__ == "__main__":
    _serve()

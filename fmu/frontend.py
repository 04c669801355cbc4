"""Modelica front end: parse a package folder and its libraries with pymoca and describe its models.

pymoca does the parsing, flattening and CasADi translation; this module adds what the FMU needs
around it: file-and-line syntax errors, libraries (``--library``, like MODELICAPATH), the list
of buildable (non-partial) models, declaration descriptions and units, ``final`` modifications,
and the ``experiment`` annotation.

Six pymoca 0.12 defects are worked around here, each with a test in
``tests/test_modelica_packaging.py``:

- merging a ``within P;`` file before ``P/package.mo`` keeps only P's classes (its constants,
  imports and annotations are lost): files are parsed package.mo first, folder by folder;
- a constant of another package used in an equation (``Lib.g``, or ``g`` through ``import``)
  is left unresolved (a bare ``KeyError`` later): :func:`_resolve_package_constants`;
- ``final`` in a modification (``extends Base(final up = -1)``) is not recorded:
  :func:`_record_final_modifications`;
- a variable of a derived type (``output SI.Length h "Height"``) loses ``input``/``output``
  and its description: :func:`_keep_declarations_of_typed_variables`;
- a syntax error in a lazily parsed library file does not name the file:
  :func:`_name_library_syntax_errors`;
- a modifier's right-hand side is taken in the modified component's scope (``sub(g = g)``
  binds ``sub.g`` to itself, not to the enclosing ``g``; ``sub(v = {g, 2*g})`` likewise), and a
  binding's subscripts are dropped (``q = p[2]`` becomes ``q = p``):
  :func:`_keep_flat_modifier_names` (tests in ``tests/test_modifier_scope.py``).
"""
from __future__ import annotations

import copy
import graphlib
import hashlib
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pymoca.ast
import pymoca.parser
import pymoca.tree
from pymoca.tree import LookupOptions, RecursionGuard
from pymoca.tree import _flattening

from . import pymoca_compat
from .errors import MissingLibraryError, ModelicaSyntaxError, ModelNotFoundError

_LINE_IN_MESSAGE = re.compile(r"\(input, line (\d+)\)")
# Classes every pymoca tree starts with (Real, Integer, StateSelect, ...): no package defines them.
_BUILTIN_CLASSES = frozenset(pymoca.ast.Tree().classes)


@dataclass(frozen=True)
class Experiment:
    """Default experiment of a model (``experiment`` annotation); times in s."""

    start_time: float = 0.0
    stop_time: float = 1.0
    tolerance: float = 1e-6
    interval: float | None = None


@dataclass(frozen=True)
class ModelicaPackage:
    """A parsed folder of Modelica files, with the libraries it may use.

    ``files`` are the package's own files, ``library_files`` those of the libraries (both in
    the source hash); ``own_classes`` the top-level classes the package's files define: only
    their models are built.
    """

    folder: Path
    files: tuple[Path, ...]
    tree: pymoca.ast.Tree
    library_files: tuple[Path, ...] = ()
    own_classes: tuple[str, ...] = ()
    flat_cache: dict = field(default_factory=dict, compare=False, repr=False)

    def source_hash(self) -> str:
        """SHA-256 over every file's name and content, the libraries' included."""
        digest = hashlib.sha256()
        for path in self.files:
            digest.update(str(path.relative_to(self.folder)).encode())
            digest.update(path.read_bytes())
        for path in self.library_files:
            digest.update(str(path).encode())
            digest.update(path.read_bytes())
        return digest.hexdigest()

    def model_names(self, kinds: tuple[str, ...] = ("model",)) -> list[str]:
        """Fully qualified names of the package's non-partial classes of ``kinds``, in package order."""
        names: list[str] = []

        def visit(qualified: str, cls) -> None:
            if cls.type in kinds and not cls.partial:
                names.append(qualified)
            for name, inner in cls.classes.items():
                visit(f"{qualified}.{name}", inner)

        for top in self.own_classes:
            visit(top, self.tree.classes[top])
        return names

    def models_with_experiment(self) -> list[str]:
        """The non-partial models that carry an ``experiment`` annotation."""
        return [name for name in self.model_names()
                if _annotation_entry(self.model_class(name).annotation, "experiment") is not None]

    def resolve_model_name(self, name: str) -> str:
        """The fully qualified model (or block) for ``name``: itself, or the one whose name ends
        in ``.name`` (a short name).

        Raises
        ------
        ModelNotFoundError
            When no model, or more than one, has that name; the message lists the candidates.
        """
        models = self.model_names(("model", "block"))
        if name in models:
            return name
        matches = [model for model in models if model.endswith("." + name)]
        if len(matches) == 1:
            return matches[0]
        if matches:
            raise ModelNotFoundError(f"model name {name!r} is ambiguous: {', '.join(matches)}; give the full name")
        raise ModelNotFoundError(f"model {name!r} not found in {self.folder}; available: {', '.join(models)}")

    def missing_libraries(self, qualified_name: str) -> dict[str, str]:
        """Top-level packages that the model's package names (by ``import`` or a qualified
        type or base class) but that no loaded file defines: {package: first reference}."""
        missing: dict[str, str] = {}
        top = self.tree.classes[qualified_name.split(".")[0]]

        def known_roots(cls) -> set[str]:
            roots = set(self.tree.classes)
            while cls is not None:
                roots |= set(getattr(cls, "classes", {})) | set(getattr(cls, "imports", {}))
                cls = cls.parent
            return roots

        def visit(cls) -> None:
            references = [str(clause.components[0]) if isinstance(clause, pymoca.ast.ImportClause) else str(clause)
                          for clause in cls.imports.values()]
            references += [str(extends.component) for extends in cls.extends if extends.component is not None]
            references += [str(symbol.type) for symbol in cls.symbols.values()
                           if isinstance(symbol.type, pymoca.ast.ComponentRef) and symbol.type.child]
            roots = known_roots(cls)
            for reference in references:
                root = reference.split(".")[0]
                if root not in roots:
                    missing.setdefault(root, reference)
            for inner in cls.classes.values():
                visit(inner)

        visit(top)
        return missing

    def final_names(self, qualified_name: str) -> set[str]:
        """Flat names of the model's ``final`` variables: declared so, or made so by a
        modification (``extends Base(final up = -1)``, ``Part part(final k = 2)``) in the model
        or its base classes."""
        finals = {name for name, symbol in self._flat_symbols(qualified_name).items() if symbol.final}

        def visit(cls, prefix: str, depth: int) -> None:
            if depth > 20:  # a cyclic extends is pymoca's error to report, not a reason to hang
                return
            for extends in cls.extends:
                _add_final_arguments(extends.class_modification, prefix, finals)
                base = _lookup_class(cls, str(extends.component))
                if base is not None:
                    visit(base, prefix, depth + 1)
            for name, symbol in cls.symbols.items():
                _add_final_arguments(symbol.class_modification, f"{prefix}{name}.", finals)

        visit(self.model_class(qualified_name), "", 0)
        return finals

    def model_class(self, qualified_name: str):
        """Return the (unflattened) class node of ``qualified_name``."""
        node = self.tree
        for part in qualified_name.split("."):
            if part not in node.classes:
                raise ModelNotFoundError(
                    f"model {qualified_name!r} not found in {self.folder}; available: "
                    + ", ".join(self.model_names())
                )
            node = node.classes[part]
        return node

    def _flat_tree(self, qualified_name: str):
        """The flattened model and the functions it calls (flattened once per model)."""
        if qualified_name not in self.flat_cache:
            self.flat_cache[qualified_name] = pymoca.tree.flatten(
                self.tree, pymoca.ast.ComponentRef.from_string(qualified_name))
        return self.flat_cache[qualified_name]

    def _flat_class(self, qualified_name: str):
        """The flattened model."""
        return self._flat_tree(qualified_name).classes[qualified_name]

    def _flat_symbols(self, qualified_name: str) -> dict:
        """The flattened model's symbols by flat name."""
        return self._flat_class(qualified_name).symbols

    def check_types(self, qualified_name: str) -> None:
        """Refuse a dotted name that names nothing, a Boolean in arithmetic, a number where a
        Boolean belongs, an equation between a Boolean and a number, a parameter or constant
        whose binding depends on itself (pymoca checks none), and an array of components (which
        pymoca flattens into arrays that its CasADi translation cannot index).

        Raises
        ------
        UnsupportedModelError
            ``file:line: model: type mismatch: ...``, at the first use of the offending name;
            ``file:line: model: the binding of ... depends on itself: k -> k``, at the binding;
            ``file:line: model: sub is an array of components ...``, at its declaration.
        """
        from .errors import UnsupportedModelError

        flat = self._flat_class(qualified_name)
        component_array = _component_array(flat.symbols)
        if component_array:
            component, _, short = component_array.rpartition(".")
            raise UnsupportedModelError(
                f"{_where(self, qualified_name, short, component=component)}{qualified_name}: {component_array} is "
                "an array of components, which is not supported; declare the components one by one")
        cycle = _binding_cycle(flat.symbols)
        if cycle:  # pymoca takes k = k (extends Base(k = k)) as a binding, a = b, b = a too
            raise UnsupportedModelError(f"{_where_bound(self, qualified_name, cycle)}{qualified_name}: "
                                        f"{_cycle_text(cycle, flat.symbols)}")
        equations = list(_equations(flat.equations + flat.initial_equations))
        for reference in _unresolved_references(equations):  # pymoca would read x.z as x
            where = _where(self, qualified_name, reference, in_equations=True)
            root = reference.split(".")[0]
            is_variable = any(name == root or name.startswith(root + ".") for name in flat.symbols)
            if root not in self.tree.classes and not is_variable:
                raise MissingLibraryError(f"{where}{qualified_name}: undeclared name {reference!r}: no variable "
                                          f"{root}, and no library named {root} was given (--library DIR)")
            raise UnsupportedModelError(f"{where}{qualified_name}: undeclared name {reference!r}")
        try:
            for name, symbol in flat.symbols.items():
                _binding_types(name, symbol)
            for equation in equations:
                _equation_types(equation, flat.symbols)
        except _TypeMismatch as mismatch:
            where = _where(self, qualified_name, mismatch.name, in_equations=mismatch.in_equations)
            raise UnsupportedModelError(f"{where}{qualified_name}: type mismatch: {mismatch}") from None

    def descriptions(self, qualified_name: str) -> dict[str, str]:
        """Description strings of every declaration of the flattened model, by variable name."""
        return {name: symbol.comment or "" for name, symbol in self._flat_symbols(qualified_name).items()}

    def experiment(self, qualified_name: str) -> Experiment:
        """The model's ``experiment`` annotation, defaults where absent."""
        values = _annotation_values(self.model_class(qualified_name).annotation, "experiment")
        return Experiment(
            start_time=float(values.get("StartTime", 0.0)),
            stop_time=float(values.get("StopTime", 1.0)),
            tolerance=float(values.get("Tolerance", 1e-6)),
            interval=float(values["Interval"]) if "Interval" in values else None,
        )

    def model_description_text(self, qualified_name: str) -> str:
        """The class description string of the model."""
        return self.model_class(qualified_name).comment or ""


def _annotation_entry(annotation, entry: str):
    """The element modification ``entry`` of a class annotation, or None."""
    if annotation is None:
        return None
    for argument in annotation.arguments:
        element = argument.value
        component = getattr(element, "component", None)
        if component is not None and component.name == entry:
            return element
    return None


def _annotation_values(annotation, entry: str) -> dict[str, object]:
    """Scalar modifications of ``entry`` in a class annotation, e.g. experiment(StopTime=3);
    vendor entries (``__OpenModelica_...``) and anything not a literal are ignored."""
    element = _annotation_entry(annotation, entry)
    if element is None:
        return {}
    values = {}
    for modification in element.modifications:
        for inner in getattr(modification, "arguments", []):
            component = getattr(inner.value, "component", None)
            modifications = getattr(inner.value, "modifications", None)
            if component is None or not modifications or not hasattr(modifications[0], "value"):
                continue
            values[component.name] = modifications[0].value
    return values


def _lookup_class(scope, dotted_name: str):
    """The class ``dotted_name`` as seen from ``scope`` (pymoca's name lookup), or None."""
    try:
        found = pymoca.tree.find_name(scope, dotted_name)
    except Exception:  # pymoca raises bare errors for names it cannot resolve
        return None
    return found if isinstance(found, pymoca.ast.Class) else None


def _add_final_arguments(modification, prefix: str, finals: set[str]) -> None:
    """Add the flat names that ``modification``'s ``final`` arguments bind, nested ones included."""
    if modification is None:
        return
    for argument in modification.arguments:
        element = argument.value
        if not isinstance(element, pymoca.ast.ElementModification):
            continue
        name = prefix + str(element.component)
        if getattr(argument, "final", False):
            finals.add(name)
        for inner in element.modifications:
            if isinstance(inner, pymoca.ast.ClassModification):
                _add_final_arguments(inner, name + ".", finals)


def load_package(folder: str | Path, libraries: tuple[str | Path, ...] | list = ()) -> ModelicaPackage:
    """Parse every ``.mo`` file below ``folder``; load each library folder lazily.

    A library folder is either one package (it holds ``package.mo``, the folder named as the
    package) or, like a MODELICAPATH entry, a folder of packages; a library file is parsed when
    a model first uses one of its classes.

    Raises
    ------
    ModelicaSyntaxError
        Naming the file and line of the first syntax error in any file.
    FileNotFoundError
        When ``folder`` or a library holds no Modelica file.
    """
    folder = Path(folder).resolve()
    files = _modelica_files(folder)
    library_folders = [Path(library).resolve() for library in libraries]
    for library in library_folders:
        if not library.is_dir():
            raise FileNotFoundError(f"library {library}: not a folder; give the folder that holds the package "
                                    "(its package.mo), or a folder of packages")
    library_files = tuple(path for library in library_folders for path in _modelica_files(library))
    own = _merged_tree(files)
    own_classes = tuple(name for name in own.classes if name not in _BUILTIN_CLASSES)
    if not library_folders:
        tree = own
    else:
        # a library's classes are parsed when first used (pymoca's MODELICAPATH tree): a large
        # library costs only what the models use
        tree = pymoca.parser.modelicapath_to_tree(library_folders)
        clashes = set(own_classes) & set(tree.classes)
        if clashes:
            raise ModelNotFoundError(f"{folder} and a library both define {', '.join(sorted(clashes))}; "
                                     "give each package once")
        tree.extend(own)
    return ModelicaPackage(folder=folder, files=files, tree=tree, library_files=library_files,
                           own_classes=own_classes)


def _modelica_files(folder: Path) -> tuple[Path, ...]:
    """The ``.mo`` files below ``folder``, each folder's package.mo before its other files and
    subfolders: pymoca merges a later package.mo's classes only, so it must come first."""
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder")

    def order(path: Path):
        parts = path.relative_to(folder).parts
        return [(1, part) for part in parts[:-1]] + [(0, "") if parts[-1] == "package.mo" else (1, parts[-1])]

    files = tuple(sorted(folder.rglob("*.mo"), key=order))
    if not files:
        raise FileNotFoundError(f"{folder}: no Modelica (.mo) files found")
    return files


def _merged_tree(files: tuple[Path, ...]) -> pymoca.ast.Tree:
    tree = None
    for path in files:
        parsed = _parse_file(path)
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    return tree


def _parse_file(path: Path) -> pymoca.ast.Tree:
    try:
        # uncached: pymoca's parse cache would return trees parsed without this module's patches
        return pymoca.parser.parse(path.read_text(encoding="utf-8"), bypass_cache=True)
    except Exception as error:
        raise _syntax_error(path, error) from None


def _syntax_error(path: Path, error: Exception) -> ModelicaSyntaxError:
    """pymoca's refusal of ``path`` as a syntax error naming the file and line."""
    message = str(error)
    if isinstance(error, pymoca.parser.ModelicaSyntaxError):
        match = _LINE_IN_MESSAGE.search(message)
        return ModelicaSyntaxError(str(path), int(match.group(1)) if match else None,
                                   _LINE_IN_MESSAGE.sub("", message).strip())
    match = re.search(r"\bline (\d+)", message)  # pymoca refuses some valid syntax with bare errors
    return ModelicaSyntaxError(str(path), int(match.group(1)) if match else None, f"not supported by pymoca: {message}")


def _name_library_syntax_errors() -> None:
    """Patch pymoca's lazily parsed library classes to name their file in a syntax error."""
    lazy = pymoca.parser.LazyParseClass
    original = lazy._parse_in_place
    if getattr(original, "dipc_patched", False):
        return

    def parse_in_place(self) -> None:
        try:
            original(self)
        except Exception as error:
            raise _syntax_error(vars(self)["path"], error) from None

    parse_in_place.dipc_patched = True
    lazy._parse_in_place = parse_in_place


def _record_final_modifications() -> None:
    """Patch pymoca's parser to keep ``final`` on modification arguments (it drops it)."""
    listener = pymoca.parser.ASTListener
    original = listener.exitArgument
    if getattr(original, "dipc_patched", False):
        return

    def exit_argument(self, ctx) -> None:
        original(self, ctx)
        production = ctx.element_modification_or_replaceable()
        self.ast[ctx].final = production is not None and production.FINAL() is not None

    exit_argument.dipc_patched = True
    listener.exitArgument = exit_argument


# The class whose equations pymoca is resolving: the scope a package constant is looked up in.
_EQUATION_SCOPES: list = []


def _resolve_package_constants() -> None:
    """Patch pymoca's equation flattening to resolve constants of other packages.

    pymoca resolves an equation's names against the flat model only, so ``Lib.g`` (or ``g``
    imported from ``Lib``) stays unresolved. Where it gives up on a name, this looks the name
    up from the class the equation was written in and, if it is a constant, adds it to the
    flat model (as pymoca already does for constants used in modifications).
    """
    resolver = _flattening._EquationRefResolver
    original_enter = resolver.enterComponentRef
    if getattr(original_enter, "dipc_patched", False):
        return
    original_collect = _flattening._collect_and_resolve_equations

    def collect(instance, flat_class, prefix):
        _EQUATION_SCOPES.append(instance)
        try:
            return original_collect(instance, flat_class, prefix)
        finally:
            _EQUATION_SCOPES.pop()

    def enter_component_ref(self, tree) -> None:
        original_enter(self, tree)
        if self.depth != self.cutoff_depth or not _EQUATION_SCOPES:
            return  # resolved by pymoca, or inside a name it gave up on
        flat_name = _package_constant(tree, _EQUATION_SCOPES[-1], self.flat_class)
        if flat_name is not None:
            tree.name, tree.child = flat_name, []
            self.cutoff_depth = sys.maxsize

    enter_component_ref.dipc_patched = True
    resolver.enterComponentRef = enter_component_ref
    _flattening._collect_and_resolve_equations = collect


def _package_constant(reference, scope, flat_class) -> str | None:
    """Flat name of the constant ``reference`` names from ``scope``, added to ``flat_class``;
    None when it names no constant (time, a function, a loop index, an undeclared name)."""
    parts = [reference.name]
    child = reference
    while child.child:
        child = child.child[0]
        parts.append(child.name)
    before = set(flat_class.symbols)
    try:
        element = _flattening._resolve_name(".".join(parts), scope, flat_class, guard=RecursionGuard(),
                                            opts=LookupOptions(instantiate_in_place=False))
    except Exception:  # pymoca raises bare errors for names it cannot resolve
        element = None
    if element is not None and "constant" in getattr(element, "prefixes", ()) and element.name in flat_class.symbols:
        value = _flattening._get_constant_value(element)  # found by lookup, its binding is still a modification
        if value is not None:
            element.value = value
        return element.name
    for added in set(flat_class.symbols) - before:  # a lookup that found no constant adds nothing
        del flat_class.symbols[added]
    return None


def _keep_declarations_of_typed_variables() -> None:
    """Patch pymoca's flattening to keep ``input``/``output`` and the description string of a
    top-level variable whose type is a derived type (``output SI.Length h "Height"``): pymoca
    strips both from the variable it makes of the type's Real."""
    original = _flattening._flatten_instance
    if getattr(original, "dipc_patched", False):
        return

    def flatten_instance(instance, flat_class, *, guard=None, opts=None, prefix=""):
        original(instance, flat_class, guard=guard, opts=opts, prefix=prefix)
        for name, symbol in list(instance.symbols.items()):
            flat_name = f"{prefix}.{name}" if prefix else name
            variable = flat_class.symbols.get(flat_name)
            if variable is None or variable is symbol or name in pymoca.tree.InstanceTree.BUILTIN_TYPES:
                continue
            if not prefix:  # a nested component's causality is not the model's (MLS 9.1.1)
                variable.prefixes += [p for p in ("input", "output") if p in symbol.prefixes
                                      and p not in variable.prefixes]
            if not variable.comment and symbol.comment:
                variable.comment = symbol.comment

    flatten_instance.dipc_patched = True
    _flattening._flatten_instance = flatten_instance


def _keep_flat_modifier_names() -> None:
    """Patch pymoca's flattening so that a name in a modifier keeps the flat name it was resolved to.

    pymoca resolves ``g`` in ``Sub sub(g = g)`` in the scope the modification is written in, to
    the flat ``g`` (MLS 7.2.4), but ``flatten_to_tree`` then walks every binding once more and
    prefixes its names with the component's own prefix, so the binding becomes ``sub.g = sub.g``.
    The names pymoca already resolved are marked here and left alone by that walk; the names it
    did not resolve (``time``, a loop index) still get the prefix. pymoca resolves no name in an
    array (``sub(v = {g, 2*g})``, ``sub(v = 2*{g, g})``) and drops the subscripts of the names it
    resolves (``q = p[2]`` and ``y = 2*s.x[2]`` become ``q = p`` and ``y = 2*s.x``): the names of
    arrays and subscripted names are resolved here the same way, in the modification's scope,
    their subscripts kept.
    """
    original_to_ast_value = _flattening._to_ast_value
    if getattr(original_to_ast_value, "dipc_patched", False):
        return
    original_rewrite = _flattening._rewrite_expression_crefs
    original_enter = _flattening.ComponentRefFlattener.enterComponentRef
    original_resolve_attribute = _flattening._resolve_modification_attribute

    def to_ast_value(value):
        result = original_to_ast_value(value)
        if isinstance(value, pymoca.tree.InstanceSymbol) and isinstance(result, pymoca.ast.ComponentRef):
            result.dipc_flat_name = True  # a fresh node holding the resolved flat name
        return result

    def rewrite_expression_crefs(expression, *args):
        """pymoca's renaming of an expression's names to flat ones, into arrays and subscripts too
        (``expression`` may be an ``Array``); pymoca recurses through this module attribute, so
        nested expressions come here as well."""
        if isinstance(expression, pymoca.ast.Array):  # pymoca renames an expression's operands in place
            expression = pymoca.ast.Expression(operator="{}", operands=expression.values)
        references = [operand for operand in expression.operands if isinstance(operand, pymoca.ast.ComponentRef)]
        children = [id(reference.child) for reference in references]
        subscripts = [_merged_subscripts(reference) for reference in references]
        original_rewrite(expression, *args)
        for reference, child, merged in zip(references, children, subscripts):
            if id(reference.child) != child:  # pymoca gives a resolved name a new (empty) child list
                reference.dipc_flat_name = True
            if id(reference.child) != child and merged:
                reference.indices = merged
                for subscript in merged:  # p[n]: n in the same scope as p
                    rewrite_expression_crefs(pymoca.ast.Expression(operator="[]", operands=subscript), *args)
        for operand in expression.operands:
            if isinstance(operand, pymoca.ast.Array):
                rewrite_expression_crefs(operand, *args)

    def resolve_modification_attribute(symbol, arg, *, flat_class, guard, opts) -> None:
        original_resolve_attribute(symbol, arg, flat_class=flat_class, guard=guard, opts=opts)
        written = arg.value.modifications[0]
        if isinstance(written, pymoca.ast.Array) or (
                isinstance(written, pymoca.ast.ComponentRef) and _merged_subscripts(written)):
            scope = arg.scope if isinstance(arg.scope, pymoca.tree.InstanceClass) else symbol.parent_instance
            value = copy.deepcopy(written)  # the parsed tree's own node: other models flatten it again
            rewrite_expression_crefs(pymoca.ast.Expression(operator="()", operands=[value]),  # pymoca's scope,
                                     scope, symbol.parent_instance, flat_class, guard, opts)  # as for an expression
            setattr(symbol, arg.value.component.name, value)

    def enter_component_ref(self, tree) -> None:
        if getattr(tree, "dipc_flat_name", False):
            self.depth += 1
            self.cutoff_depth = min(self.cutoff_depth, self.depth)  # skip the name and its parts
            return
        original_enter(self, tree)

    to_ast_value.dipc_patched = True
    _flattening._to_ast_value = to_ast_value
    _flattening._rewrite_expression_crefs = rewrite_expression_crefs
    _flattening._resolve_modification_attribute = resolve_modification_attribute
    _flattening.ComponentRefFlattener.enterComponentRef = enter_component_ref


def _merged_subscripts(reference) -> list:
    """The subscripts of ``s.x[2]`` as its flat name ``s.x`` takes them: the parts' subscript lists
    in order (``[[None], [2]]``, as pymoca merges them in equations); ``[]`` for none."""
    merged, part = [], reference
    while True:
        merged += [list(subscripts) for subscripts in part.indices]
        if not part.child:
            break
        part = part.child[0]
    return merged if any(index is not None for subscripts in merged for index in subscripts) else []


_record_final_modifications()
_name_library_syntax_errors()
_resolve_package_constants()
_keep_declarations_of_typed_variables()
_keep_flat_modifier_names()
pymoca_compat.apply()  # expressions, assert, functions: fmu/pymoca_compat.py


_CLASS_KEYWORDS = r"(?:model|block|class|connector|record|package|function|type)"
_NOT_FOUND = re.compile(r"Type (\S+) of symbol (\S+) not found")
_UNRESOLVED = re.compile(r"Unable to resolve (\S+) in scope")
# CasADi's Python operators, as pymoca calls them:
# "GenericExpressionCommon.sin() takes 1 positional argument but 2 were given"
_INDEX_OUT_OF_BOUNDS = re.compile(r"Index (-?\d+) of symbol (\S+) is out of bounds\. Index should be in range "
                                  r"\[(-?\d+),\s*(-?\d+)\]")
_ARGUMENT_COUNT = re.compile(r"(?:\w+\.)?(\w+)\(\) takes (\d+) positional arguments? but (\d+) (?:was|were) given")
# CasADi calling a Modelica function (its name with "_" for "."): "Error in Function::call for
# 'Model_twice' ... Incorrect number of inputs: Expected 1, got 2"
_FUNCTION_INPUT_COUNT = re.compile(
    r"Function::call for '(\w+)'.*?Incorrect number of inputs: Expected (\d+), got (\d+)", re.DOTALL)


def explain_failure(package: ModelicaPackage, model_name: str, error: Exception) -> Exception:
    """The error of this stage that says what a pymoca or CasADi failure on ``model_name`` means,
    with the file and line where the source shows it (pymoca keeps no positions)."""
    from .errors import UnsupportedModelError  # one module of errors; local to keep the import list short

    if isinstance(error, (MissingLibraryError, ModelNotFoundError, ModelicaSyntaxError)) or (
            isinstance(error, UnsupportedModelError) and error.__cause__ is None):
        return error
    cause = error.__cause__ or error
    missing = package.missing_libraries(model_name)
    if missing:
        root, reference = next(iter(missing.items()))
        where = _where(package, model_name, reference.split(".")[-1] if "." not in reference else reference)
        return MissingLibraryError(
            f"{where}{model_name} uses {reference}, but no library named {root} was given; "
            f"pass the folder that holds package {root} with --library DIR")
    text = str(cause)
    if isinstance(cause, KeyError) and cause.args and isinstance(cause.args[0], str):
        name = cause.args[0]
        return UnsupportedModelError(f"{_where(package, model_name, name)}{model_name}: undeclared name {name!r}")
    match = _NOT_FOUND.search(text)
    if match:
        type_name, symbol = match.groups()
        return UnsupportedModelError(f"{_where(package, model_name, symbol.split('.')[-1])}{model_name}: "
                                     f"type {type_name} of {symbol} not found")
    match = _UNRESOLVED.search(text)
    if match:
        name = match.group(1)
        return UnsupportedModelError(f"{_where(package, model_name, name)}{model_name}: undeclared name {name!r}")
    match = _INDEX_OUT_OF_BOUNDS.search(text)
    if match:  # pymoca unrolled a for-equation: point at the subscript that can reach the index
        index, symbol, first, last = match.groups()
        name = re.escape(symbol.split(".")[-1])
        subscript = re.compile(rf"(?<![\w.]){name}\s*\[\s*(?:{index}|[^\]]*[-+][^\]]*)\s*\]")
        where = (_where(package, model_name, symbol, in_equations=True, token=subscript)
                 or _where(package, model_name, symbol.split(".")[-1], in_equations=True))
        return UnsupportedModelError(f"{where}{model_name}: index {index} of {symbol} is out of bounds: {symbol} "
                                     f"has size {int(last) - int(first) + 1} (indices {first} to {last})")
    argument_count = _ARGUMENT_COUNT.search(text)
    function_call = _FUNCTION_INPUT_COUNT.search(text)
    if function_call:  # a Modelica function: its source name is the flat function whose mangled name this is
        mangled, expected, given = function_call.groups()
        functions = [name for name in package._flat_tree(model_name).classes if name != model_name]
        qualified = next((name for name in functions if name.replace(".", "_") == mangled), mangled)
        name = qualified.split(".")[-1]
        return UnsupportedModelError(f"{_where(package, model_name, name, in_equations=True)}{model_name}: wrong "
                                     f"number of arguments in a call of {qualified}: takes {expected}, {given} given")
    if argument_count:  # a built-in function called with the wrong number of arguments
        name, expected, given = argument_count.groups()
        return UnsupportedModelError(f"{_where(package, model_name, name)}{model_name}: wrong number of arguments "
                                     f"in a call of {name}: takes {expected}, {given} given")
    detail = text if text and text != "None" else type(cause).__name__
    return UnsupportedModelError(f"{model_name}: the model could not be translated: {detail.strip()}")


def _where(package: ModelicaPackage, model_name: str, name: str, in_equations: bool = False,
           token: re.Pattern | None = None, component: str = "") -> str:
    """``file:line: `` of the first use of ``name`` (or the first match of ``token``) in the model,
    its base classes, the classes of the components along the flat name ``component``
    (``middle.body``: Middle's, then Falling's) or a function of the package (in an equation
    section if ``in_equations``), else ``""``."""
    token = token or re.compile(r"(?<![\w.])" + re.escape(name) + r"(?![\w])")
    model = package.model_class(model_name)
    classes = [model_name.split(".")[-1]] + [base.name for base in _base_classes(model)]
    scope = model
    for part in component.split(".") if component else []:  # where a component's bindings are written
        scope = _component_class(scope, part)
        if scope is None:
            break
        classes += [cls.name for cls in [scope, *_base_classes(scope)] if cls.name not in classes]
    classes += [name for name in _function_names(package.tree) if name not in classes]  # pymoca flattens calls in
    for class_name in classes:
        header = re.compile(rf"^\s*(?:\w+\s+)*{_CLASS_KEYWORDS}\s+{re.escape(class_name)}\b")
        for path in package.files + package.library_files:
            lines = path.read_text(encoding="utf-8").splitlines()
            inside, in_section = False, not in_equations
            for number, line in enumerate(lines, start=1):
                code = re.sub(r'"[^"]*"', '""', line).split("//")[0]
                if not inside:
                    inside = bool(header.match(code))
                    continue
                if re.match(rf"^\s*end\s+{re.escape(class_name)}\s*;", code):
                    break
                in_section = in_section or bool(re.match(r"^\s*(initial\s+)?equation\b", code))
                if in_section and token.search(code) and not re.match(r"^\s*end\s+\w+\s*;", code):
                    return f"{path}:{number}: "
    return ""


def _base_classes(cls) -> list:
    """The classes ``cls`` extends, directly or through others, each once."""
    found, pending = [], [cls]
    while pending:
        current = pending.pop()
        for extends in current.extends:
            base = _lookup_class(current, str(extends.component))
            if base is not None and all(base is not known for known in found):
                found.append(base)
                pending.append(base)
    return found


def _component_class(cls, name: str):
    """The class of the component ``name`` declared in ``cls`` or a class it extends, or None."""
    for declaring in [cls, *_base_classes(cls)]:
        symbol = declaring.symbols.get(name)
        if symbol is not None:
            return _lookup_class(declaring, str(symbol.type))
    return None


def _where_bound(package: ModelicaPackage, model_name: str, cycle: list[str]) -> str:
    """``file:line: `` of the binding of ``cycle[0]`` that names ``cycle[1]`` (``k = k`` in
    ``extends Base(k = k)``, ``a = 2*b``), else of its declaration, else ``""``."""
    bound, named = cycle[0], cycle[1 % len(cycle)]
    component, _, short = bound.rpartition(".")
    binding = re.compile(rf"(?<![\w.]){re.escape(short)}\s*=(?!=)[^;]*?(?<!\w){re.escape(named.split('.')[-1])}"
                         r"(?!\w)")
    return (_where(package, model_name, short, token=binding, component=component)
            or _where(package, model_name, short, component=component))


def _binding_cycle(symbols: dict) -> list[str]:
    """Flat names of parameters and constants whose bindings depend on each other in a cycle,
    each depending on the next and the last on the first, from the one declared first (``[a, b]``
    for a = b, b = 2*a; ``[k]`` for k = k); ``[]`` when there is none."""
    bound = [name for name, symbol in symbols.items()
             if {"parameter", "constant"} & set(symbol.prefixes) and isinstance(symbol.value, pymoca.ast.Node)]
    depends_on = {name: [reference for reference in _names_in(symbols[name].value) if reference in bound]
                  for name in bound}
    try:
        graphlib.TopologicalSorter(depends_on).prepare()
    except graphlib.CycleError as error:
        # error.args[1] is [n0, n1, ..., n0], each name a dependency of the next: reversed, each
        # depends on the next
        cycle = error.args[1][:0:-1]
        first = min(range(len(cycle)), key=lambda i: bound.index(cycle[i]))
        return cycle[first:] + cycle[:first]
    return []


def _component_array(symbols: dict) -> str | None:
    """The flat name of the first array of components (``sub`` of ``Sub sub[2]``), or None:
    pymoca gives a flat variable one dimension list per level of its name."""
    for name, symbol in symbols.items():
        for level, dimensions in enumerate(symbol.dimensions[:-1]):
            if any(getattr(dimension, "value", dimension) is not None for dimension in dimensions):
                return ".".join(name.split(".")[:level + 1])
    return None


def _names_in(node) -> list[str]:
    """The flat names an expression uses, those in subscripts included."""
    names = []
    for reference in _references(node):
        names.append(reference.name)
        for subscript in (index for indices in reference.indices for index in indices):
            if isinstance(subscript, pymoca.ast.Node):
                names += _names_in(subscript)
    return names


def _cycle_text(cycle: list[str], symbols: dict) -> str:
    """``the binding of parameter k depends on itself: k -> k``, or ``the bindings of parameters
    a, b depend on each other in a cycle: a -> b -> a``."""
    kinds = {"constant" if "constant" in symbols[name].prefixes else "parameter" for name in cycle}
    kind = kinds.pop() if len(kinds) == 1 else "parameter and constant"
    arrow = " -> ".join(cycle + cycle[:1])
    if len(cycle) == 1:
        return f"the binding of {kind} {cycle[0]} depends on itself: {arrow}"
    return f"the bindings of {kind}s {', '.join(cycle)} depend on each other in a cycle: {arrow}"


def _function_names(scope) -> list[str]:
    """The names of the functions declared anywhere in ``scope`` (a pymoca tree or class)."""
    names = []
    for cls in scope.classes.values():
        if cls.type == "function":
            names.append(cls.name)
        names += _function_names(cls)
    return names


class _TypeMismatch(Exception):
    """A type error found in a flat equation; ``name`` is where to point in the source."""

    def __init__(self, name: str, message: str, in_equations: bool = True):
        super().__init__(message)
        self.name = name
        self.in_equations = in_equations  # where to look for the name: False for its declaration


_ARITHMETIC = {"+", "-", "*", "/", "^", ".+", ".-", ".*", "./", ".^"}
_LOGICAL = {"and", "or", "not"}
_RELATIONAL = {"<", ">", "<=", ">=", "==", "<>"}
_SIMPLE_TYPES = {"Real", "Integer", "Boolean"}


def _equations(equations):
    """Every equation, those inside for- and if-equations included."""
    for equation in equations:
        if isinstance(equation, pymoca.ast.Equation):
            yield equation
        yield from _equations(getattr(equation, "equations", None) or [])
        for block in getattr(equation, "blocks", None) or []:
            yield from _equations(block)


def _unresolved_references(equations):
    """Dotted names left in the flat equations: pymoca resolves every name it knows to one flat
    name, so a ``ComponentRef`` that still has a child names nothing."""
    for equation in equations:
        yield from (str(reference) for reference in _references(equation) if reference.child)


def _references(node):
    """The names (``ComponentRef``) in an equation or expression, a dotted name as one."""
    if isinstance(node, pymoca.ast.ComponentRef):
        yield node
        return
    for attribute in ("left", "right", "operands", "conditions", "expressions", "values"):
        value = getattr(node, attribute, None)
        for item in value if isinstance(value, list) else [value]:
            if isinstance(item, pymoca.ast.Node):
                yield from _references(item)


def _binding_types(name: str, symbol) -> None:
    """A literal binding or start value of another type (pymoca would truncate 2.5 to 2)."""
    declared = getattr(symbol.type, "name", None)
    for attribute in ("value", "start"):
        value = getattr(getattr(symbol, attribute, None), "value", None)
        given = {bool: "Boolean", int: "Integer", float: "Real"}.get(type(value))
        if given is None or declared not in _SIMPLE_TYPES or given == declared:
            continue
        if declared == "Real" and given == "Integer":
            continue  # an Integer literal is a Real value
        if declared == "Integer" and given == "Real" and float(value).is_integer():
            continue
        raise _TypeMismatch(name, f"{declared} {name} has {attribute} {value!r}, a {given}", in_equations=False)


def _equation_types(equation, symbols) -> None:
    left, right = _type_of(equation.left, symbols), _type_of(equation.right, symbols)
    if {left, right} in ({"Boolean", "Real"}, {"Boolean", "Integer"}):
        boolean_side = equation.left if left == "Boolean" else equation.right
        raise _TypeMismatch(_first_name(boolean_side) or _first_name(equation.left) or "",
                            f"equation between a {left} and a {right} expression")


def _first_name(node) -> str | None:
    if isinstance(node, pymoca.ast.ComponentRef):
        return node.name
    for operand in getattr(node, "operands", []) or []:
        found = _first_name(operand)
        if found:
            return found
    return None


def _type_of(node, symbols) -> str | None:
    """Real, Integer or Boolean when known from the literals and declarations, else None."""
    if isinstance(node, pymoca.ast.Primary):
        value = node.value
        return {bool: "Boolean", int: "Integer", float: "Real"}.get(type(value))
    if isinstance(node, pymoca.ast.ComponentRef):
        if node.name == "time":
            return "Real"
        symbol = symbols.get(node.name)
        type_name = getattr(getattr(symbol, "type", None), "name", None)
        return type_name if type_name in _SIMPLE_TYPES else None
    if isinstance(node, pymoca.ast.IfExpression):
        for condition in node.conditions:
            if _type_of(condition, symbols) in ("Real", "Integer"):
                raise _TypeMismatch(_first_name(condition) or "if", "the condition of an if-expression is a number")
        types = [_type_of(expression, symbols) for expression in node.expressions]
        return next((t for t in types if t), None)
    if isinstance(node, pymoca.ast.Expression):
        operator = str(node.operator)
        types = [_type_of(operand, symbols) for operand in node.operands]
        if operator in _ARITHMETIC:
            for operand, type_name in zip(node.operands, types):
                if type_name == "Boolean":
                    name = _first_name(operand) or str(getattr(operand, "value", operand))
                    raise _TypeMismatch(name, f"Boolean {name} in an arithmetic expression ({operator})")
            if "Real" in types:
                return "Real"
            return "Integer" if types and all(t == "Integer" for t in types) else None
        if operator in _LOGICAL:
            for operand, type_name in zip(node.operands, types):
                if type_name in ("Real", "Integer"):
                    name = _first_name(operand) or str(getattr(operand, "value", operand))
                    raise _TypeMismatch(name, f"{type_name} {name} where {operator} needs a Boolean")
            return "Boolean"
        if operator in _RELATIONAL:
            return "Boolean"
        if operator == "der":
            return "Real"
    return None

"""What each printed element of a hand derivation claims, inferred from the document's structure.

:func:`derivation_elements` turns a parsed document (:mod:`validation.derivation_document`) into
:class:`Element` objects, one per printed claim, each with its line and printed text, its
content rewritten in the truth's symbols (:mod:`validation.truth`), and what it claims:

* a scalar equation by its left-hand side: ``y_2`` / ``x_2`` a position of mass 2 (dotted: a
  velocity), ``KE``, ``PE``, ``L``, an input (``F``, ``T_1``, ``T_2``) Lagrange's equation of its
  coordinate (``d/dt(...) - (...)`` gives the momentum and the gradient printed in it); an
  equation with an input on either side is Lagrange's equation rearranged; ``a \\approx b`` a
  small-angle rule;
* a matrix equation by its shape: ``[K][qdd] = ...`` gives the mass matrix, ``[qdd] = ...`` the
  solved accelerations, ``s [X] = ...`` the state-space form; on the right a matrix times the
  coordinates (or the state) is a stiffness (or the state matrix), a vector times an input its
  column, ``[F; T_1; T_2]`` the input vector, another vector C (with velocities) or G; after the
  document's small-angle rules, M and G are the linearised ones;
* a MATLAB output by the command above it (``A = ...``, ``eig(A)``, ``rank(...)``);
* a sentence of prose by the map's words for a claim (``controllable``, ``fall``), its polarity
  by the document's own words (``not controllable``, ``stable``): see :class:`ProseClaim`.

What the structure cannot say — which letters are the coordinates, the axis names, the MATLAB
session's M and G, where the document turns to the gantry, which words name a prose claim — a
small TOML map beside the document says (:func:`load_map`; ``validation/derivations/hand-derivation.toml``). An element that fits
none of these is returned as :class:`NotAudited`, never dropped.

Parameters the element prints (``g``, ``m_1``) stay symbolic; the others take the document's
assumed values (its ``- $m_1 = ... = 1\\text{kg}$`` list), MATLAB elements the map's ``g``.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Mapping

import sympy as sp

from validation import truth
from validation.conventions import DEFAULT_MAP, map_path_for  # noqa: F401 (re-exported)
from validation.derivation_document import (Display, Document, MatlabOutput, MatrixProduct, MatrixSum,
                                            PartialDerivative, Prose, Relation, TimeDerivative)



class Quantity(str, Enum):
    """What a printed element claims to be; :mod:`validation.audit` maps each to the truth."""

    POSITION = "position"                          # index: truth key "xm2", "zm3", ...
    VELOCITY = "velocity"                          # index: truth key "vxm2", ...
    KINETIC_ENERGY = "kinetic_energy"
    POTENTIAL_ENERGY = "potential_energy"
    LAGRANGIAN = "lagrangian"
    MOMENTUM = "momentum"                          # dL/dqdot_i, index (i,)
    COORDINATE_GRADIENT = "coordinate_gradient"    # dL/dq_i, index (i,)
    LAGRANGE_EQUATION = "lagrange_equation"        # printed as PrintedEquation, index (i,)
    MASS_MATRIX = "mass_matrix"                    # M[i][j]
    VELOCITY_VECTOR = "velocity_vector"            # C[i]
    GRAVITY_VECTOR = "gravity_vector"              # G[i]
    INPUT_VECTOR = "input_vector"                  # T[i] = (F, T1, T2)[i]
    SMALL_ANGLE_RULE = "small_angle_rule"          # printed as (exact, approximation)
    LINEARISED_MASS_MATRIX = "linearised_mass_matrix"          # M(0)[i][j]
    LINEARISED_GRAVITY_VECTOR = "linearised_gravity_vector"    # first-order part of G[i]
    GRAVITY_STIFFNESS = "gravity_stiffness"                    # dG_i/dq_j at 0
    ACCELERATION_STIFFNESS = "acceleration_stiffness"          # (M(0)^-1 dG/dq)[i][j]
    FORCE_GAIN = "force_gain"                                  # (M(0)^-1)[i][k], index (i, k)
    STATE_MATRIX = "state_matrix"                              # A[i][j]
    FORCE_INPUT_MATRIX = "force_input_matrix"                  # B[i][k], index (i, k)
    EIGENVALUE = "eigenvalue"                                  # of A, printed complex
    CONTROLLABILITY_RANK = "controllability_rank"              # rank with the F column only
    CONTROLLABLE_CLAIM = "controllable_claim"                  # printed as a bool
    UNSTABLE_CLAIM = "unstable_claim"                          # printed as a bool


class DerivationMapError(ValueError):
    """The TOML map of a derivation is unusable; the message names the file and the key."""


@dataclass(frozen=True)
class PrintedEquation:
    """A printed scalar equation ``lhs = rhs`` (in the truth's symbols)."""

    lhs: sp.Expr
    rhs: sp.Expr

    @property
    def residual(self) -> sp.Expr:
        """``lhs - rhs``."""
        return self.lhs - self.rhs


@dataclass(frozen=True)
class Element:
    """One printed claim of the document.

    Attributes
    ----------
    line : int
        Line of the document where it is printed (the ``$$`` line, or the MATLAB output's first row).
    source_text : str
        The printed line(s), as in the document.
    name : str
        The element as the document names it: ``"y2"``, ``"KE"``, ``"M[1][2]"``, ``"eig[3]"``.
    quantity : Quantity
        What it claims to be.
    index : tuple or str
        Position in the truth quantity: ``(i, j)``, ``(i,)``, ``()`` or a truth key (``"xm2"``).
    printed : Any
        The printed content in the truth's symbols: an expression, a :class:`PrintedEquation`,
        ``(exact, approximation)`` for a small-angle rule, a complex number, a bool, or None when
        the document shows a command without its output. Quantities named before they are
        defined stay placeholders (:data:`PLACEHOLDERS`).
    configuration : str
        ``"inverted"`` or ``"gantry"``.
    parameters : mapping of str to sympy.Rational
        Parameters fixed for this element (truth names: ``m1``, ``l1``, ``g``), SI units.
    decimals : int or None
        Decimals a MATLAB number is printed with (None: exact).
    note : str
        How it was read, where that needs saying.
    command : MatlabCommand or None
        For a MATLAB output, the command that printed it.
    """

    line: int
    source_text: str
    name: str
    quantity: Quantity
    index: Any
    printed: Any
    configuration: str
    parameters: Mapping[str, sp.Rational] = field(default_factory=dict)
    decimals: int | None = None
    note: str = ""
    command: Any = None

    @property
    def key(self) -> tuple:
        """What is claimed, independent of where: (quantity, index, configuration)."""
        return (self.quantity, self.index, self.configuration)

    @property
    def parameter_note(self) -> str:
        """Human-readable statement of what is fixed and what is symbolic."""
        units = {"m1": "kg", "m2": "kg", "m3": "kg", "l1": "m", "l2": "m", "g": "m/s^2"}
        fixed = ", ".join(f"{name} = {float(value):g} {units[name]}" for name, value in self.parameters.items())
        symbolic = ", ".join(name for name in units if name not in self.parameters)
        return f"fixed: {fixed or 'none'}; symbolic: {symbolic or 'none'}"


@dataclass(frozen=True)
class NotAudited:
    """A printed element that could not be classified: listed, with the reason."""

    line: int
    source_text: str
    name: str
    reason: str


# Quantities the document names before they are defined, kept as placeholders in the printed
# content and resolved by the audit: from the truth, or from the document's own printed value.
POSITION_PLACEHOLDERS = {key: sp.Symbol(f"<{key}>", real=True) for key in truth.POSITION_NAMES}
VELOCITY_PLACEHOLDERS = {f"v{key}": sp.Symbol(f"<v{key}>", real=True) for key in truth.POSITION_NAMES}
LAGRANGIAN_PLACEHOLDER = sp.Symbol("<L>", real=True)
PLACEHOLDERS = {**{s: (Quantity.POSITION, k) for k, s in POSITION_PLACEHOLDERS.items()},
                **{s: (Quantity.VELOCITY, k) for k, s in VELOCITY_PLACEHOLDERS.items()},
                LAGRANGIAN_PLACEHOLDER: (Quantity.LAGRANGIAN, ())}


# ---------------------------------------------------------------------------------------------
# The map
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class DerivationMap:
    """The declarative map beside a document (see the module docstring and the suite's map)."""

    path: str
    notation: Mapping[str, Any]
    matlab: Mapping[str, Any]
    sections: tuple       # (phrase, configuration)
    claims: tuple         # ProseClaim


@dataclass(frozen=True)
class ProseClaim:
    """How the document words a claim made in prose (the map's ``[[claim]]``).

    ``asserts`` and ``denies`` hold word sequences (lower case): a sentence holding one of
    ``asserts`` claims the quantity, one of ``denies`` its opposite; a negation just before
    them turns either round (:func:`claims_of_sentence`).
    """

    quantity: Quantity
    asserts: tuple
    denies: tuple = ()


_NOTATION_KEYS = {"coordinates": list, "inputs": list, "horizontal": str, "vertical": str, "masses": list,
                  "lengths": list, "gravity": str, "sine": str, "cosine": str, "kinetic_energy": str,
                  "potential_energy": str, "lagrangian": str}
_MATLAB_VARIABLES = {"linearised_mass_matrix", "gravity_stiffness_per_g", "state_matrix", "force_input_matrix"}


def load_map(path: Path | str = DEFAULT_MAP) -> DerivationMap:
    """Read and check a derivation map.

    Raises
    ------
    DerivationMapError
        Not TOML, or a key missing or of the wrong type (the message names file and key).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as error:
        raise DerivationMapError(f"{path}: {error}") from error
    notation = data.get("notation", {})
    for key, kind in _NOTATION_KEYS.items():
        if not isinstance(notation.get(key), kind):
            raise DerivationMapError(f"{path}: notation.{key} must be a {kind.__name__}, got {notation.get(key)!r}")
    if len(notation["coordinates"]) != 3 or len(notation["inputs"]) != 3:
        raise DerivationMapError(f"{path}: notation.coordinates and notation.inputs must list 3 names each")
    configuration = notation.get("configuration", "inverted")
    if configuration not in truth.CONFIGURATIONS:
        raise DerivationMapError(f"{path}: notation.configuration must be one of {truth.CONFIGURATIONS}")
    matlab = data.get("matlab", {})
    for name, value in matlab.items():
        if name == "g":
            if not isinstance(value, (int, float)) or value <= 0:
                raise DerivationMapError(f"{path}: matlab.g must be a positive number (m/s^2), got {value!r}")
        elif value not in _MATLAB_VARIABLES:
            raise DerivationMapError(f"{path}: matlab.{name} must be one of {sorted(_MATLAB_VARIABLES)}, got {value!r}")
    sections, claims = [], []
    for k, section in enumerate(data.get("section", [])):
        if not isinstance(section.get("phrase"), str) or section.get("configuration") not in truth.CONFIGURATIONS:
            raise DerivationMapError(f"{path}: section[{k}] needs a phrase and a configuration in {truth.CONFIGURATIONS}")
        sections.append((section["phrase"], section["configuration"]))
    claim_quantities = {Quantity.CONTROLLABLE_CLAIM.value, Quantity.UNSTABLE_CLAIM.value}
    for k, claim in enumerate(data.get("claim", [])):
        if claim.get("quantity") not in claim_quantities:
            raise DerivationMapError(f"{path}: claim[{k}].quantity must be one of {sorted(claim_quantities)}")
        terms = {}
        for key in ("asserts", "denies"):
            words = claim.get(key, [])
            if not isinstance(words, list) or not all(isinstance(w, str) and _words(w) for w in words) \
                    or (key == "asserts" and not words):
                raise DerivationMapError(f"{path}: claim[{k}].{key} must be a list of words"
                                         + (" (at least one)" if key == "asserts" else "") + f", got {words!r}")
            terms[key] = tuple(_words(w) for w in words)
        claims.append(ProseClaim(Quantity(claim["quantity"]), terms["asserts"], terms["denies"]))
    return DerivationMap(str(path), {**notation, "configuration": configuration}, matlab, tuple(sections),
                         tuple(claims))


# ---------------------------------------------------------------------------------------------
# The document's symbols -> the truth's
# ---------------------------------------------------------------------------------------------

class UnknownSymbol(ValueError):
    """A printed symbol that the notation does not define."""


@dataclass(frozen=True)
class _Notation:
    """Translation of the document's symbol names into the truth's symbols."""

    table: Mapping[str, Any]
    parameter_names: Mapping[str, str]   # document name -> truth parameter name
    inputs: tuple                        # document names of the inputs, by coordinate
    names: Mapping[str, str]             # kinetic_energy, potential_energy, lagrangian

    @classmethod
    def from_map(cls, derivation_map: DerivationMap) -> "_Notation":
        n = derivation_map.notation
        model = truth.symbolic_model()
        table: dict[str, Any] = {}
        for k, name in enumerate(n["coordinates"]):
            table[name], table[name + "'"], table[name + "''"] = model.q[k], model.qdot[k], model.qddot[k]
        for k, name in enumerate(n["inputs"]):
            table[name] = model.inputs[k]
        parameter_names = {**dict(zip(n["masses"], ("m1", "m2", "m3"))), **dict(zip(n["lengths"], ("l1", "l2"))),
                           n["gravity"]: "g"}
        for name, truth_name in parameter_names.items():
            table[name] = model.parameters[truth_name]
        for k in (1, 2, 3):
            for axis, prefix in ((n["horizontal"], "x"), (n["vertical"], "z")):
                table[f"{axis}_{k}"] = POSITION_PLACEHOLDERS[f"{prefix}m{k}"]
                table[f"{axis}_{k}'"] = VELOCITY_PLACEHOLDERS[f"v{prefix}m{k}"]
        angles = model.q[1:]
        for digits in ("1", "2", "12", "21"):
            argument = sum(angles[int(d) - 1] for d in digits)
            table[f"{n['sine']}_{digits}"] = sp.sin(argument)
            table[f"{n['cosine']}_{digits}"] = sp.cos(argument)
        table[n["lagrangian"]] = LAGRANGIAN_PLACEHOLDER
        names = {key: n[key] for key in ("kinetic_energy", "potential_energy", "lagrangian")}
        return cls(table, parameter_names, tuple(n["inputs"]), names)

    def translate(self, expr: sp.Expr) -> sp.Expr:
        """The expression in the truth's symbols; raises :class:`UnknownSymbol` for others."""
        unknown = sorted(s.name for s in expr.free_symbols if s.name not in self.table)
        if unknown:
            raise UnknownSymbol(f"symbol(s) {', '.join(unknown)} not in the notation")
        return expr.xreplace({s: self.table[s.name] for s in expr.free_symbols})


def _display_name(symbol_name: str) -> str:
    """``theta_1'`` -> ``thetadot1``, ``y_2`` -> ``y2``, ``T_1`` -> ``T1``: today's element names."""
    dots = len(symbol_name) - len(symbol_name.rstrip("'"))
    base, _, subscript = symbol_name.rstrip("'").partition("_")
    return base + ("", "dot", "ddot")[dots] + subscript


# ---------------------------------------------------------------------------------------------
# Elements
# ---------------------------------------------------------------------------------------------

@dataclass
class _Context:
    document: Document
    derivation_map: DerivationMap
    notation: _Notation
    assumed: Mapping[str, sp.Rational]
    elements: list = field(default_factory=list)
    approximations_declared: bool = False

    def configuration_at(self, line: int) -> str:
        configuration = self.derivation_map.notation["configuration"]
        for phrase, section_configuration in self.derivation_map.sections:
            starts = [p.line for p in self.document.prose if phrase.casefold() in p.text.casefold()]
            if starts and min(starts) <= line:
                configuration = section_configuration
        return configuration

    def fixed_parameters(self, printed_symbols: set) -> dict:
        model = truth.symbolic_model()
        printed = {name for name, symbol in model.parameters.items() if symbol in printed_symbols}
        return {name: value for name, value in self.assumed.items() if name not in printed}

    def add(self, display, name: str, quantity: Quantity, index, printed, note: str = "",
            parameters: Mapping | None = None, decimals: int | None = None, row: tuple | None = None) -> None:
        """Add an element printed in ``display`` (on its ``row`` (line, text) when given)."""
        symbols = printed_symbols(printed)
        line, source_text = row if row is not None else (display.line, display.source_text)
        self.elements.append(Element(
            line=line, source_text=source_text, name=name, quantity=quantity, index=index,
            printed=printed, configuration=self.configuration_at(display.line),
            parameters=self.fixed_parameters(symbols) if parameters is None else dict(parameters),
            decimals=decimals, note=note, command=getattr(display, "command", None)))

    def not_audited(self, display, name: str, reason: str) -> None:
        self.elements.append(NotAudited(display.line, display.source_text, name, reason))


def printed_symbols(printed: Any) -> set:
    """The free symbols of printed content (an expression, an equation, a tuple of them)."""
    if isinstance(printed, PrintedEquation):
        return printed.lhs.free_symbols | printed.rhs.free_symbols
    if isinstance(printed, tuple):
        return set().union(*(printed_symbols(p) for p in printed))
    if isinstance(printed, sp.Basic):
        return printed.free_symbols
    return set()


def _assumed_parameters(document: Document, notation: _Notation) -> dict:
    """``- $m_1 = m_2 = m_3 = 1\\text{kg}$``: every named parameter takes the last side's number."""
    assumed = {}
    for display in document.assumptions:
        for relation in display.relations:
            value = sp.sympify(relation.sides[-1]).as_coeff_Mul()[0]
            for side in relation.sides[:-1]:
                if isinstance(side, sp.Symbol) and side.name in notation.parameter_names:
                    assumed[notation.parameter_names[side.name]] = sp.Rational(value)
    return assumed


def _scalar_relation(context: _Context, display: Display, relation: Relation, position: str) -> None:
    """One printed scalar relation; ``position`` names it within its display ("equation 2")."""
    notation = context.notation
    lhs, rhs = relation.sides[0], relation.sides[-1]
    if relation.relations == ("approx",):
        context.approximations_declared = True
        context.add(display, "*".join(_display_name(str(f)) for f in sp.Mul.make_args(lhs)),
                    Quantity.SMALL_ANGLE_RULE, (), (notation.translate(lhs), notation.translate(rhs)))
        return
    if len(relation.sides) != 2:
        context.not_audited(display, position, "a chain of more than one '='")
        return
    if isinstance(lhs, sp.Symbol):
        name = lhs.name
        translated_lhs = notation.table.get(name)
        if translated_lhs in POSITION_PLACEHOLDERS.values():
            key = next(k for k, s in POSITION_PLACEHOLDERS.items() if s == translated_lhs)
            context.add(display, _display_name(name), Quantity.POSITION, key, notation.translate(rhs))
            return
        if translated_lhs in VELOCITY_PLACEHOLDERS.values():
            key = next(k for k, s in VELOCITY_PLACEHOLDERS.items() if s == translated_lhs)
            context.add(display, _display_name(name), Quantity.VELOCITY, key, notation.translate(rhs))
            return
        energy = {notation.names["kinetic_energy"]: Quantity.KINETIC_ENERGY,
                  notation.names["potential_energy"]: Quantity.POTENTIAL_ENERGY,
                  notation.names["lagrangian"]: Quantity.LAGRANGIAN}.get(name)
        if energy is not None:
            context.add(display, name, energy, (), notation.translate(rhs))
            return
        if name in notation.inputs:
            _lagrange_line(context, display, notation.inputs.index(name), lhs, rhs)
            return
    residual = notation.translate(lhs - rhs)
    model = truth.symbolic_model()
    present = [k for k, u in enumerate(model.inputs) if u in residual.free_symbols]
    if len(present) == 1:
        k = present[0]
        context.add(display, f"{_display_name(notation.inputs[k])}_rearranged", Quantity.LAGRANGE_EQUATION, (k,),
                    PrintedEquation(notation.translate(lhs), notation.translate(rhs)))
        return
    context.not_audited(display, position,
                        "its left-hand side names no quantity of the notation and no single input appears in it")


def _lagrange_line(context: _Context, display: Display, k: int, lhs: sp.Symbol, rhs: sp.Expr) -> None:
    """``Q = ...``: Lagrange's equation of coordinate k, or its momentum and gradient when printed
    as ``d/dt(momentum) - (gradient)``."""
    notation = context.notation
    name = _display_name(lhs.name)
    translated = notation.translate(rhs)
    if translated.has(PartialDerivative):
        context.add(display, f"{name} (Lagrange's equation)", Quantity.LAGRANGE_EQUATION, (k,),
                    PrintedEquation(notation.translate(lhs), translated),
                    note="Lagrange's equation stated for the Lagrangian L")
        return
    if translated.has(TimeDerivative):
        derivative_terms = [t for t in sp.Add.make_args(translated) if t.has(TimeDerivative)]
        if len(derivative_terms) != 1 or not isinstance(derivative_terms[0], TimeDerivative):
            context.not_audited(display, name, "d/dt must stand once, as the first term, with coefficient 1")
            return
        momentum = derivative_terms[0].args[0]
        gradient = -(translated - derivative_terms[0])
        coordinate = context.derivation_map.notation["coordinates"][k]
        context.add(display, f"{name}: dL/d{_display_name(coordinate + chr(39))}", Quantity.MOMENTUM, (k,), momentum)
        context.add(display, f"{name}: dL/d{_display_name(coordinate)}", Quantity.COORDINATE_GRADIENT, (k,), gradient)
        return
    context.add(display, name, Quantity.LAGRANGE_EQUATION, (k,), PrintedEquation(notation.translate(lhs), translated))


# ---------------------------------------------------------------------------------------------
# Matrix equations
# ---------------------------------------------------------------------------------------------

def _vector_kind(matrix: sp.MatrixBase, notation: _Notation) -> str | None:
    """``coordinates``, ``velocities``, ``accelerations``, ``state`` or ``inputs`` when the
    column is exactly that vector of the notation, else None."""
    if matrix.shape[1] != 1:
        return None
    try:
        entries = tuple(notation.translate(e) for e in matrix)
    except UnknownSymbol:
        return None
    model = truth.symbolic_model()
    kinds = {model.q: "coordinates", model.qdot: "velocities", model.qddot: "accelerations",
             model.q + model.qdot: "state", model.inputs: "inputs"}
    return kinds.get(entries)


def _matrix_form(lhs, notation: _Notation) -> tuple[str, Any] | None:
    """The left-hand side's form: ("mass", K), ("solved", None) or ("state_space", None)."""
    terms = lhs.terms if isinstance(lhs, MatrixSum) else (lhs,)
    if len(terms) != 1 or not isinstance(terms[0], MatrixProduct):
        return None
    matrices = terms[0].matrices
    if not matrices:
        return None
    kind = _vector_kind(matrices[-1], notation)
    if kind == "accelerations" and len(matrices) == 2 and matrices[0].shape == (3, 3):
        return "mass", terms[0].scalar * matrices[0]
    if kind == "accelerations" and len(matrices) == 1 and terms[0].scalar == 1:
        return "solved", None
    if kind == "state" and len(matrices) == 1:
        return "state_space", None
    return None


def _entries(context: _Context, display, name: str, quantity: Quantity, matrix: sp.MatrixBase,
             column: int | None = None) -> None:
    """One element per entry (a vector's entries by row; ``column`` fixes an input's column)."""
    for i in range(matrix.rows):
        for j in range(matrix.cols):
            if column is not None:
                index, label = (i, column), f"{name}[{i}]"
            elif matrix.cols == 1:
                index, label = (i,), f"{name}[{i}]"
            else:
                index, label = (i, j), f"{name}[{i}][{j}]"
            context.add(display, label, quantity, index, context.notation.translate(matrix[i, j]))


def _matrix_relation(context: _Context, display: Display, relation: Relation) -> None:
    """A printed matrix equation: its form from the left-hand side, its terms from their shapes
    (see the module docstring)."""
    notation = context.notation
    if len(relation.sides) != 2 or relation.relations != ("=",):
        context.not_audited(display, "matrix equation", "a matrix relation must be one '=' between two sides")
        return
    lhs, rhs = relation.sides
    form = _matrix_form(lhs, notation)
    if form is None:
        context.not_audited(display, "matrix equation",
                            "its left-hand side is not [M][qdd], [qdd] or s [state] of the notation")
        return
    kind, mass = form
    linearised = context.approximations_declared
    if kind == "mass":
        _entries(context, display, "M", Quantity.LINEARISED_MASS_MATRIX if linearised else Quantity.MASS_MATRIX,
                 mass)
    terms = rhs.terms if isinstance(rhs, MatrixSum) else (rhs if isinstance(rhs, MatrixProduct)
                                                          else MatrixProduct((rhs,)),)
    model = truth.symbolic_model()
    for number, term in enumerate(terms, start=1):
        matrices, scalar = term.matrices, term.scalar
        label = f"term {number} of the right-hand side"
        vector_kinds = [_vector_kind(m, notation) for m in matrices]
        try:
            translated_scalar = notation.translate(scalar)
        except UnknownSymbol as error:
            context.not_audited(display, label, str(error))
            continue
        inputs_in_scalar = [k for k, u in enumerate(model.inputs) if u in translated_scalar.free_symbols]
        if len(matrices) == 2 and vector_kinds[1] in ("coordinates", "state"):
            stiffness = scalar * matrices[0]
            quantity, name = {("mass", "coordinates"): (Quantity.GRAVITY_STIFFNESS, "G"),
                              ("solved", "coordinates"): (Quantity.ACCELERATION_STIFFNESS, "invM_G"),
                              ("state_space", "state"): (Quantity.STATE_MATRIX, "A")}.get(
                                  (kind, vector_kinds[1]), (None, None))
            if quantity is None:
                context.not_audited(display, label, f"a matrix times the {vector_kinds[1]} in a {kind} equation")
                continue
            _entries(context, display, name, quantity, stiffness)
        elif len(matrices) == 1 and vector_kinds[0] == "inputs" and scalar == 1:
            _entries(context, display, "T", Quantity.INPUT_VECTOR, matrices[0])
        elif len(matrices) == 1 and len(inputs_in_scalar) == 1 and kind in ("solved", "state_space"):
            k = inputs_in_scalar[0]
            gain = matrices[0] * sp.simplify(scalar / sp.Symbol(notation.inputs[k], real=True))
            quantity, name = ((Quantity.FORCE_GAIN, "invM_" + _display_name(notation.inputs[k])) if kind == "solved"
                              else (Quantity.FORCE_INPUT_MATRIX, "B"))
            _entries(context, display, name, quantity, gain, column=k)
        elif len(matrices) == 1 and matrices[0].cols == 1 and kind == "mass":
            vector = scalar * matrices[0]
            has_velocities = any(v in notation.translate(e).free_symbols for e in vector for v in model.qdot)
            if has_velocities:
                _entries(context, display, "C", Quantity.VELOCITY_VECTOR, vector)
            else:
                _entries(context, display, "G", Quantity.LINEARISED_GRAVITY_VECTOR if linearised
                         else Quantity.GRAVITY_VECTOR, vector)
        else:
            context.not_audited(display, label, f"a term of this shape is not a quantity of a {kind} equation")


# ---------------------------------------------------------------------------------------------
# MATLAB outputs and prose claims
# ---------------------------------------------------------------------------------------------

def _decimals(source_text: str) -> int:
    """Decimals of the printed numbers (``29.4000`` -> 4; integers -> 0)."""
    return max((len(token.split(".")[1].rstrip("i")) for token in source_text.replace("+", " ").split()
                if "." in token), default=0)


def _matlab_output(context: _Context, output: MatlabOutput) -> None:
    command = output.command
    matlab = context.derivation_map.matlab
    parameters = {**context.assumed, "g": sp.Rational(str(matlab.get("g", 9.8)))}
    if command.function == "rank":
        value = None if output.values is None else int(output.values[0][0].real)
        context.add(output, "rank", Quantity.CONTROLLABILITY_RANK, (), value, parameters=parameters,
                    note="" if value is not None else f"'{command.text}' is shown without its output")
        return
    if output.values is None:
        context.not_audited(output, command.text, "the command's output is not shown")
        return
    decimals = _decimals(output.source_text)
    if command.function == "eig":
        for k, (row, printed_row) in enumerate(zip(output.values, output.rows)):
            context.add(output, f"eig[{k}]", Quantity.EIGENVALUE, (k,), row[0], parameters=parameters,
                        decimals=decimals, row=printed_row)
        return
    quantity = Quantity(matlab[command.target]) if matlab.get(command.target) in (
        Quantity.STATE_MATRIX.value, Quantity.FORCE_INPUT_MATRIX.value) else None
    if quantity is None:
        context.not_audited(output, command.text, "the map does not say what this MATLAB variable is")
        return
    for i, (row, printed_row) in enumerate(zip(output.values, output.rows)):
        for j, value in enumerate(row):
            name = f"{command.target}[{i}][{j}]" if quantity is Quantity.STATE_MATRIX else f"{command.target}[{i}]"
            context.add(output, name, quantity, (i, j), value.real, parameters=parameters, decimals=decimals,
                        row=printed_row)


#: Words that turn round a claim's words standing shortly after them in the same clause ("is not
#: controllable", "cannot be controlled", "will never fall"); any word ending in n't counts too.
NEGATIONS = frozenset({"not", "no", "never", "cannot", "neither", "nor", "hardly"})
#: How many words before a claim's words a negation reaches: a NegEx-style scope, so that "is not
#: fully controllable" is negated and "it is not surprising that the system is controllable" is not.
NEGATION_REACH = 3
_CLAUSE_BREAKS = frozenset({",", ";", ":", "but", "although", "though", "whereas", "while"})
_SENTENCE_ENDS = frozenset({".", "!", "?"})
#: How a claim reads, by quantity: (claimed, its opposite).
CLAIM_READINGS = {Quantity.CONTROLLABLE_CLAIM: ("controllable", "not controllable"),
                  Quantity.UNSTABLE_CLAIM: ("unstable", "stable")}


def _words(text: str) -> tuple:
    """Lower-case words (``won't`` and ``1.5`` one word each) and punctuation marks of prose."""
    return tuple(re.findall(r"[a-z0-9]+(?:['.][a-z0-9]+)*|[^\sa-z0-9]", text.casefold().replace("\u2019", "'")))


def _is_negation(word: str) -> bool:
    return word in NEGATIONS or word.endswith("n't")


def _clause_polarities(claim: ProseClaim, clause: list) -> list:
    """(index in clause, polarity) of every occurrence of the claim's words in one clause."""
    words = [word for word, _ in clause]
    found = []
    for terms, polarity in ((claim.asserts, True), (claim.denies, False)):
        for term in terms:
            for start in range(len(words) - len(term) + 1):
                if tuple(words[start:start + len(term)]) == term:
                    negations = sum(map(_is_negation, words[max(0, start - NEGATION_REACH):start]))
                    found.append((start, polarity if negations % 2 == 0 else not polarity))
    return found


def _sentences(paragraph: list) -> list:
    """The paragraph's words as sentences, each a list of clauses of (word, line); questions and
    lead-ins (a sentence ending with ``?`` or ``:``) are left out: they claim nothing."""
    sentences, sentence = [], []
    for word, line in [(word, prose.line) for prose in paragraph for word in _words(prose.text)]:
        sentence.append((word, line))
        if word in _SENTENCE_ENDS:
            sentences.append(sentence)
            sentence = []
    sentences.append(sentence)
    kept = []
    for sentence in sentences:
        if not sentence or sentence[-1][0] in ("?", ":"):
            continue
        clauses = [[]]
        for word, line in sentence:
            if word in _CLAUSE_BREAKS or word in _SENTENCE_ENDS:
                clauses.append([])
            else:
                clauses[-1].append((word, line))
        kept.append(clauses)
    return kept


def _prose_claims(context: _Context, paragraph: list) -> None:
    """The claims a paragraph (consecutive prose lines) makes, each at the line of its words and
    with the polarity the document gives it (see the map's ``[[claim]]``)."""
    by_line = {prose.line: prose for prose in paragraph}
    parameters = {**context.assumed, "g": sp.Rational(str(context.derivation_map.matlab.get("g", 9.8)))}
    readings: dict[tuple, set] = {}
    for clauses in _sentences(paragraph):
        for claim in context.derivation_map.claims:
            for clause in clauses:
                for position, polarity in _clause_polarities(claim, clause):
                    readings.setdefault((clause[position][1], claim.quantity), set()).add(polarity)
    for (line, quantity), polarities in sorted(readings.items(), key=lambda item: item[0][0]):
        prose, name = by_line[line], quantity.value.removesuffix("_claim")
        if len(polarities) > 1:
            context.not_audited(prose, name, f"the line says both {' and '.join(CLAIM_READINGS[quantity])}")
            continue
        (polarity,) = polarities
        context.add(prose, name, quantity, (), polarity, parameters=parameters,
                    note=f"read as '{CLAIM_READINGS[quantity][0 if polarity else 1]}'")


def derivation_elements(document: Document, derivation_map: DerivationMap) -> list:
    """Every printed claim of the document, in document order.

    Parameters
    ----------
    document : Document
        A parsed derivation (:func:`validation.derivation_document.read_document`).
    derivation_map : DerivationMap
        Its map (:func:`load_map`).

    Returns
    -------
    list of Element and NotAudited
        One per printed claim (a matrix equation gives one per entry), in the order printed.
    """
    notation = _Notation.from_map(derivation_map)
    context = _Context(document, derivation_map, notation, _assumed_parameters(document, notation))
    paragraph: list = []  # consecutive prose lines: a sentence may run over several
    for item in document.items():
        if paragraph and (not isinstance(item, Prose) or item.line != paragraph[-1].line + 1):
            _prose_claims(context, paragraph)
            paragraph = []
        if isinstance(item, MatlabOutput):
            _matlab_output(context, item)
        elif isinstance(item, Display):
            for position, relation in enumerate(item.relations, start=1):
                label = "equation" if len(item.relations) == 1 else f"equation {position}"
                try:
                    if any(isinstance(side, (MatrixSum, MatrixProduct)) for side in relation.sides):
                        _matrix_relation(context, item, relation)
                    else:
                        _scalar_relation(context, item, relation, label)
                except UnknownSymbol as error:
                    context.not_audited(item, label, str(error))
        else:
            paragraph.append(item)
    _prose_claims(context, paragraph)
    return context.elements

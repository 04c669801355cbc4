"""A hand derivation in Markdown, read as the document it is: display equations and MATLAB sessions.

The document (``validation/derivations/hand-derivation.md`` is the suite's) is read line by line
into its structure: headings (``#`` lines and lines that are wholly bold), prose, display
equations (``$$ ... $$``, possibly over several lines), the inline equations of list items (the
assumptions, ``- $m_1 = m_2 = 1\\text{kg}$``) and fenced code blocks holding MATLAB sessions
(``>>`` commands and the output printed under them).

Every display equation is parsed by a real LaTeX grammar (:file:`derivation_latex.lark`, lark's
Earley parser) into sympy: relations between sums of products, ``\\frac``, ``\\frac{d}{dt}``,
``\\frac{\\partial L}{\\partial q}``, ``\\dot{}``/``\\ddot{}``, ``bmatrix``, and the layout
environments ``array`` (one equation per cell) and ``aligned`` (one equation over several lines).
A display that does not parse raises :class:`DerivationSyntaxError` naming the file, line and
column. MATLAB commands are parsed by :file:`derivation_matlab.lark`; their output blocks become
numeric matrices.

Symbols keep the document's names: ``x``, ``theta_1``, ``c_12``; one dot appends ``'`` and two
dots ``''`` (``\\dot{\\theta}_1`` is ``theta_1'``, ``\\ddot{x}`` is ``x''``); ``\\mathbf`` is only
emphasis. What the symbols mean is not decided here (see :mod:`validation.derivation_claims`).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import lark
import sympy as sp

from validation.conventions import DEFAULT_DOCUMENT

_GRAMMAR_FOLDER = Path(__file__).resolve().parent

#: ``\\frac{d}{dt}(expr)``: the total time derivative of ``expr``, evaluated later (chain rule).
TimeDerivative = sp.Function("TimeDerivative")
#: ``\\frac{\\partial L}{\\partial q}``: the partial derivative of the named quantity ``L``.
PartialDerivative = sp.Function("PartialDerivative")


class DerivationSyntaxError(ValueError):
    """A display equation or MATLAB block of the document cannot be read; names file and line."""

    def __init__(self, path: Path | str, line: int, message: str, source_text: str = ""):
        self.path, self.line, self.source_text = str(path), line, source_text
        super().__init__(f"{path}:{line}: {message}" + (f"\n    {source_text.strip()}" if source_text else ""))


# ---------------------------------------------------------------------------------------------
# Matrix expressions: products and sums kept unevaluated, so that the terms stay recognisable
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MatrixProduct:
    """A printed product with at least one matrix factor, factors in printed order."""

    factors: tuple

    @property
    def scalar(self) -> sp.Expr:
        """Product of the scalar factors."""
        return sp.Mul(*(f for f in self.factors if not isinstance(f, sp.MatrixBase)))

    @property
    def matrices(self) -> tuple:
        """The matrix factors, in printed order."""
        return tuple(f for f in self.factors if isinstance(f, sp.MatrixBase))


@dataclass(frozen=True)
class MatrixSum:
    """A printed sum of terms of which at least one is a :class:`MatrixProduct`."""

    terms: tuple


def _negate(term):
    if isinstance(term, MatrixProduct):
        return MatrixProduct((sp.Integer(-1),) + term.factors)
    return -term


def _add(terms: list):
    if any(isinstance(t, (MatrixProduct, MatrixSum)) for t in terms):
        flat = []
        for term in terms:
            flat.extend(term.terms if isinstance(term, MatrixSum) else (term,))
        return MatrixSum(tuple(t if isinstance(t, MatrixProduct) else MatrixProduct((t,)) for t in flat))
    return sp.Add(*terms)


def _multiply(factors: list):
    if any(isinstance(f, (sp.MatrixBase, MatrixProduct)) for f in factors):
        flat = []
        for factor in factors:
            flat.extend(factor.factors if isinstance(factor, MatrixProduct) else (factor,))
        return MatrixProduct(tuple(flat))
    if any(isinstance(f, MatrixSum) for f in factors):
        raise ValueError("a bracketed sum of matrices times another factor is not supported")
    return sp.Mul(*factors)


# ---------------------------------------------------------------------------------------------
# The LaTeX tree -> sympy
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Relation:
    """One printed relation ``side_0 REL side_1 (REL side_2 ...)``; REL is ``=`` or ``approx``."""

    sides: tuple
    relations: tuple


class _ToSympy(lark.Transformer):
    """Bottom-up translation of the LaTeX parse tree into sympy and the matrix structures."""

    def start(self, statements):
        return [relation for statement in statements
                for relation in (statement if isinstance(statement, list) else [statement])]

    def array(self, children):
        return [cell for row in children if isinstance(row, list) for cell in row]

    def array_row(self, cells):
        return list(cells)

    def cell(self, children):
        return self.relation(children)

    def aligned(self, children):
        return children[0]

    def relation(self, children):
        sides = tuple(c for c in children if not isinstance(c, lark.Token))
        relations = tuple("approx" if str(c) == "\\approx" else "=" for c in children
                          if isinstance(c, lark.Token) and c.type == "RELATION")
        return Relation(sides, relations)

    def side(self, children):
        return self.sum(children)

    def sum(self, children):
        terms, sign = [], 1
        for child in children:
            if isinstance(child, lark.Token):
                sign = -1 if str(child) == "-" else 1
                continue
            terms.append(child if sign == 1 else _negate(child))
        return _add(terms)

    def signed_term(self, children):
        if len(children) == 2:
            return _negate(children[1]) if str(children[0]) == "-" else children[1]
        return children[0]

    def term(self, factors):
        merged = []
        for factor in factors:
            # A name followed by a bracketed argument list with commas is a function: C(theta, thetadot).
            if isinstance(factor, tuple) and merged and isinstance(merged[-1], sp.Symbol):
                merged[-1] = sp.Function(merged[-1].name)(*factor)
            elif isinstance(factor, tuple):
                raise ValueError("a bracketed list (a, b) must follow a function name")
            else:
                merged.append(factor)
        return _multiply(merged)

    def power(self, children):
        if len(children) == 1:
            return children[0]
        base, exponent = children
        if isinstance(base, (sp.MatrixBase, MatrixProduct, MatrixSum)):
            raise ValueError("powers of matrices are not supported")
        return base ** exponent

    def digit_exponent(self, children):
        return sp.Integer(str(children[0]))

    def time_derivative(self, children):
        return TimeDerivative(children[0])

    def partial_derivative(self, children):
        return PartialDerivative(*children)

    def group(self, children):
        return children[0] if len(children) == 1 else tuple(children)

    def fraction(self, children):
        numerator, denominator = children
        return numerator / denominator

    def function(self, children):
        name, argument = children
        return {"\\sin": sp.sin, "\\cos": sp.cos}[str(name)](argument)

    def matrix(self, rows):
        widths = {len(row) for row in rows}
        if len(widths) != 1:
            raise ValueError(f"bmatrix rows of different lengths {sorted(widths)}")
        return sp.ImmutableMatrix(rows)

    def matrix_row(self, entries):
        if any(not isinstance(e, sp.Expr) for e in entries):
            raise ValueError("a matrix entry must be a scalar expression")
        return list(entries)

    def number(self, children):
        return sp.Rational(str(children[0]))

    def symbol(self, children):
        name = children[0]
        if len(children) == 2:
            dots = len(name) - len(name.rstrip("'"))
            name = f"{name.rstrip(chr(39))}_{children[1]}" + "'" * dots
        return sp.Symbol(name, real=True)

    def subscript(self, children):
        return str(children[0])

    def letter(self, children):
        return str(children[0])

    def name(self, children):
        return str(children[0])

    def greek(self, children):
        return str(children[0]).lstrip("\\")

    def bold(self, children):
        return children[0]

    def dot(self, children):
        return self._dotted(children, "'")

    def ddot(self, children):
        return self._dotted(children, "''")

    @staticmethod
    def _dotted(children, marks):
        return (children[0] if len(children) == 1 else f"{children[0]}_{children[1]}") + marks

    def text(self, children):
        return "".join(str(c) for c in children)


@lru_cache(maxsize=1)
def _latex_parser() -> lark.Lark:
    return lark.Lark((_GRAMMAR_FOLDER / "derivation_latex.lark").read_text(), parser="earley",
                     lexer="dynamic", ambiguity="resolve", propagate_positions=False)


@lru_cache(maxsize=4096)
def parse_display(latex: str) -> tuple:
    """Parse the LaTeX of one display equation (cached by its text).

    Parameters
    ----------
    latex : str
        The text between ``$$`` and ``$$``.

    Returns
    -------
    tuple of Relation
        One relation per printed equation (an ``array`` gives one per cell, ``\\quad`` separates).

    Raises
    ------
    lark.exceptions.LarkError
        If the text is not in the grammar (:func:`read_document` adds file and line).
    ValueError
        If it parses but has no meaning (a matrix row of the wrong length, a power of a matrix).
    """
    try:
        return tuple(_ToSympy().transform(_latex_parser().parse(latex)))
    except lark.exceptions.VisitError as error:  # a transformer check failed: report its reason
        raise ValueError(str(error.orig_exc)) from error.orig_exc


# ---------------------------------------------------------------------------------------------
# MATLAB commands and their output
# ---------------------------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _matlab_parser() -> lark.Lark:
    return lark.Lark((_GRAMMAR_FOLDER / "derivation_matlab.lark").read_text(), parser="earley",
                     start=["start", "output_row"])


@lru_cache(maxsize=4096)
def _parse_matlab(text: str, start: str) -> lark.Tree:
    return _matlab_parser().parse(text, start=start)


@dataclass(frozen=True)
class MatlabCommand:
    """One ``>>`` command.

    Attributes
    ----------
    line : int
        Line of the command in the document.
    text : str
        The command as printed, without the prompt.
    target : str or None
        The variable it assigns (``A`` for ``A = [Z, I; ...]``), None for an expression.
    function : str or None
        The function the command applies at its top (``eig``, ``rank``), None otherwise.
    argument : str or None
        The name of the variable the function is applied to (``A`` in ``eig(A)``), if a name.
    expression : lark.Tree
        The parse tree of the right-hand side.
    suppressed : bool
        True when the command ends with ``;`` (MATLAB prints nothing).
    """

    line: int
    text: str
    target: str | None
    function: str | None
    argument: str | None
    expression: lark.Tree
    suppressed: bool


@dataclass(frozen=True)
class MatlabOutput:
    """What MATLAB printed under one command (None values when the document shows none).

    ``rows`` holds each printed row as (line, text); ``values`` the rows as complex numbers.
    """

    command: MatlabCommand
    line: int
    values: tuple | None
    source_text: str
    heading: str
    rows: tuple = ()


def parse_matlab_command(line: int, text: str) -> MatlabCommand:
    """Parse one command (without its ``>>`` prompt); see :class:`MatlabCommand`."""
    tree = _parse_matlab(text.strip(), "start")
    statement = tree.children[0]
    target = str(statement.children[0]) if statement.data == "assignment" else None
    expression = statement.children[1] if target is not None else statement
    function = argument = None
    if expression.data == "call":
        function = str(expression.children[0])
        arguments = expression.children[1:]
        if len(arguments) == 1 and arguments[0].data == "name":
            argument = str(arguments[0].children[0])
    suppressed = any(isinstance(c, lark.Token) and c.type == "SEMICOLON" for c in tree.children)
    return MatlabCommand(line, text.strip(), target, function, argument, expression, suppressed)


def _matlab_number(text: str) -> complex:
    """``-0.0000``, ``6``, ``0.0000 + 6.8099i`` -> complex."""
    return complex(text.replace(" ", "").replace("i", "j"))


def _output_values(rows: list[tuple[int, str]], path) -> tuple:
    """Rows of a printed MATLAB value -> tuple of rows of complex numbers (``ans = 6`` too)."""
    parsed = []
    for line, text in rows:
        text = text.split("=", 1)[1] if "=" in text else text
        try:
            tree = _parse_matlab(text.strip(), "output_row")
        except lark.exceptions.LarkError as error:
            raise DerivationSyntaxError(path, line, f"MATLAB output is not a row of numbers ({error.__class__.__name__})",
                                        text) from error
        parsed.append(tuple(_matlab_number(str(token)) for token in tree.children))
    widths = {len(row) for row in parsed}
    if len(widths) != 1:
        raise DerivationSyntaxError(path, rows[0][0], f"MATLAB output rows of different lengths {sorted(widths)}")
    return tuple(parsed)


# ---------------------------------------------------------------------------------------------
# The document
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Display:
    """One display equation (``$$ ... $$``) and the relations parsed from it."""

    line: int
    source_text: str
    heading: str
    relations: tuple


@dataclass(frozen=True)
class Prose:
    """One line of prose (not a heading), stripped."""

    line: int
    text: str
    heading: str

    @property
    def source_text(self) -> str:
        """The line as printed (stripped)."""
        return self.text


@dataclass(frozen=True)
class Document:
    """A parsed hand derivation.

    Attributes
    ----------
    path : str
        Where it was read from.
    sha256 : str
        Hash of its text (ties every finding to the exact document audited).
    lines : tuple of str
        Its lines (line ``n`` is ``lines[n - 1]``).
    displays : tuple of Display
        Display equations, in document order.
    assumptions : tuple of Display
        Inline equations of list items (``- $m_1 = 1\\text{kg}$``).
    matlab : tuple of MatlabOutput
        Every MATLAB command that prints (not ended by ``;``), with its output or None.
    commands : tuple of MatlabCommand
        Every MATLAB command, printing or not, in document order (one session).
    prose : tuple of Prose
        The prose lines.
    """

    path: str
    sha256: str
    lines: tuple
    displays: tuple
    assumptions: tuple
    matlab: tuple
    commands: tuple
    prose: tuple

    def items(self) -> list:
        """Displays, MATLAB outputs and prose in document order (by line)."""
        return sorted((*self.displays, *self.matlab, *self.prose), key=lambda item: item.line)


def _heading_of(text: str) -> str | None:
    stripped = text.strip()
    if stripped.startswith("#"):
        return stripped.lstrip("#").strip()
    if stripped.startswith("**") and stripped.endswith("**") and len(stripped) > 4:
        return stripped.strip("*").strip().rstrip(":")
    return None


def _parse_display(path, line: int, latex: str, source_text: str, heading: str) -> Display:
    try:
        relations = parse_display(latex)
    except lark.exceptions.UnexpectedInput as error:
        column = getattr(error, "column", "?")
        position = getattr(error, "pos_in_stream", None)
        near = f" near '{latex[position:position + 20]}'" if isinstance(position, int) else ""
        expected = sorted(getattr(error, "expected", None) or getattr(error, "allowed", None) or [])
        raise DerivationSyntaxError(
            path, line, f"cannot parse the equation at column {column} of its LaTeX{near}"
            + (f" (expected one of {', '.join(expected[:8])})" if expected else ""), source_text) from error
    except (lark.exceptions.LarkError, ValueError) as error:
        raise DerivationSyntaxError(path, line, f"cannot read the equation: {error}", source_text) from error
    return Display(line, source_text, heading, relations)


def _fenced_block(path, lines: list[str], start: int) -> tuple[list[tuple[int, str]], int]:
    """The numbered lines of the fenced block opening at index ``start``, and the index after it."""
    body, index = [], start + 1
    while index < len(lines) and not lines[index].strip().startswith("```"):
        body.append((index + 1, lines[index]))
        index += 1
    if index == len(lines):
        raise DerivationSyntaxError(path, start + 1, "code block opened by ``` is never closed")
    return body, index + 1


def read_document(path: Path | str = DEFAULT_DOCUMENT, text: str | None = None) -> Document:
    """Read and parse a hand derivation.

    Parameters
    ----------
    path : Path or str
        The Markdown file (default: the suite's, :data:`DEFAULT_DOCUMENT`).
    text : str, optional
        The document's text, when it is not to be read from ``path`` (``path`` then only names it).

    Returns
    -------
    Document

    Raises
    ------
    DerivationSyntaxError
        A display equation, a MATLAB command or an output block cannot be parsed, or a ``$$``
        or a code fence is not closed: the message names the file and the line.
    OSError
        If the file cannot be read.
    """
    if text is None:
        text = Path(path).read_text(encoding="utf-8")
    lines = text.split("\n")
    displays, assumptions, prose, matlab, commands = [], [], [], [], []
    heading, index = "", 0
    pending: list[MatlabCommand] = []  # printing commands still waiting for their output block

    def close_pending(output_rows: list[tuple[int, str]] | None):
        nonlocal pending
        if output_rows and pending:
            command = pending.pop(0)
            source = "\n".join(row for _, row in output_rows)
            matlab.append(MatlabOutput(command, output_rows[0][0], _output_values(output_rows, path), source,
                                       heading, tuple((line, text.strip()) for line, text in output_rows)))
        for command in pending:  # commands that printed something the document does not show
            matlab.append(MatlabOutput(command, command.line, None, lines[command.line - 1].strip(), heading))
        pending = []

    while index < len(lines):
        raw = lines[index]
        stripped = raw.strip()
        number = index + 1
        if stripped.startswith("$$"):
            latex = stripped[2:]
            while "$$" not in latex:
                index += 1
                if index >= len(lines):
                    raise DerivationSyntaxError(path, number, "display equation opened by $$ is never closed")
                latex += "\n" + lines[index].strip()
            latex, _, trailing = latex.partition("$$")
            if trailing.strip():
                raise DerivationSyntaxError(path, index + 1, f"text after the closing $$: {trailing.strip()!r}")
            source = "\n".join(lines[number - 1:index + 1])
            displays.append(_parse_display(path, number, latex, source, heading))
            index += 1
            continue
        if stripped.startswith("```"):
            body, after = _fenced_block(path, lines, index)
            output_rows = []
            for line, content in body:
                content = content.strip()
                if content.startswith(">>"):
                    close_pending(output_rows)
                    output_rows = []
                    try:
                        command = parse_matlab_command(line, content[2:])
                    except lark.exceptions.LarkError as error:
                        raise DerivationSyntaxError(path, line, "cannot parse the MATLAB command", content) from error
                    commands.append(command)
                    if not command.suppressed:
                        pending.append(command)
                elif content:
                    output_rows.append((line, content))
            if output_rows:
                close_pending(output_rows)
            index = after
            continue
        title = _heading_of(raw)
        if title is not None:
            close_pending(None)
            heading = title
        elif stripped.startswith("- ") and "$" in stripped:
            latex = stripped.split("$")[1]
            assumptions.append(_parse_display(path, number, latex, raw, heading))
        elif stripped:
            close_pending(None)
            prose.append(Prose(number, stripped, heading))
        index += 1
    close_pending(None)
    return Document(str(path), hashlib.sha256(text.encode("utf-8")).hexdigest(), tuple(lines), tuple(displays),
                    tuple(assumptions), tuple(sorted(matlab, key=lambda m: m.line)), tuple(commands), tuple(prose))

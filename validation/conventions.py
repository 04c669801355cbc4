"""The plant's configurations, its state, the hand derivation's files and the equivalence
tolerances, in a module that loads nothing.

The command line shows them in ``--help``, and a campaign reads them while loading its file or
in a worker running no truth check; importing :mod:`validation.truth` (sympy),
:mod:`validation.derivation_document` (sympy, lark) or :mod:`validation.equivalence` (CasADi) only
for that would cost a second.
"""
from pathlib import Path

CONFIGURATIONS = ("inverted", "gantry")
#: The plant's state, in the suite's order: m, rad, rad, m/s, rad/s, rad/s.
STATE_NAMES = ("x", "theta1", "theta2", "v", "omega1", "omega2")

#: The suite's hand derivation (an unchanged copy of ../shared/hand-derivation.md) and its map.
DEFAULT_DOCUMENT = Path(__file__).resolve().parent / "derivations" / "hand-derivation.md"
DEFAULT_MAP = DEFAULT_DOCUMENT.with_suffix(".toml")


def map_path_for(document_path: Path | str) -> Path:
    """The map of a derivation document: ``FILE.toml`` beside ``FILE.md`` when it exists, else the
    suite's map."""
    own = Path(document_path).with_suffix(".toml")
    return own if own.is_file() else DEFAULT_MAP

#: Default tube of an equivalence check (see validation.tubes): half-height ``rel`` times the
#: signal's range, at least ``abs_floor`` times its nominal magnitude (max(1, max |r|)). Two FMUs of one system, integrated at tolerance 1e-10 by different
#: integrators (embedded DOPRI5, CVode), agree to about 1e-5 of a signal's range over 3 s (see
#: validation.fmu_checks); 1e-4 leaves a margin of 10. A changed term or parameter moves signals
#: by percent.
EQUIVALENCE_TUBE_REL = 1e-4
EQUIVALENCE_TUBE_ABS_FLOOR = 1e-4
#: Linearisation invariants (eigenvalues, Markov parameters, transfer-function values) agree when
#: within this relative difference: exact and finite-difference Jacobians agree to ~1e-10.
EQUIVALENCE_INVARIANT_RTOL = 1e-6

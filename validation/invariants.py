"""Linearisation invariants that do not depend on state order, state names or state coordinates.

Two FMUs of the same system may order, name or even choose their states differently; what they
must share is the input-output behaviour of the linearisation and its poles:

* the eigenvalues of A (poles; invariant under any change of state coordinates),
* the Markov parameters C A^k B (k = 0 .. 2n-1) and D, which fix the transfer function,
* the transfer function G(s) = C (sI - A)^-1 B + D at a few points on the imaginary axis.

Inputs and outputs are matched by name (after a name map, where one is given), never by position.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from fmu.linearise import Linearisation

from .records import CheckRecord, Verdict

#: Frequencies (rad/s) where the transfer functions are compared: below, between and above the
#: plant's characteristic frequencies 3.5 and 6.8 rad/s.
TRANSFER_FUNCTION_FREQUENCIES = (0.5, 2.0, 5.0, 20.0)


@dataclass(frozen=True)
class Invariants:
    """The invariants of one linearisation, JSON-friendly through :meth:`to_json`."""

    eigenvalues: np.ndarray              # complex, sorted by (real, imag)
    markov: dict[str, np.ndarray]        # "output/input" -> [D, CB, CAB, ...]
    transfer: dict[str, np.ndarray]      # "output/input" -> complex G(j w) at TRANSFER_FUNCTION_FREQUENCIES

    def to_json(self) -> dict:
        return {
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "markov": {key: [float(v) for v in values] for key, values in self.markov.items()},
            "transfer": {key: [[float(z.real), float(z.imag)] for z in values] for key, values in self.transfer.items()},
        }

    @classmethod
    def from_json(cls, data: dict) -> "Invariants":
        def complex_array(pairs):
            return np.array([complex(re, im) for re, im in pairs])

        return cls(
            eigenvalues=complex_array(data["eigenvalues"]),
            markov={key: np.array(values) for key, values in data["markov"].items()},
            transfer={key: complex_array(values) for key, values in data["transfer"].items()},
        )


def invariants(lin: Linearisation, output_names: list[str] | None = None,
               rename: dict[str, str] | None = None) -> Invariants:
    """Invariants of ``lin`` for ``output_names`` (default: all of its outputs).

    ``rename`` maps the FMU's variable names to the suite's, so that the keys compare across FMUs.
    """
    rename = rename or {}
    outputs = [rename.get(n, n) for n in lin.output_names]
    inputs = [rename.get(n, n) for n in lin.input_names]
    selected = [i for i, name in enumerate(outputs) if output_names is None or name in output_names]
    n = lin.A.shape[0]
    markov_terms = [lin.D]
    power = np.eye(n)
    for _ in range(2 * n):
        markov_terms.append(lin.C @ power @ lin.B)
        power = power @ lin.A
    transfer_terms = [lin.C @ np.linalg.solve(1j * w * np.eye(n) - lin.A, lin.B) + lin.D
                      for w in TRANSFER_FUNCTION_FREQUENCIES]
    markov, transfer = {}, {}
    for i in selected:
        for j, input_name in enumerate(inputs):
            key = f"{outputs[i]}/{input_name}"
            markov[key] = np.array([term[i, j] for term in markov_terms])
            transfer[key] = np.array([term[i, j] for term in transfer_terms])
    eigenvalues = np.linalg.eigvals(lin.A)
    return Invariants(eigenvalues=eigenvalues[np.lexsort((eigenvalues.imag, eigenvalues.real))],
                      markov=markov, transfer=transfer)


def compare_invariants(expected: Invariants, measured: Invariants, rtol: float = 1e-6,
                       scenario: str = "") -> list[CheckRecord]:
    """Records comparing two invariant sets; every missing key is an ERROR, never skipped.

    Eigenvalues are paired by minimum total distance (not by sorted position, which is fragile
    for conjugate pairs), each within ``rtol`` of max(1, |lambda|). Markov parameters are
    compared term by term, each within ``rtol`` of max(1, the largest entry of its matrix C A^k B)
    (they grow like |lambda|^k);
    transfer values within ``rtol`` of max(1, |G|).
    """
    records: list[CheckRecord] = []
    records += _eigenvalue_records(expected.eigenvalues, measured.eigenvalues, rtol, scenario)
    # Each Markov parameter C A^k B grows like |lambda|^k: term k is scaled by the largest entry
    # of its own matrix (over every output/input pair), never by the largest term of the sequence,
    # which would hide an error in D, CB or CAB under C A^11 B.
    markov_scale = np.maximum(np.max([np.abs(v) for v in expected.markov.values()], axis=0, initial=0.0), 1.0) \
        if expected.markov else None
    for kind, expected_table, measured_table in (("markov", expected.markov, measured.markov),
                                                 ("transfer", expected.transfer, measured.transfer)):
        for key in sorted(set(expected_table) | set(measured_table)):
            if key not in measured_table or key not in expected_table:
                side = "second" if key not in measured_table else "first"
                records.append(CheckRecord(kind, f"equivalence:{kind}", key, None, None, rtol, Verdict.ERROR,
                                           f"{key} is missing from the {side} linearisation", scenario))
                continue
            want, got = expected_table[key], measured_table[key]
            scale = markov_scale if kind == "markov" else np.maximum(np.abs(want), 1.0)
            error = np.abs(got - want) / scale
            worst = int(np.argmax(error))
            passed = bool(np.all(error <= rtol))
            if kind == "markov":
                label = "D" if worst == 0 else f"C A^{worst - 1} B"
            else:
                label = f"w = {TRANSFER_FUNCTION_FREQUENCIES[worst]} rad/s"
            message = "" if passed else (f"{kind} {key} differs at {label}: {_number(got[worst])} "
                                         f"vs {_number(want[worst])} (relative {error[worst]:.1e} > {rtol:g})")
            records.append(CheckRecord(kind, f"equivalence:{kind}", key, _number(want[worst]), _number(got[worst]),
                                       rtol, Verdict.PASS if passed else Verdict.FAIL, message, scenario))
    return records


def _eigenvalue_records(expected: np.ndarray, measured: np.ndarray, rtol: float, scenario: str) -> list[CheckRecord]:
    if len(expected) != len(measured):
        return [CheckRecord("eigenvalues", "equivalence:eigenvalues", "count", len(expected), len(measured), 0,
                            Verdict.FAIL, f"{len(measured)} eigenvalues where {len(expected)} were expected "
                            "(the number of states differs)", scenario)]
    distance = np.abs(expected[:, None] - measured[None, :])
    rows, cols = linear_sum_assignment(distance)
    records = []
    for k, (i, j) in enumerate(zip(rows, cols)):
        tolerance = rtol * max(1.0, abs(expected[i]))
        passed = distance[i, j] <= tolerance
        message = "" if passed else f"eigenvalue {_number(measured[j])} where {_number(expected[i])} was expected"
        records.append(CheckRecord("eigenvalues", "equivalence:eigenvalues", f"lambda[{k}]", _number(expected[i]),
                                   _number(measured[j]), tolerance, Verdict.PASS if passed else Verdict.FAIL,
                                   message, scenario))
    return records


def _number(value) -> str:
    value = complex(value)
    if abs(value.imag) <= 1e-12 * max(1.0, abs(value)):
        return f"{value.real:.10g}"
    return f"{value.real:.10g}{value.imag:+.10g}j"

"""Record values and tolerances as the text a reader reads: no JSON, rules spelled out."""
from __future__ import annotations

from typing import Any

DASH = "—"


def number_text(value: float, digits: int = 6) -> str:
    """A number to ``digits`` significant digits (``1e-06``, ``0.00463``, ``29.2898``)."""
    return f"{value:.{digits}g}"


def value_text(value: Any) -> str:
    """A record's expected or measured value as text: terms verbatim, numbers to 6 digits,
    lists joined with commas, tables as ``key = value``."""
    if value is None:
        return DASH
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    if isinstance(value, float):
        return number_text(value)
    if isinstance(value, (list, tuple)):
        return ", ".join(value_text(item) for item in value)
    if isinstance(value, dict):
        return "; ".join(f"{key} = {value_text(item)}" for key, item in value.items())
    return str(value)


def _tube_text(rule: dict) -> str:
    nominal = "max(1, max|ref|)" if rule.get("nominal") is None else number_text(rule["nominal"])
    text = (f"|y − ref| ≤ {number_text(rule['half_height'], 3)} (tube half-height: "
            f"max({number_text(rule['rel'], 3)}·range(ref), {number_text(rule['abs_floor'], 3)}·{nominal}))")
    if rule.get("time_window"):
        text += f", within ±{number_text(rule['time_window'], 3)} s"
    return text


def tolerance_text(tolerance: Any) -> str:
    """A record's tolerance as a rule in words and symbols (``|y − ref| ≤ 1.65e-06 ...``).

    Known rules: the trajectory tube (validation.tubes), the linearisation's absolute bound,
    the energy drift bound; a bare number is an upper bound of the check's error; other tables
    are written ``key = value``.
    """
    if isinstance(tolerance, (int, float)) and not isinstance(tolerance, bool):
        return f"≤ {number_text(tolerance, 3)}"
    if isinstance(tolerance, dict):
        if {"half_height", "rel", "abs_floor"} <= tolerance.keys():
            return _tube_text(tolerance)
        if {"absolute", "rule"} <= tolerance.keys():
            method = f", {tolerance['method']} derivatives" if tolerance.get("method") else ""
            return f"|value − truth| ≤ {number_text(tolerance['absolute'], 3)} ({tolerance['rule']}{method})"
        if {"relative", "energy_scale", "bound"} <= tolerance.keys():
            return (f"|E − E(0)| ≤ {number_text(tolerance['bound'], 3)} J ({number_text(tolerance['relative'], 3)}"
                    f" × energy scale {number_text(tolerance['energy_scale'], 3)} J)")
    return value_text(tolerance)

"""Running one model's build or simulation in a child process with a time limit, and saying
what its failure was.

The front end may hang or kill its process (rumoca segfaults on some ``redeclare`` models): in a
child process either is that model's result. Children come from a fork server that imported the
heavy modules once (:func:`isolated_runs`), so a child costs a fork, not a Python start, and is
safe to start from worker threads.
"""
from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import re
import signal
import time
import traceback
from dataclasses import asdict, dataclass
from typing import Callable

#: Modules the fork server imports before forking children (what a build and a run need).
PRELOADED_MODULES = ["fmu.build", "fmpy", "numpy", "pandas", "validation.library_suites.building",
                     "validation.library_suites.simulation"]

#: Texts that show an error message is a raw internal of Python, CasADi, pymoca or rumoca rather
#: than a statement about the model (the issue's list of what users must never see).
INTERNAL_MESSAGE_PATTERNS = [re.compile(pattern) for pattern in (
    r"Traceback \(most recent call last\)",
    r"object has no attribute",
    r"index out of range",
    r"object is not (subscriptable|iterable|callable)",
    r"unhashable type",
    r"NoneType",
    r"takes \d+ positional arguments? but \d+ (were|was) given",
    r"missing \d+ required positional argument",
    r"\bnew_MX\b|\bMX\(|\bSX\(|casadi::|CasADi - ",
    r"not supported by pymoca",
    r"\b(AssertionError|AttributeError|IndexError|KeyError|TypeError|ValueError)\b",  # a Python error's name
    r"Function::Function|MXFunction|for overloaded function|before it was reached by the tree walker",
    r"panicked at|RUST_BACKTRACE",
    r"^\s*$",
)]
#: Exception types that are a program's fault, not a statement about the model.
INTERNAL_EXCEPTION_TYPES = {"AssertionError", "AttributeError", "IndexError", "KeyError", "TypeError",
                            "NameError", "UnboundLocalError", "RecursionError", "ZeroDivisionError",
                            "NotImplementedError", "StopIteration"}
#: "file.mo:line" (optionally ":column") in a message: where the model is wrong.
LOCATION = re.compile(r"([^\s:'\"(]+\.mo):(\d+)")


@dataclass(frozen=True)
class Failure:
    """What went wrong, as plain data (it crosses the process boundary and lands in JSON).

    ``kind``: "error" (an exception), "crash" (the process died on a signal or exit code),
    "timeout" (it passed its time limit). ``internal`` is True when the message is a raw
    internal of the tools rather than a statement about the model (:func:`is_internal`);
    ``location`` is the first "file.mo:line" of the message, or None.
    """

    kind: str
    error_type: str
    message: str
    internal: bool
    location: str | None

    def as_dict(self) -> dict:
        """The failure as a JSON-ready dict."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Failure":
        """A failure read back from :meth:`as_dict`, classified again by today's rules
        (:func:`failure_of`), so a stored run's table follows the current patterns."""
        return failure_of(data["error_type"], data["message"], data["kind"])

    def with_paths_relative_to(self, folders: list) -> "Failure":
        """This failure with ``folder/`` removed from its message and location, for each folder."""
        message, location = self.message, self.location
        for folder in folders:
            prefix = str(folder).rstrip("/") + "/"
            message = message.replace(prefix, "")
            location = location.replace(prefix, "") if location else location
        return Failure(self.kind, self.error_type, message, self.internal, location)

    def summary(self, width: int = 160, subject: str | None = None) -> str:
        """One line for a table: the message's first line without its leading location and
        ``subject`` (the model's name, which the row shows already), flagged [internal] when it
        is one."""
        first_line = self.message.strip().splitlines()[0] if self.message.strip() else "(empty message)"
        for prefix in (self.location, subject):
            if prefix and first_line.startswith(prefix + ":"):
                first_line = first_line[len(prefix) + 1:].lstrip()
        text = f"{self.error_type}: {first_line}"
        if len(text) > width:
            text = text[:width - 1] + "…"
        return ("[internal] " if self.internal else "") + text


def is_internal(error_type: str, message: str) -> bool:
    """True when an error reads as a tool's internal rather than a statement about the model:
    an exception type that is a bug's (:data:`INTERNAL_EXCEPTION_TYPES`) or a message matching
    :data:`INTERNAL_MESSAGE_PATTERNS` (the suite's own errors wrap raw texts of pymoca and
    CasADi too, so the message is read whatever the type)."""
    return error_type in INTERNAL_EXCEPTION_TYPES or any(pattern.search(message)
                                                         for pattern in INTERNAL_MESSAGE_PATTERNS)


def describe_exception(error: BaseException) -> Failure:
    """The :class:`Failure` of an exception raised by the tools."""
    message = str(error)
    if not message and error.__traceback__ is not None:
        # a bare exception says nothing: keep where it came from, which the table flags as internal
        message = "".join(traceback.format_exception(error)).strip()
    return failure_of(type(error).__name__, message)


def failure_of(error_type: str, message: str, kind: str = "error") -> Failure:
    """A :class:`Failure` from an error's type name and message."""
    location = LOCATION.search(message)
    internal = kind == "crash" or is_internal(error_type, message)
    return Failure(kind, error_type, message, internal, f"{location[1]}:{location[2]}" if location else None)


@dataclass(frozen=True)
class IsolatedResult:
    """The value a child returned, or its :class:`Failure` (exactly one of them is None)."""

    value: object | None
    failure: Failure | None
    seconds: float


_context: multiprocessing.context.BaseContext | None = None


def _fork_server() -> multiprocessing.context.BaseContext:
    """The fork-server context, its preload set on first use."""
    global _context
    if _context is None:
        _context = multiprocessing.get_context("forkserver")
        _context.set_forkserver_preload(PRELOADED_MODULES)
    return _context


def _child(connection, function: Callable, arguments: tuple) -> None:
    """Run ``function(*arguments)`` and send ("value", result) or ("failure", Failure)."""
    try:
        result = ("value", function(*arguments))
    except BaseException as error:  # every error is this model's result, never the runner's
        result = ("failure", describe_exception(error))
    connection.send(result)
    connection.close()


def run_isolated(function: Callable, arguments: tuple, time_limit_s: float) -> IsolatedResult:
    """Run ``function(*arguments)`` (module-level, picklable arguments and result) in a child
    process; kill it after ``time_limit_s`` seconds.

    A child that dies (a segfault, ``os._exit``) is a "crash" failure naming the signal or exit
    code; one that passes the limit is a "timeout" failure.
    """
    context = _fork_server()
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(sender, function, arguments), daemon=True)
    started = time.perf_counter()
    process.start()
    sender.close()  # only the child writes: its death then shows as end of file
    try:
        ready = multiprocessing.connection.wait([receiver], timeout=time_limit_s)
        outcome = None
        if ready:
            try:
                outcome = receiver.recv()
            except EOFError:  # the child died without sending
                outcome = None
        else:
            process.kill()
        process.join()
        seconds = time.perf_counter() - started
        if not ready:
            return IsolatedResult(None, failure_of("Timeout", f"no result within {time_limit_s:g} s; stopped",
                                                   kind="timeout"), seconds)
        if outcome is None:
            return IsolatedResult(None, _crash(process.exitcode), seconds)
        tag, payload = outcome
        return IsolatedResult(payload, None, seconds) if tag == "value" else IsolatedResult(None, payload, seconds)
    finally:
        receiver.close()


def _crash(exit_code: int | None) -> Failure:
    """The failure of a child that died with ``exit_code`` (negative: killed by that signal)."""
    if exit_code is not None and exit_code < 0:
        message = f"the process died on signal {signal.Signals(-exit_code).name}"
    else:
        message = f"the process exited with code {exit_code} without a result"
    return failure_of("Crash", message, kind="crash")

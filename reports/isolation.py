"""Commands that run FMU code run in a child process, so native code cannot take them down.

An FMU is native code: it can crash the process that loads it (a segmentation fault, an
``abort()``) or hang in a loop no Python signal handler interrupts, so Ctrl-C would not stop it.
:func:`run_isolated` runs a command's handler in a forked child and waits for it: the child's
output is forwarded line by line as it comes, and a crash, a hang past the time limit or Ctrl-C
ends the child, not the command, which then says what happened. The suite writes every file
atomically, so a killed child leaves no half-written result.
"""
from __future__ import annotations

import argparse
import faulthandler
import io
import multiprocessing
import os
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from datetime import datetime, timezone
from pathlib import Path

from fmu import exit_status
from fmu.processes import die_with_parent

#: Where internal-error logs go: ``$DIPC_LOG_DIR``, else ``dipc-logs`` in the temporary folder.
LOG_DIRECTORY_VARIABLE = "DIPC_LOG_DIR"

Handler = Callable[[argparse.Namespace], int | None]


class _Forwarder(io.TextIOBase):
    """The child's ``sys.stdout`` or ``sys.stderr``: each write goes to the parent."""

    def __init__(self, connection, stream: str, isatty: bool):
        super().__init__()
        self._connection, self._stream, self._isatty = connection, stream, isatty

    def write(self, text: str) -> int:
        if text:
            self._connection.send((self._stream, text))
        return len(text)

    def isatty(self) -> bool:  # progress bars draw themselves as they would in the parent
        return self._isatty


def _child(connection, handler: Handler, args: argparse.Namespace, isatty: tuple[bool, bool]) -> None:
    sys.stdout = _Forwarder(connection, "stdout", isatty[0])
    sys.stderr = _Forwarder(connection, "stderr", isatty[1])
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it ends this process
    die_with_parent()  # even a parent killed by SIGKILL takes a hanging child with it
    faulthandler.disable()  # a crash is the parent's to report, in one line, not as a stack dump
    try:
        status = int(handler(args) or 0)
    except Exception:  # a bug, not a verdict: one line for the user, the traceback in a log
        status = report_internal_error(args.command)
    connection.send(("status", status))
    # multiprocessing ends a forked child with os._exit: no exit handlers run, so a loaded
    # PythonFMU binary cannot crash the exit (see cosim.instance.pythonfmu_loaded).


def report_internal_error(command: str) -> int:
    """Report the exception being handled as an internal error of ``dipc COMMAND``.

    Writes the traceback to a log file and prints one line naming the error and the log.

    Parameters
    ----------
    command : str
        The subcommand's name (``"simulate"``), for the message and the log's name.

    Returns
    -------
    int
        :data:`fmu.exit_status.FAILED`: the run failed, and the message says it is the suite's fault.
    """
    error = sys.exc_info()[1]
    directory = Path(os.environ.get(LOG_DIRECTORY_VARIABLE) or Path(tempfile.gettempdir()) / "dipc-logs")
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    log = directory / f"dipc-{command}-{stamp}-{os.getpid()}.log"
    try:
        directory.mkdir(parents=True, exist_ok=True)
        log.write_text(f"dipc {command}: {' '.join(sys.argv)}\n{traceback.format_exc()}")
        where = f"the traceback is in {log}"
    except OSError as log_error:
        where = f"no log could be written ({log_error})"
    summary = f"{type(error).__name__}: {error}".splitlines()[0] if error is not None else "unknown error"
    print(f"dipc {command}: internal error ({summary}); {where}; please report it", file=sys.stderr)
    return exit_status.FAILED


def run_isolated(command: str, handler: Handler, args: argparse.Namespace, time_limit: float | None = None) -> int:
    """Run ``handler(args)`` in a child process and return its exit status.

    Parameters
    ----------
    command : str
        The subcommand's name, for messages (``"simulate"``).
    handler : callable
        The subcommand's handler; it returns the exit status.
    args : argparse.Namespace
        Its parsed arguments.
    time_limit : float or None
        Seconds the command may run; past them the child is killed and the status is 1.

    Returns
    -------
    int
        The handler's status; 1 when the child crashed or exceeded the time limit.

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C, after the child has been killed.
    """
    context = multiprocessing.get_context("fork")  # the child starts at once, with this process's imports
    receiver, sender = context.Pipe(duplex=False)
    # Not a daemon: a command may start processes of its own (daemons may not).
    process = context.Process(target=_child, args=(sender, handler, args, (sys.stdout.isatty(), sys.stderr.isatty())))
    process.start()
    sender.close()
    deadline = None if time_limit is None else time.monotonic() + time_limit
    status = None
    try:
        while True:
            if not receiver.poll(None if deadline is None else max(0.0, deadline - time.monotonic())):
                _stop(process)
                print(f"dipc {command}: exceeded the time limit of {time_limit:g} s and was stopped "
                      "(an FMU that hangs?)", file=sys.stderr)
                return exit_status.FAILED
            try:
                stream, payload = receiver.recv()
            except EOFError:  # the child has ended
                break
            if stream == "status":
                status = payload
            else:
                _relay(sys.stdout if stream == "stdout" else sys.stderr, payload)
    except BaseException:  # Ctrl-C, or this end failing: the child goes too
        _stop(process)
        raise
    finally:
        receiver.close()
    process.join()
    if status is None:
        code = process.exitcode
        cause = (f"died from signal {signal.Signals(-code).name} (a crash in an FMU's native code?)" if code < 0
                 else f"exited with code {code} before reporting")
        print(f"dipc {command}: the command's process {cause}; no file is half-written", file=sys.stderr)
        return exit_status.FAILED
    return status


def _relay(target, text: str) -> None:
    """Write the child's output; when its reader has gone (``dipc validate | head``), drop the
    rest of that stream instead of stopping the child, which still writes its files."""
    try:
        target.write(text)
        target.flush()
    except BrokenPipeError:
        # fd 1 or 2 onto /dev/null: later writes, and the flush at exit, succeed and go nowhere
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, target.fileno())
        os.close(devnull)


def _stop(process) -> None:
    process.kill()
    process.join()

"""The stepping loop in C, for systems whose FMUs are all native code.

The master (:mod:`cosim.master`) prepares the calls of one communication step once, each a raw
FMI function with its arguments; the Python loop makes them step after step through ctypes,
about 1 µs per call. When every call has a native description (an FMI 2 or 3 Co-Simulation
FMU that is not a PythonFMU; see :class:`cosim.instance.LoopCall`), the whole loop — input
modifications, get/set, doStep, recording — runs instead in ``native/stepping_loop.c``,
entered once per run. It does the same arithmetic in the same order, so its results equal the
Python loop's to the last bit; noise and disturbances are the tables the master draws up front.

The C source is compiled at first use with the suite's C compiler into ``build/native/``
(named by the source's hash, so an edited source is compiled again) and loaded once per process.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
from ctypes import POINTER, Structure, c_double, c_int32, c_int64, c_size_t, c_void_p
from functools import lru_cache
from pathlib import Path

import numpy as np

SOURCE = Path(__file__).resolve().parent / "native" / "stepping_loop.c"
CACHE_DIRECTORY = Path(__file__).resolve().parents[1] / "build" / "native"

# Call kinds, as enum CallKind in stepping_loop.c
FMI2_TRANSFER, FMI3_TRANSFER, FMI2_DO_STEP, FMI3_DO_STEP, MODIFY_INPUTS = range(5)


class Modifier(Structure):
    """The modified inputs of one component (struct Modifier); every pointer refers into an
    array the caller keeps alive."""

    _fields_ = [("width", c_size_t), ("bus", c_void_p), ("bus_indices", c_void_p), ("buffer", c_void_p),
                ("delayed_count", c_size_t), ("delayed", c_void_p), ("previous", c_void_p),
                ("additive", c_void_p), ("lower", c_void_p), ("upper", c_void_p), ("applied", c_void_p)]


class NativeCall(Structure):
    """One call of the native loop (struct Call)."""

    _fields_ = [("kind", ctypes.c_int), ("function", c_void_p), ("instance", c_void_p),
                ("value_references", c_void_p), ("count", c_size_t), ("values", c_void_p),
                ("step_size", c_double), ("modifier", POINTER(Modifier))]


class _Failure(Structure):
    _fields_ = [("step", c_int64), ("call", c_int32), ("status", c_int32), ("terminate", c_int32)]


def _address(array: np.ndarray | None, offset: int = 0) -> int | None:
    return None if array is None else array.ctypes.data + offset * array.itemsize


def _function_address(function) -> int:
    return ctypes.cast(function, c_void_p).value


def transfer_call(fmi_major: int, function, instance: int, value_references: np.ndarray,
                  values: np.ndarray, offset: int) -> NativeCall:
    """A get or set call of real values (``fmi2GetReal``, ``fmi3SetFloat64``, ...) between
    ``value_references`` and ``values[offset:]``."""
    return NativeCall(kind=FMI2_TRANSFER if fmi_major == 2 else FMI3_TRANSFER, function=_function_address(function),
                      instance=instance, value_references=_address(value_references),
                      count=len(value_references), values=_address(values, offset))


def do_step_call(fmi_major: int, function, instance: int, step_size: float) -> NativeCall:
    """A doStep call of ``step_size`` (s) from the loop's communication point."""
    return NativeCall(kind=FMI2_DO_STEP if fmi_major == 2 else FMI3_DO_STEP, function=_function_address(function),
                      instance=instance, step_size=step_size)


def modifier_call(bus: np.ndarray, bus_indices: np.ndarray, buffer: np.ndarray, delayed: np.ndarray,
                  previous: np.ndarray, additive: np.ndarray | None, lower: np.ndarray | None,
                  upper: np.ndarray | None, applied: np.ndarray) -> NativeCall:
    """Gather, delay, add, saturate and record the inputs in ``buffer`` (see
    ``cosim.master._modifying_feeder``, whose arrays these are); a set call follows it.

    ``additive`` and ``applied`` have one row per communication point, ``lower`` and ``upper``
    the buffer's width; integer arrays are ``intp``.
    """
    for array in (bus, buffer, previous, additive, lower, upper, applied):
        if array is not None and (array.dtype != np.float64 or not array.flags.c_contiguous):
            raise ValueError("the native loop reads contiguous float64 arrays")
    modifier = Modifier(width=len(buffer), bus=_address(bus), bus_indices=_address(bus_indices),
                        buffer=_address(buffer), delayed_count=len(delayed), delayed=_address(delayed),
                        previous=_address(previous), additive=_address(additive), lower=_address(lower),
                        upper=_address(upper), applied=_address(applied))
    call = NativeCall(kind=MODIFY_INPUTS, modifier=ctypes.pointer(modifier))
    call._modifier = modifier  # the structure lives as long as the call pointing at it
    return call


def run(calls: list[NativeCall], step_count: int, start_time: float, step_size: float,
        outputs: np.ndarray, record: np.ndarray) -> tuple[int, int, int, bool] | None:
    """Make ``calls`` in every communication step and copy ``outputs`` into ``record[k + 1]``
    after step ``k``.

    Parameters
    ----------
    calls : list of NativeCall
        One step's calls, in order.
    step_count : int
        Number of communication steps.
    start_time, step_size : float
        Time of the first communication point and the step (s); step ``k`` starts at
        ``start_time + k * step_size``.
    outputs : numpy.ndarray
        The bus's outputs (a contiguous float64 view the calls write into).
    record : numpy.ndarray
        ``(step_count + 1, len(outputs))`` float64 in any memory layout (a column-major view
        of the final recording is written in place), row 0 already filled.

    Returns
    -------
    tuple or None
        None when every step succeeded; else ``(call index, step index, FMI status,
        terminate requested)`` of the first failing call.
    """
    item = np.dtype(np.float64).itemsize
    if (record.dtype != np.float64 or record.shape != (step_count + 1, len(outputs))
            or any(stride % item for stride in record.strides) or not outputs.flags.c_contiguous):
        raise ValueError("the record must be a float64 (step_count + 1, outputs) array of whole-value strides")
    array = (NativeCall * len(calls))(*calls)
    failure = _Failure()
    row_stride, column_stride = (stride // item for stride in record.strides)
    failed = library().dipc_run_loop(array, len(calls), step_count, start_time, step_size, _address(outputs),
                                      len(outputs), _address(record), row_stride, column_stride,
                                      ctypes.byref(failure))
    if not failed:
        return None
    return failure.call, failure.step, failure.status, bool(failure.terminate)


def calls_only(calls: list[NativeCall], step_count: int, start_time: float, step_size: float) -> int:
    """Make the FMI calls among ``calls`` in ``step_count`` steps and nothing else (no input
    modified, no status checked, nothing recorded): the floor of any master for these FMUs,
    for benchmarks. Returns the statuses OR-ed together."""
    array = (NativeCall * len(calls))(*calls)
    return library().dipc_calls_only(array, len(calls), step_count, start_time, step_size)


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The compiled loop, loaded (and compiled first if needed, see :func:`compiled_library`)."""
    library = ctypes.CDLL(str(compiled_library()))
    library.dipc_run_loop.restype = ctypes.c_int
    library.dipc_run_loop.argtypes = (c_void_p, c_int32, c_int64, c_double, c_double, c_void_p, c_size_t,
                                      c_void_p, c_int64, c_int64, c_void_p)
    library.dipc_calls_only.restype = ctypes.c_int
    library.dipc_calls_only.argtypes = (c_void_p, c_int32, c_int64, c_double, c_double)
    return library


def compiled_library() -> Path:
    """Path of the compiled loop, compiling it first when the cache holds none for this source.

    Raises
    ------
    fmu.errors.CompilerNotFoundError, fmu.errors.CompilationError
        No C compiler, or it failed.
    """
    source = SOURCE.read_bytes()
    library = CACHE_DIRECTORY / f"stepping_loop-{hashlib.sha256(source).hexdigest()[:16]}.so"
    if library.is_file():
        return library
    from fmu.build import _compile, find_compiler  # the compiler's set-up, only on a cache miss

    CACHE_DIRECTORY.mkdir(parents=True, exist_ok=True)
    # Compiled next to its final name and renamed into place: a process loading it (another
    # campaign worker compiling at the same time) never sees a partial file.
    descriptor, partial = tempfile.mkstemp(prefix=library.stem + "-", suffix=".so.partial", dir=CACHE_DIRECTORY)
    os.close(descriptor)
    try:
        _compile(find_compiler(), [SOURCE], [], Path(partial))
        os.replace(partial, library)
    finally:
        Path(partial).unlink(missing_ok=True)
    return library

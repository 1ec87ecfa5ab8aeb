"""Compiled loops: numba's ``njit`` with the settings every loop of the package uses.

Some per-step work of the environments is a few dozen numpy calls on a few thousand numbers,
where numpy's cost per call, not the arithmetic, is the time. Such work is written as plain
loops and compiled. ``fastmath`` stays off, so every sum and product is the IEEE operation in
the order written: a compiled loop gives the same bits as the numpy code it replaced, which the
tests check against references in Python floats or numpy.

:func:`jit` compiles a loop that other loops call; :func:`entry_point` one that Python calls.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, cast

import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

_OPTIONS: dict[str, Any] = {"error_model": "numpy"}
"""``error_model="numpy"``: a division by zero gives inf or NaN, as numpy's does, instead of
raising (and costs no check per division)."""


def jit(function: Callable[..., Any] | None = None, *, inline: bool = False) -> Any:
    """``function`` compiled by numba on its first call (a numba dispatcher).

    The machine code is cached (beside the module in ``__pycache__``, or where numba finds a
    writable place: ``NUMBA_CACHE_DIR``, else the user's cache), so later processes load it
    instead of compiling again (15-20 s for all the loops on a first run, about 10 s of it the
    ageing process's). Where no place is writable (a read-only install and home) it is compiled
    in every process instead.

    Arguments numba bakes in, such as another module's constants, are passed in, not read as
    globals: the cache is keyed on the loop's own source file (a constant of that file may be
    read; editing it edits the file). For the same reason a loop calls only compiled helpers
    of its own file.

    ``@jit(inline=True)`` has numba inline a helper into the loops that call it: the per-truck
    ageing loops ran 20-25 % slower with their snapshot and shock-growth helpers called.
    """
    if function is None:
        return lambda f: jit(f, inline=inline)
    options: dict[str, Any] = _OPTIONS | ({"inline": "always"} if inline else {})
    try:
        return numba.njit(cache=True, **options)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(**options)(function)


@contextmanager
def _ctrl_c_held() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) until the block ends, then deliver it as it would have been.

    A KeyboardInterrupt inside numba's compiler does not come out as itself (it surfaced as
    ``RuntimeError: no compiled object yet``), so a command stopped while compiling would
    print a traceback instead of its one-line "interrupted".
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # signals reach the main thread only
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        # None: the handler was not installed from Python (a host embedding it), and cannot be
        # put back; the default action is the nearest Python can restore.
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        if received:
            signal.raise_signal(signal.SIGINT)  # to the handler in force: usually KeyboardInterrupt


def c_writable(array: Any, dtype: type) -> Any:
    """``array`` as a C-ordered, writable array of ``dtype``: itself when it is one already,
    else a copy. What ``np.require(array, dtype, ["C", "W"])`` gives, at a fraction of its
    cost per call, for the arguments of compiled loops (one signature each)."""
    if (
        isinstance(array, np.ndarray)
        and array.dtype == dtype
        and array.flags.c_contiguous
        and array.flags.writeable
    ):
        return array
    return np.array(array, dtype=dtype, order="C")


class _EntryPoint:
    """A compiled loop that Python calls: every compile of it (a call with argument types it
    has no machine code for: the first call, or later ones with other types; the load from
    the cache included) holds Ctrl-C until it ends.

    numba's dispatcher calls its ``_compile_for_args`` on every such miss, so that is where
    the hold goes; calls with known types go straight to the machine code."""

    def __init__(self, function: Callable[..., Any]) -> None:
        # A loop already compiled with `jit` (one that other loops call too) is wrapped as it is.
        given_jit = isinstance(function, Dispatcher)
        self.dispatcher: Any = cast(Any, function) if given_jit else jit(function)
        compile_for_args = self.dispatcher._compile_for_args

        def held_compile(*args: Any, **kwargs: Any) -> Any:
            with _ctrl_c_held():
                return compile_for_args(*args, **kwargs)

        self.dispatcher._compile_for_args = held_compile
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__

    def __call__(self, *args: Any) -> Any:
        try:
            return self.dispatcher(*args)
        except SystemError as e:
            # A Ctrl-C landing inside the dispatcher's call comes out as a SystemError
            # ("returned a result with an exception set") caused by the KeyboardInterrupt:
            # raised as itself, so every caller sees Ctrl-C as it would anywhere else.
            interrupt = e.__cause__ or e.__context__
            if isinstance(interrupt, KeyboardInterrupt):
                raise interrupt from None
            raise


def entry_point(function: Callable[..., Any]) -> Any:
    """``function`` compiled as :func:`jit` does, for calls from Python (not from other
    compiled loops): Ctrl-C during a compile of it waits for the compile to end. Given a
    :func:`jit` loop, the Python way into that same loop (other loops keep calling it)."""
    return _EntryPoint(function)

"""The package's compiled-loop settings (sims/compiled.py)."""

from __future__ import annotations

import numpy as np
import pytest


def test_without_a_writable_cache_a_loop_compiles_in_the_process(monkeypatch) -> None:
    # A read-only install with a read-only home: numba finds no place for its cache and
    # refuses `cache=True` at decoration ("no locator available"); the loop must still work.
    caching = pytest.importorskip("numba.core.caching")
    if not hasattr(caching.CacheImpl, "_locator_classes"):
        pytest.skip("numba's cache locators moved; the fallback is untested on this numba")
    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", [])
    from hislo.sims.compiled import entry_point, jit

    def add_one(x: float) -> float:
        return x + 1.0

    assert jit(add_one)(1.0) == 2.0
    assert entry_point(add_one)(2.0) == 3.0


def test_a_division_by_zero_gives_what_numpy_gives() -> None:
    from hislo.sims.compiled import jit

    def ratio(a: float, b: float) -> float:
        return a / b

    compiled = jit(ratio)
    with np.errstate(divide="ignore", invalid="ignore"):
        assert compiled(1.0, 0.0) == np.float64(1.0) / np.float64(0.0) == np.inf
        assert np.isnan(compiled(0.0, 0.0))


def test_an_inlined_helper_gives_what_it_gives_when_called() -> None:
    from hislo.sims.compiled import jit

    def square(x: float) -> float:
        return x * x

    inlined, called = jit(inline=True)(square), jit(square)

    def total_with(helper):  # type: ignore[no-untyped-def]
        def total(xs: np.ndarray) -> float:
            acc = 0.0
            for x in xs:
                acc += helper(x)
            return acc

        return jit(total)

    xs = np.linspace(-1.0, 2.0, 101)
    assert total_with(inlined)(xs) == total_with(called)(xs) == sum(float(x) * float(x) for x in xs)


def test_every_compile_of_an_entry_point_holds_ctrl_c(monkeypatch) -> None:
    # Not only the first call: a call with new argument types compiles again, and a SIGINT
    # inside numba's compiler would be lost there just the same.
    import hislo.sims.compiled as compiled

    held: list[str] = []
    real_hold = compiled._ctrl_c_held

    def counting_hold():  # type: ignore[no-untyped-def]
        held.append("held")
        return real_hold()

    monkeypatch.setattr(compiled, "_ctrl_c_held", counting_hold)

    def twice(x: float) -> float:
        return 2 * x

    loop = compiled.entry_point(twice)
    assert loop(1) == 2 and len(held) == 1  # compiled (or loaded) for an int
    assert loop(3) == 6 and len(held) == 1  # known types: straight to the machine code
    assert loop(1.5) == 3.0 and len(held) == 2  # a float: compiled again, held again

    # A `jit` loop that other loops call keeps its dispatcher; Python's way in holds Ctrl-C.
    inner = compiled.jit(twice)
    outer = compiled.entry_point(inner)
    assert outer.dispatcher is inner
    assert outer(2) == 4 and len(held) == 3


def test_ctrl_c_held_is_delivered_after_the_block_and_the_handler_put_back(monkeypatch) -> None:
    import signal

    import hislo.sims.compiled as compiled

    # Python's own Ctrl-C handler for the test (another test's library may have left its own).
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt), compiled._ctrl_c_held():
            signal.raise_signal(signal.SIGINT)  # held: the block goes on to its end
            reached_the_end = True
        assert reached_the_end
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, before)

    # A handler that was not installed from Python (signal.signal returns None for it).
    real_signal = signal.signal
    calls: list[object] = []

    def host_installed(signum, handler):  # type: ignore[no-untyped-def]
        calls.append(handler)
        previous = real_signal(signum, handler)
        return None if len(calls) == 1 else previous

    monkeypatch.setattr(signal, "signal", host_installed)
    try:
        with compiled._ctrl_c_held():
            pass
    finally:
        monkeypatch.setattr(signal, "signal", real_signal)
        signal.signal(signal.SIGINT, before)
    assert calls[-1] == signal.SIG_DFL

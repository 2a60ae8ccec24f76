"""Inner loops that run as Python until compiling them pays.

The band passes (:mod:`optimizer.fixed_geometry.band`) and the tabulated phase-curve stepper
(:mod:`optimizer.recursion.phase_curve`) are loops over grid points or time steps: about 30
and 7 microseconds per point or step as Python, well under one compiled with numba.
Compiling is not free, even from numba's on-disk cache: about 0.25 s to import
numba, 0.25 s to load the cached kernels and 0.25 s to unload them when the process
exits (measured on the 2-core machine of ``benchmarks/README.md``). One solve of a
shipped problem steps a few thousand points, a few hundredths of a second as
Python; a sweep or a fine grid steps millions.

So a :class:`TieredKernels` runs its kernels as plain Python until the process has
put ``budget`` units of work (points, steps) through them, then compiles them once
and runs compiled from then on. The same source runs in both tiers, so the answers
agree to round-off (``tests/optimizer/fixed_geometry/test_band.py`` and
``tests/optimizer/recursion/test_phase_curve.py`` check that); only the speed differs.
"""

from __future__ import annotations

import contextlib
import types
from collections.abc import Iterator, Sequence
from typing import Any


class KernelSet(dict):
    """Kernel name -> function, with ``compiled`` telling the tier they come from."""

    def __init__(self, kernels: dict[str, Any], compiled: bool) -> None:
        super().__init__(kernels)
        self.compiled = compiled


class TieredKernels:
    """Module-level kernels, run as Python first and compiled with numba later.

    Parameters
    ----------
    namespace: the globals of the module that defines the kernels (``globals()``).
    names: the kernels, callees before callers (a compiled kernel calls the compiled
        versions of the others).
    budget: units of work (as the caller counts them) after which the process compiles.
    inline: kernels that the compiled callers take in whole (numba's ``inline="always"``):
        small helpers called in an inner loop, where a call costs more than the work.
    error_model: numba's: "numpy" lets a compiled division run in SIMD lanes (it gives inf
        or NaN where "python", the default, raises ZeroDivisionError), for kernels that
        never divide by zero.
    """

    def __init__(self, namespace: dict[str, Any], names: Sequence[str], budget: int,
                 inline: Sequence[str] = (), error_model: str = "python") -> None:
        self._namespace = namespace
        self._names = tuple(names)
        self._inline = frozenset(inline)
        self._error_model = error_model
        self.budget = int(budget)
        self.work = 0
        self._compiled: dict[str, Any] | None = None
        self._compiled_set: KernelSet | None = None  # handed out again on every compiled call
        self._forced: bool | None = None

    @property
    def compiled(self) -> bool:
        """True once the kernels have been compiled in this process."""
        return self._compiled is not None

    def select(self, work: int = 0) -> KernelSet:
        """The kernels for a call of ``work`` units (known in advance): name -> function.

        Compiled once this call brings the process's work past the budget (or once
        they are compiled anyway); plain Python before that.
        """
        self.work += int(work)
        use_compiled = self._forced if self._forced is not None else (
            self._compiled is not None or self.work > self.budget)
        if use_compiled:
            if self._compiled_set is None:
                self._compiled_set = KernelSet(self._compile(), compiled=True)
            return self._compiled_set
        return KernelSet({name: self._namespace[name] for name in self._names}, compiled=False)

    def record(self, work: int) -> None:
        """Count ``work`` units done by a call whose size was known only afterwards."""
        self.work += int(work)

    @contextlib.contextmanager
    def forced(self, compiled: bool) -> Iterator[None]:
        """Run every call in the block in one tier (tests and benchmarks compare them)."""
        previous, self._forced = self._forced, bool(compiled)
        try:
            yield
        finally:
            self._forced = previous

    def _compile(self) -> dict[str, Any]:
        if self._compiled is None:
            import numba  # a quarter of a second to import, more to compile: only once compiling pays

            # Copies of the kernels whose globals name the compiled callees: numba resolves
            # a kernel's calls through its globals when it compiles it. numba caches each
            # on disk beside the module (``cache=True``), keyed by the module's source.
            scope = dict(self._namespace)
            for name in self._names:
                fn = self._namespace[name]
                copy = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__, fn.__closure__)
                copy.__qualname__ = fn.__qualname__
                scope[name] = numba.njit(cache=True, inline="always" if name in self._inline else "never",
                                         error_model=self._error_model)(copy)
            self._compiled = {name: scope[name] for name in self._names}
        return self._compiled

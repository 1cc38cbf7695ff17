"""The numba decorators every kernel uses.

``cache=True`` writes compiled machine code next to the sources, so a second process
starts refining without recompiling; ``nogil=True`` lets callers run kernels in threads.

``jit_noalloc`` is for kernels that only index arrays they are given. It compiles them
without numba's reference counting: numba otherwise counts a reference to every array
argument on entry and exit of most functions (branches defeat its pruning), and on the
refinement's per-triangle and per-row calls that cost more than the pixel work. Such a
kernel must not create arrays (no ``np.empty``, no slicing that outlives the call's
arguments). ``jit`` sets reference counting explicitly, as numba otherwise inherits the
caller's setting, so a ``jit_noalloc`` kernel may call a ``jit`` one that allocates.

``jit_inline`` is ``jit_noalloc`` that LLVM always inlines into its callers: numba passes
every array as seven words, so the per-row and per-pixel helpers would otherwise cost
more in calls than in work. What such a helper calls is inlined too.

``jit_step`` is ``jit_noalloc`` for a step of one kernel: numba inlines its code into the
caller's before typing, so it is compiled once, as part of the caller, not as a kernel
of its own. A kernel that calls another links the callee's code and optimises it again,
so a chain of kernels compiles the deepest ones once per level: relocation's visit, four
kernels deep, compiled in 29 CPU s cold, its steps in one kernel in 19 s (one load), and
15 s, with the region fit's helpers as steps of `fit.region_fit` 12 s (another load).
Numba may type a call inside such a step more than once, compiling the callee each time:
steps call kernels only with arguments of settled types (not a tuple a step returned).

Compiling happens on the first call of each kernel after an install or an upgrade (a
new user's first encode and decode); `CompileNotice` says so on stderr, with a line per
kernel compiled.
"""
import sys
import time

import numba
from numba.core import event

jit = numba.njit(cache=True, nogil=True, _nrt=True)
jit_noalloc = numba.njit(cache=True, nogil=True, _nrt=False)
jit_inline = numba.njit(cache=True, nogil=True, _nrt=False, forceinline=True)
jit_step = numba.njit(cache=True, nogil=True, _nrt=False, inline="always")


class CompileNotice(event.Listener):
    """Tell stderr when numba compiles one of the codec's kernels (not when it loads one
    from the cache): one line before the first, then one per kernel compiled from
    Python, with its time, so a first run's wait is explained and shows progress."""

    def __init__(self, stream=None):
        self.stream = stream
        self.depth = 0  # compiles in progress: callees compile inside their callers
        self.count = 0
        self.started = []

    def _ours(self, ev):
        module = getattr(ev.data["dispatcher"].py_func, "__module__", "") or ""
        return module.split(".")[0] == __name__.split(".")[0]

    def _write(self, text):
        print(text, file=self.stream or sys.stderr, flush=True)

    def on_start(self, ev):
        if not self._ours(ev):
            return
        if self.count == 0 and self.depth == 0:
            self._write("tri-codec: compiling its numba kernels (first run after installing; "
                        "the machine code is cached for the next runs)...")
        self.depth += 1
        self.started.append(time.perf_counter())

    def on_end(self, ev):
        if not self._ours(ev):
            return
        self.depth -= 1
        seconds = time.perf_counter() - self.started.pop()
        if self.depth == 0:
            self.count += 1
            name = ev.data["dispatcher"].py_func
            self._write(f"tri-codec: [{self.count}] {name.__module__}.{name.__qualname__} "
                        f"compiled in {seconds:.1f} s")


event.register("numba:compile", CompileNotice())

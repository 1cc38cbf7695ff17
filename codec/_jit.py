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
"""
import numba

jit = numba.njit(cache=True, nogil=True, _nrt=True)
jit_noalloc = numba.njit(cache=True, nogil=True, _nrt=False)
jit_inline = numba.njit(cache=True, nogil=True, _nrt=False, forceinline=True)

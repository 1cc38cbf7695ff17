"""The numba decorators every kernel uses.

``cache=True`` writes compiled machine code next to the sources, so a second process
starts refining without recompiling; ``nogil=True`` lets callers run kernels in threads.
``jit_inline`` is for the per-pixel loops: numba inlines them into their caller, which
saves the call and the array reference counting that would otherwise cost more than the
pixel work itself.
"""
import numba

jit = numba.njit(cache=True, nogil=True)
jit_inline = numba.njit(cache=True, nogil=True, inline="always")

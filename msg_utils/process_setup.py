"""Import before numpy: how every process of the project computes.

One BLAS thread per process. The experiment grid is parallel over processes, and its
matrices are small; BLAS threads inside each worker would only fight over the same
cores (measured: the grid took 25 s with them and 1.8 s without, on 2 cores). Every
node's console entry imports it too: a node shares the cores with the simulators it
talks to, and an OpenBLAS thread spinning after a learner's update slowed its sends of
the next batch (dmore over 8 simulators: 3.5-4.9 ms with two threads, 1.6-1.7 ms with
one; docs/design.md).

Freed memory kept for the next update. glibc hands arrays of a few megabytes back to
the kernel when they are freed, so a learner that builds such arrays every iteration
(dmore's sample-space system at d = 70 is 600 x 600) faults every page of them in
again each time: measured, 15 ms an update against 9 ms with the memory kept
(docs/bench.md). So glibc's thresholds for giving memory back are fixed high.

Both are defaults only: a user's own variables (BLAS threads, MALLOC_*_ or
GLIBC_TUNABLES) win.
"""
import ctypes
import os

THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')
for _var in THREAD_VARIABLES:
    os.environ.setdefault(_var, '1')

# glibc's mallopt parameters (malloc.h) and the values set: memory is mapped for an
# array of its own only above 32 MiB, and the heap is trimmed only when 64 MiB are free
# at its top.
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
KEPT = {M_MMAP_THRESHOLD: 32 << 20, M_TRIM_THRESHOLD: 64 << 20}


def _keep_freed_memory() -> bool:
    """Set KEPT through mallopt; False where the user chose (or the C library is not glibc)."""
    if any(name.startswith('MALLOC_') or name == 'GLIBC_TUNABLES' for name in os.environ):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return all(mallopt(param, value) == 1 for param, value in KEPT.items())


KEEPS_FREED_MEMORY = _keep_freed_memory()

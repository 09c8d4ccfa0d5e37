"""Import before numpy: one BLAS thread per process.

The experiment grid is parallel over processes, and its matrices are small; BLAS
threads inside each worker would only fight over the same cores (measured: the
grid took 25 s with them and 1.8 s without, on 2 cores). Every node's console entry
imports it too: a node shares the cores with the simulators it talks to, and an
OpenBLAS thread spinning after a learner's update slowed its sends of the next batch
(dmore over 8 simulators: 3.5-4.9 ms with two threads, 1.6-1.7 ms with one; docs/
design.md). The variables are only defaulted: a user's own setting wins.
"""
import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

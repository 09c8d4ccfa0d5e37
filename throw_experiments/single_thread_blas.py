"""Import before numpy: one BLAS thread per process.

The experiment grid is parallel over processes, and its matrices are small; BLAS
threads inside each worker would only fight over the same cores (measured: the
grid took 25 s with them and 1.8 s without, on 2 cores).
"""
import os

for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

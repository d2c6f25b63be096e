"""
One BLAS thread for the executables, unless the user says otherwise.

A planner on a robot computer shares its cores with perception and control: OpenBLAS's default
of one thread per core oversubscribes them (one energy-baseline plan took 28-37 s instead of
2.1-2.6 s on a loaded 2-core machine). The executables (nodes and tools) therefore run BLAS on
one thread unless the user sets OPENBLAS_NUM_THREADS, OMP_NUM_THREADS or MKL_NUM_THREADS.
"""

import os

BLAS_THREAD_VARIABLES = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def limit_blas_threads():
    """
    Limit BLAS to one thread unless the environment names a number; return the limiter or None.

    threadpoolctl changes the loaded BLAS library's own setting, so it works after numpy has
    been imported (an entry point imports its module, and with it numpy, before main runs).
    """
    if any(os.environ.get(name) for name in BLAS_THREAD_VARIABLES):
        return None
    from threadpoolctl import threadpool_limits
    return threadpool_limits(limits=1, user_api='blas')

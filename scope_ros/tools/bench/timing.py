"""Timing one planning call: a warm-up call apart, then repeats, on a monotonic clock."""

import time

import numpy as np


def timed(call, repeats):
    """Return (first call's time, times of ``repeats`` further calls, last result)."""
    began = time.perf_counter()
    result = call()
    first = time.perf_counter() - began
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - began)
    return first, np.array(times), result


def timed_median(call, repeats, setup=None):
    """
    Return (median time of ``repeats`` calls after a warm-up, the last result).

    ``setup`` runs, untimed, before each call: it puts the planner in the state the call is
    meant to see (nothing kept for a cold plan, the previous plan just made for a warm one).
    """
    if setup is None:
        _, times, result = timed(call, repeats)
        return float(np.median(times)), result
    times = []
    for _ in range(repeats + 1):
        setup()
        began = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - began)
    return float(np.median(times[1:])), result

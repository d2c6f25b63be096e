"""
What every benchmark mode writes: CSV rows, a Markdown report headed by the machine, figures.

One writer for all of them, so that every table says where it was measured.
"""

import csv
import os
import platform

import numpy as np


def cpu_name():
    """Return the CPU's model name (Linux's /proc/cpuinfo), or the machine type."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            return next(line.split(':', 1)[1].strip() for line in stream
                        if line.startswith('model name'))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def machine_description():
    """Return a one-line description of this machine and its solver stack."""
    import clarabel
    import cvxpy
    return (f'{cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}, '
            f'cvxpy {cvxpy.__version__}, Clarabel {clarabel.__version__}, '
            f'numpy {np.__version__}')


def write_csv(path, rows):
    """Write rows (dicts) as CSV with the union of their keys as columns."""
    columns = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def publish(output_dir, name, markdown, rows=None, machine=None):
    """
    Write ``name.md`` (headed by the machine) and, given rows, ``name.csv``; print the report.

    Returns the report's text.
    """
    os.makedirs(output_dir, exist_ok=True)
    if rows is not None:
        write_csv(os.path.join(output_dir, f'{name}.csv'), rows)
    text = f'Measured on {machine or machine_description()}.\n\n{markdown}'
    with open(os.path.join(output_dir, f'{name}.md'), 'w', encoding='utf-8') as stream:
        stream.write(text)
    print(text)
    return text


def ms(seconds):
    """Return seconds as milliseconds to three significant figures."""
    return f'{1e3 * seconds:.3g}'


def progress(message):
    """Print a progress line to stderr."""
    import sys
    print(f'[benchmark] {message}', file=sys.stderr, flush=True)

"""Shared test set-up: one BLAS thread, DDS kept on this machine, one rclpy Context per test."""

import os
import random
import threading

from helpers import WAIT
import pytest
from threadpoolctl import threadpool_limits

# One BLAS thread, as the executables run (scope_ros/ros/blas.py): the suite shares a loaded
# machine's cores. The library is already loaded here, so its setting is changed; the
# environment carries the same to the subprocesses.
threadpool_limits(limits=1, user_api='blas')
for _name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_name, '1')
# DDS discovery stays on loopback, and the suite gets a domain of its own so that a demo or
# another suite running on the machine does not talk to the nodes under test.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random().randint(10, 100)))


def pytest_report_header(config):
    """Say which CPU code paths numpy and OpenBLAS run (make test-portable pins them down)."""
    import numpy
    from scope_ros.tools.report import cpu_name
    from threadpoolctl import threadpool_info
    features = numpy._core._multiarray_umath.__cpu_features__
    dispatch = [name for name in ('X86_V3', 'X86_V4', 'AVX512_ICL', 'AVX512_SPR')
                if features.get(name)]
    disabled = os.environ.get('NPY_DISABLE_CPU_FEATURES', '')
    kernels = sorted({info.get('architecture', '?') for info in threadpool_info()
                      if info.get('user_api') == 'blas'})
    return (f'cpu: {cpu_name()}; numpy dispatch available '
            f'{" ".join(dispatch) or "baseline only"}, disabled "{disabled}"; OpenBLAS kernels '
            f'{", ".join(kernels)}')


class Ros:
    """Nodes of one test, spun by one executor on a thread, in the test's own Context."""

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        # Spin in slices so that close() can stop the loop before shutting the executor down:
        # shutdown() while another thread spins races rclpy's own guard condition.
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def add(self, node):
        """Spin ``node`` (created with ``context=ros.context``) and return it."""
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name):
        """Create, spin and return a plain helper node."""
        from rclpy.node import Node
        return self.add(Node(name, context=self.context))

    def close(self):
        """Stop spinning, destroy the nodes and shut the context down."""
        self._stop.set()
        self._thread.join(timeout=WAIT)
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros():
    """Yield a :class:`Ros` harness, closed after the test."""
    harness = Ros()
    try:
        yield harness
    finally:
        harness.close()

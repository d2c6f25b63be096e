"""
The package's executables as processes, and an in-process ROS client beside them.

The demo and the latency benchmark start the installed planner and mock gripper as separate
processes (found as ``ros2 run`` finds them, through the ament index), talk to them over DDS
from nodes spun in this process, and stop everything in order: Ctrl-C to the processes (killed
if they do not exit), then the executors, the nodes and the context.
"""

import os
import signal
import subprocess
import threading

from ament_index_python.packages import get_package_prefix, get_package_share_directory

PACKAGE = 'scope_ros'

STOP_WAIT = 10.0
"""Seconds a process may take to exit after Ctrl-C before it is killed."""


def executable(name):
    """Return the path of an installed executable, as ``ros2 run scope_ros NAME`` finds it."""
    return os.path.join(get_package_prefix(PACKAGE), 'lib', PACKAGE, name)


def config_file(name):
    """Return the path of an installed config file in share/scope_ros/config."""
    return os.path.join(get_package_share_directory(PACKAGE), 'config', name)


class Processes:
    """
    Installed executables started as processes, stopped together.

    Parameters
    ----------
    log_dir : str, optional
        Where each process's output goes (``NAME.log``); discarded when None.

    """

    def __init__(self, log_dir=None):
        self.log_dir = log_dir
        self._running = []

    def start(self, name, arguments=()):
        """Start the installed executable ``name`` with ``arguments``; return its Popen."""
        log = (subprocess.DEVNULL if self.log_dir is None
               else open(os.path.join(self.log_dir, f'{name}.log'), 'w', encoding='utf-8'))
        process = subprocess.Popen([executable(name), *arguments], stdout=log,
                                   stderr=subprocess.STDOUT)
        self._running.append((process, log))
        return process

    def stop(self):
        """Send every process Ctrl-C, wait for it (kill it after STOP_WAIT s), close its log."""
        for process, _ in self._running:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process, log in self._running:
            try:
                process.wait(timeout=STOP_WAIT)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            if log is not subprocess.DEVNULL:
                log.close()
        self._running = []

    def __enter__(self):
        """Return the processes, to be stopped on leaving."""
        return self

    def __exit__(self, *exc_info):
        """Stop every process."""
        self.stop()


class Client:
    """
    Nodes of this process, each spun by an executor of its own on a thread, in their own Context.

    Build the nodes with ``client.context``, :meth:`spin` each, and :meth:`close` (or leave the
    ``with`` block) to stop them in order.
    """

    def __init__(self):
        import rclpy
        from rclpy.context import Context
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self._spun = []

    def spin(self, node):
        """Spin ``node`` on an executor and thread of its own; return it."""
        from rclpy.executors import SingleThreadedExecutor
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        self._spun.append((node, executor, thread))
        return node

    def close(self):
        """Shut the executors down, destroy the nodes and shut the context down."""
        for _, executor, thread in self._spun:
            executor.shutdown()
            thread.join()
        for node, _, _ in reversed(self._spun):
            node.destroy_node()
        self._spun = []
        self._rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        """Return the client, to be closed on leaving."""
        return self

    def __exit__(self, *exc_info):
        """Close the client."""
        self.close()

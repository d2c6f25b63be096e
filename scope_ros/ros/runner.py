"""Running one node as an executable: one BLAS thread, init, spin until shut down, clean up."""

import sys

import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from scope_ros.ros.blas import limit_blas_threads

SWITCH_INTERVAL = 2e-4
"""Seconds a thread runs before another may take the interpreter (Python's default: 5e-3)."""


def run(node_class, args=None):
    """
    Create ``node_class()``, spin it until Ctrl-C or shutdown; return the exit code.

    A node refused at start-up (e.g. an invalid value in a params file) exits with 1 and the
    reason on stderr instead of a traceback.
    """
    limit_blas_threads()
    # The executor hands a request to the solver thread and the plan back: with Python's
    # default 5 ms switch interval each hand-over can wait that long for the interpreter.
    sys.setswitchinterval(SWITCH_INTERVAL)
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (InvalidParameterValueException, ValueError) as error:
        print(f'{node_class.__name__}: {error}', file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0

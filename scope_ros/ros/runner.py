"""
Running one node as an executable: one BLAS thread, init, spin until shut down, clean up.

Start-up and shutdown are part of the interface: a node that cannot start (a params file that
does not parse or is not there, a parameter of the wrong type or out of its range) exits with 1
and one line saying why, and Ctrl-C exits 0 at once, also during a long solve (the solver
thread is given a moment to finish, then left: the process ends without tearing down what it
holds), and a second Ctrl-C exits without a traceback.
"""

import os
import re
import signal
import sys

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from scope_ros.core.blas import limit_blas_threads

SWITCH_INTERVAL = 2e-4
"""Seconds a thread runs before another may take the interpreter (Python's default: 5e-3)."""

SHUTDOWN_WAIT = 1.0
"""Seconds the executor may take to finish a callback when shut down."""

START_ERRORS = (InvalidParameterTypeException, InvalidParameterValueException, ValueError)
"""What a node raises when its parameters cannot be used."""


def _one_line(error):
    """Return an error as one line, without rcl's source locations."""
    text = ' '.join(str(error).split())
    return re.sub(r',? at /\S+:\d+', '', text).replace('failed to initialize rcl: ', '')


def _exit_now(code):
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run(node_class, args=None, executor_class=SingleThreadedExecutor):
    """
    Create ``node_class()``, spin it until Ctrl-C or shutdown; end the process with its code.

    The code is 1, with the reason on one line of stderr, when the node cannot start (and is
    returned when rclpy itself cannot start); 0 otherwise. ``executor_class()`` spins it: the
    package's nodes keep rclpy's SingleThreadedExecutor (its EventsExecutor, measured by
    ``benchmark --ros-latency``, takes no guard condition and no Ctrl-C in this rclpy).
    """
    limit_blas_threads()
    # The executor hands a request to the solver thread and the plan back: with Python's
    # default 5 ms switch interval each hand-over can wait that long for the interpreter.
    sys.setswitchinterval(SWITCH_INTERVAL)
    name = node_class.__name__
    try:
        rclpy.init(args=args)
    except RuntimeError as error:       # rcl's RCLError: a params file it cannot read
        print(f'{name}: cannot start: {_one_line(error)}', file=sys.stderr)
        return 1
    node, executor, interrupted, code = None, None, False, 0
    try:
        try:
            node = node_class()
        except START_ERRORS as error:
            print(f'{name}: cannot start: {_one_line(error)}', file=sys.stderr)
            code = 1
        else:
            # An executor of our own, shut down below before the context. With rclpy.spin's
            # global one, a SIGINT guard condition left to the garbage collector after Ctrl-C
            # crashed the process in its destructor (-11 in about one of ten runs of the
            # installed tests; faulthandler: rclpy/signals.py, SignalHandlerGuardCondition).
            executor = executor_class()
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    except Exception:  # noqa: B902 - sorted below: the shutdown's, or a bug's
        if rclpy.ok():
            raise                       # a bug: its traceback is the report
        # Ctrl-C caught a callback publishing: rclpy's signal handler shut the context down
        # under it, and the publish failed ("publisher's context is invalid"). That is the
        # shutdown, not an error (it printed a traceback in 43 of 60 Ctrl-Cs after a
        # N = T = 400 scope plan, benchmark --shutdown).
        interrupted = True
    finally:
        if interrupted:
            # A second Ctrl-C while shutting down ends the process there, quietly.
            signal.signal(signal.SIGINT, lambda *_: _exit_now(0))
        if executor is not None:
            executor.shutdown(timeout_sec=SHUTDOWN_WAIT)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    # Everything is shut down: the process ends here, without the interpreter's teardown, so
    # that a solve still running is left rather than waited for, and no destructor runs
    # under it.
    _exit_now(code)

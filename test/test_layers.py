"""
The layers by folder, measured: what importing each one loads, in a fresh interpreter.

Dependency direction: tools -> ros -> {baseline, physical, sim} -> rod -> core, never back.
Every module
of a layer is imported; a layer may load its own and lower layers only, and the libraries
its row allows.
"""

import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LAYERS = ('core', 'rod', 'baseline', 'physical', 'sim', 'ros', 'tools')
BELOW = {
    'core': (),
    'rod': ('core',),
    'baseline': ('core', 'rod'),
    'physical': ('core', 'rod'),
    'sim': ('core', 'rod'),
    'ros': ('core', 'rod', 'baseline', 'physical', 'sim'),
    'tools': ('core', 'rod', 'baseline', 'physical', 'sim', 'ros'),
}
MESSAGES = ('std_msgs', 'geometry_msgs', 'nav_msgs', 'trajectory_msgs', 'visualization_msgs',
            'diagnostic_msgs', 'sensor_msgs', 'builtin_interfaces', 'rcl_interfaces')
FORBIDDEN = {
    'core': ('rclpy', 'matplotlib') + MESSAGES,
    'rod': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'baseline': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'physical': ('rclpy', 'matplotlib') + MESSAGES,
    'sim': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'ros': ('matplotlib',),
    'tools': (),
}

LOADER = """
import importlib, json, pkgutil, sys
package = importlib.import_module(sys.argv[1])
names = [sys.argv[1]]
if len(sys.argv) < 3:
    names += [m.name for m in pkgutil.iter_modules(package.__path__, sys.argv[1] + '.')]
for name in names:
    importlib.import_module(name)
print(json.dumps(sorted(sys.modules)))
"""


def loaded(module, whole_layer=True):
    """
    Import a module (and every module of its package) in a fresh interpreter.

    Returns the top-level names of what got loaded, and the scope_ros layers among them.
    """
    command = [sys.executable, '-c', LOADER, module] + ([] if whole_layer else ['alone'])
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    modules = json.loads(done.stdout.strip().splitlines()[-1])
    tops = {name.split('.')[0] for name in modules}
    layers = {name.split('.')[1] for name in modules
              if name.startswith('scope_ros.') and name.count('.') >= 1}
    return tops, layers


@pytest.mark.parametrize('layer', LAYERS)
def test_a_layer_loads_only_what_its_row_allows(layer):
    tops, layers = loaded(f'scope_ros.{layer}')
    assert not tops & set(FORBIDDEN[layer]), (
        f'scope_ros.{layer} loads {sorted(tops & set(FORBIDDEN[layer]))}')
    above = layers - {layer} - set(BELOW[layer])
    assert not above, f'scope_ros.{layer} loads the layers above it: {sorted(above)}'


def test_the_plan_worker_is_plain_python():
    tops, layers = loaded('scope_ros.ros.worker', whole_layer=False)
    assert 'rclpy' not in tops and not tops & set(MESSAGES), sorted(tops & {'rclpy'})
    assert layers <= {'core', 'ros'}


def test_the_core_loads_no_solver_until_a_plan_needs_one():
    tops, _ = loaded('scope_ros.core', whole_layer=False)
    assert not tops & {'cvxpy', 'clarabel'}, 'the closed form needs neither'

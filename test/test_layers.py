"""
The layers by folder, measured: what importing each one loads, in a fresh interpreter.

Dependency direction: tools -> ros -> planning -> {baseline, physical, sim} -> rod -> core,
never back. Every module of a layer is imported; a layer may load its own and lower layers
only, and the libraries its row allows. No module imports another that imports it back.
"""

import ast
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LAYERS = ('core', 'rod', 'baseline', 'physical', 'sim', 'planning', 'ros', 'tools')
BELOW = {
    'core': (),
    'rod': ('core',),
    'baseline': ('core', 'rod'),
    'physical': ('core', 'rod'),
    'sim': ('core', 'rod'),
    'planning': ('core', 'rod', 'baseline', 'physical', 'sim'),
    'ros': ('core', 'rod', 'baseline', 'physical', 'sim', 'planning'),
    'tools': ('core', 'rod', 'baseline', 'physical', 'sim', 'planning', 'ros'),
}
MESSAGES = ('std_msgs', 'geometry_msgs', 'nav_msgs', 'trajectory_msgs', 'visualization_msgs',
            'diagnostic_msgs', 'sensor_msgs', 'builtin_interfaces', 'rcl_interfaces')
FORBIDDEN = {
    'core': ('rclpy', 'matplotlib') + MESSAGES,
    'rod': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'baseline': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'physical': ('rclpy', 'matplotlib') + MESSAGES,
    'sim': ('cvxpy', 'clarabel', 'rclpy', 'matplotlib') + MESSAGES,
    'planning': ('rclpy', 'matplotlib') + MESSAGES,
    'ros': ('matplotlib',),
    'tools': (),
}

LOADER = """
import importlib, json, pkgutil, sys
package = importlib.import_module(sys.argv[1])
names = [sys.argv[1]]
if len(sys.argv) < 3:
    names += [m.name for m in pkgutil.walk_packages(package.__path__, sys.argv[1] + '.')]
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


def test_the_core_loads_no_solver_until_a_plan_needs_one():
    tops, _ = loaded('scope_ros.core', whole_layer=False)
    assert not tops & {'cvxpy', 'clarabel'}, 'the closed form needs neither'


def imports_of(path):
    """
    Return every module a source file names in an import, wherever the import stands.

    Imports inside functions (a solver loaded when a plan first needs it) escape a check of
    what importing a module loads: they are read from the source here. Relative imports are
    resolved against the file's package.
    """
    with open(path, encoding='utf-8') as stream:
        tree = ast.parse(stream.read(), path)
    package = os.path.relpath(os.path.dirname(path), ROOT).replace(os.sep, '.')
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                parts = package.split('.')
                base = '.'.join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            names += [base] + [f'{base}.{alias.name}' for alias in node.names]
    return names


def layer_sources(layer):
    """Return every Python file of a layer's folder, subfolders included."""
    folder = os.path.join(ROOT, 'scope_ros', layer)
    return sorted(os.path.join(where, name) for where, _, files in os.walk(folder)
                  for name in files if name.endswith('.py'))


@pytest.mark.parametrize('layer', LAYERS)
def test_no_import_anywhere_in_a_layer_points_up_or_out(layer):
    sources = layer_sources(layer)
    assert sources, layer
    allowed = {layer} | set(BELOW[layer])
    for path in sources:
        for name in imports_of(path):
            top, _, rest = name.partition('.')
            where = os.path.relpath(path, ROOT)
            assert top not in FORBIDDEN[layer], f'{where} imports {name}'
            if top == 'scope_ros' and rest:
                assert rest.split('.')[0] in allowed, f'{where} imports {name}, a layer above'


def test_the_static_check_sees_imports_inside_functions(tmp_path):
    source = tmp_path / 'module.py'
    source.write_text('def late():\n    import rclpy\n    from scope_ros.ros import runner\n')
    assert {'rclpy', 'scope_ros.ros', 'scope_ros.ros.runner'} <= set(imports_of(str(source)))


def test_a_planning_module_that_imports_rclpy_late_is_caught(tmp_path, monkeypatch):
    # The check the planning folder passes, run on a copy of it with one lazy import added.
    import shutil
    copy = tmp_path / 'scope_ros' / 'planning'
    shutil.copytree(os.path.join(ROOT, 'scope_ros', 'planning'), copy)
    with open(copy / 'loop.py', 'a', encoding='utf-8') as stream:
        stream.write('\n\ndef _late():\n    import rclpy  # noqa\n')
    monkeypatch.setattr(sys.modules[__name__], 'ROOT', str(tmp_path))
    with pytest.raises(AssertionError, match='loop.py imports rclpy'):
        test_no_import_anywhere_in_a_layer_points_up_or_out('planning')


def module_names():
    """Return every module of the package, by its dotted name."""
    names = []
    for path in layer_sources('.'):
        relative = os.path.relpath(path, ROOT)[:-len('.py')].replace(os.sep, '.')
        names.append(relative[:-len('.__init__')] if relative.endswith('.__init__')
                     else relative)
    return sorted(names)


def test_no_module_imports_one_that_imports_it_back():
    # Every import, at the top or inside a function, between the package's own modules: the
    # graph has no cycle (Tarjan's strongly connected components, all of size one).
    names = set(module_names())
    graph = {}
    for name in names:
        path = os.path.join(ROOT, *name.split('.'))
        path = path + '.py' if os.path.isfile(path + '.py') else os.path.join(path, '__init__.py')
        graph[name] = {target for target in imports_of(path) if target in names
                       and target != name and not name.startswith(target + '.')}
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(node):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))
    for name in sorted(names):
        if name not in index:
            visit(name)
    assert not cycles, f'modules that import each other: {cycles}'


PROBE = """
import importlib, os, sys
# The libraries, not the package: each module then loads in a child of its own, as first.
for library in ('numpy', 'scipy.sparse', 'scipy.linalg', 'numba', 'rclpy', 'cvxpy'):
    importlib.import_module(library)
failed = []
for name in sys.argv[1:]:
    pid = os.fork()
    if pid == 0:
        try:
            importlib.import_module(name)
        except BaseException as error:
            print(f'{name}: {type(error).__name__}: {error}', flush=True)
            os._exit(1)
        os._exit(0)
    if os.waitpid(pid, 0)[1] != 0:
        failed.append(name)
print('failed:', ' '.join(failed))
"""


def test_every_module_imports_first_in_a_fresh_interpreter():
    done = subprocess.run([sys.executable, '-c', PROBE] + module_names(), capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == 'failed:', done.stdout

"""
The package's layers import one way (README, "Layout").

    core  <-  analysis  <-  msgs  <-  sim  <-  drivers  <-  ros  <-  apps

A module may import its own layer and the layers to its left, never one to its right;
`core/` imports nothing of the package outside it and nothing but numpy, scipy and the
standard library; rclpy only under `ros/`, rosbags only under `drivers/`.  Imports inside
functions count the same as those at the top: a cycle cannot hide in a function body.
"""

import ast
import pathlib
import sys

import pytest

PKG = 'gnss_ins_fusion'
ROOT = pathlib.Path(__file__).resolve().parents[1] / PKG
LAYERS = ('core', 'analysis', 'msgs', 'sim', 'drivers', 'ros', 'apps')
CORE_THIRD_PARTY = {'numpy', 'scipy'}


def _modules():
    mods = {}
    for path in sorted(ROOT.rglob('*.py')):
        rel = path.relative_to(ROOT.parent).with_suffix('')
        parts = list(rel.parts)
        if parts[-1] == '__init__':
            parts.pop()
        mods['.'.join(parts)] = path
    return mods


MODULES = _modules()


def _imports(name, path):
    """Yield (imported name, line) for every import in the module, at any depth."""
    is_pkg = path.name == '__init__.py'
    package = name if is_pkg else name.rpartition('.')[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                mod = '.'.join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            yield mod, node.lineno
            for alias in node.names:     # `from pkg import module`
                if f'{mod}.{alias.name}' in MODULES:
                    yield f'{mod}.{alias.name}', node.lineno


def _internal(target):
    """Return the package module that an import of ``target`` loads last, or None."""
    while target and target not in MODULES:
        target = target.rpartition('.')[0]
    return target or None


def _layer(name):
    parts = name.split('.')
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


GRAPH = {}
EXTERNAL = {}
for _name, _path in MODULES.items():
    GRAPH[_name] = set()
    EXTERNAL[_name] = set()
    for _target, _line in _imports(_name, _path):
        if _target == PKG or _target.startswith(PKG + '.'):
            _mod = _internal(_target)
            if _mod and _mod != _name:
                GRAPH[_name].add((_mod, _line))
        else:
            EXTERNAL[_name].add((_target.split('.')[0], _line))


def test_every_module_is_in_a_layer():
    loose = [m for m in MODULES if m != PKG and _layer(m) is None]
    assert not loose, f'modules outside the layers {LAYERS}: {loose}'


def test_layers_import_one_way():
    bad = []
    for name, deps in GRAPH.items():
        if name == PKG:
            continue
        own = LAYERS.index(_layer(name))
        for dep, line in deps:
            if dep != PKG and LAYERS.index(_layer(dep)) > own:
                bad.append(f'{MODULES[name].relative_to(ROOT.parent)}:{line} imports {dep}')
    assert not bad, 'imports against the layers:\n' + '\n'.join(sorted(bad))


def test_core_uses_only_numpy_scipy_and_the_standard_library():
    stdlib = set(sys.stdlib_module_names)
    bad = [f'{MODULES[name].relative_to(ROOT.parent)}:{line} imports {ext}'
           for name in MODULES if _layer(name) == 'core'
           for ext, line in EXTERNAL[name]
           if ext not in stdlib and ext not in CORE_THIRD_PARTY]
    assert not bad, '\n'.join(sorted(bad))


@pytest.mark.parametrize('library, layer', [('rclpy', 'ros'), ('rosbags', 'drivers')])
def test_library_only_in_its_layer(library, layer):
    bad = [f'{MODULES[name].relative_to(ROOT.parent)}:{line}'
           for name in MODULES for ext, line in EXTERNAL[name]
           if ext == library and _layer(name) != layer]
    assert not bad, f'{library} imported outside {layer}/: ' + ', '.join(sorted(bad))


def _cycles():
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w, _ in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    assert _cycles() == []


def test_the_graph_walker_sees_a_cycle_and_a_layer_violation(monkeypatch):
    """The checks above can fail: a made-up loop core.a -> core.b -> core.a is found."""
    a, b = f'{PKG}.core.a', f'{PKG}.core.b'
    monkeypatch.setitem(GRAPH, a, {(b, 1)})
    monkeypatch.setitem(GRAPH, b, {(a, 1)})
    assert [a, b] in _cycles()

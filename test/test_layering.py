"""The layers as the imports run (docs/architecture.md): an AST scan of every module of ringgyro_ros.

- the C kernel's wrapper (``kernel/``) and the physics (``physics/``) import nothing from the ROS
  (``ros/``), bag (``bag/``), Monte Carlo (``mc/``), analysis (``analysis/``) or CLI (``cli/``)
  layers (nor the wrapper from the physics);
- ``bag/``, ``mc/`` and ``analysis/`` import nothing from ``ros/`` or ``cli/``;
- only ``ros/`` imports rclpy or a ROS message package, and the message builders
  (``formats/messages.py``: ROS messages from samples, and their (de)serialization, which the bag tools and
  analyses use too) the message packages and rclpy's serialization;
- no two modules import each other, directly or through others.

Every import statement counts, at module level or inside a function (a deferred import is still a
dependency; it only moves the failure to run time). A failure lists every offending edge, one a line,
as ``importer -> imported (file:line)``.
"""
from __future__ import annotations

import ast
import dataclasses
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = 'ringgyro_ros'

ROS_PACKAGES = frozenset({
    'rclpy', 'rosidl_runtime_py', 'rosbag2_py',
    'builtin_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
    'rcl_interfaces', 'nav_msgs', 'ringgyro_msgs',
})
"""Top-level packages that are ROS's client side: the client library, its serialization and the message
packages. (ament_index_python, a lookup in the install tree that ``bag/`` uses to find the .msg files for
its own type store, is not among them.)"""

FORBIDDEN = {
    'kernel': ('physics', 'ros', 'bag', 'mc', 'analysis', 'cli'),
    'physics': ('ros', 'bag', 'mc', 'analysis', 'cli'),
    'bag': ('ros', 'cli'),
    'mc': ('ros', 'cli'),
    'analysis': ('ros', 'cli'),
}
"""Layer (the first package below ringgyro_ros) -> the layers it must not import."""

ROS_LAYER = 'ros'
"""The one layer that may import ROS_PACKAGES."""

MESSAGE_BUILDERS = 'ringgyro_ros.formats.messages'


def top(name: str) -> str:
    return name.split('.')[0]


def builders_may_import(name: str) -> bool:
    """The message builders may import the message packages and rclpy's serialization, not the client."""
    return name == 'rclpy.serialization' or top(name) in ROS_PACKAGES - {'rclpy', 'rosbag2_py'}


@dataclasses.dataclass(frozen=True)
class Edge:
    importer: str
    imported: str
    file: str
    line: int

    def __str__(self) -> str:
        return f'{self.importer} -> {self.imported} ({self.file}:{self.line})'


def module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def modules() -> dict:
    """{module name: path} of every module of the package."""
    return {module_name(p): p for p in sorted((ROOT / PACKAGE).rglob('*.py'))}


def layer(module: str) -> str:
    """The first package below ringgyro_ros ('physics', 'ros', ...), or the top-level module's name."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def _resolve(name: str, known) -> str:
    """The longest prefix of ``name`` that is a module of the package."""
    parts = name.split('.')
    while parts and '.'.join(parts) not in known:
        parts.pop()
    return '.'.join(parts)


def imports(module: str, path: pathlib.Path, known) -> tuple:
    """(edges to modules of the package, edges to other top-level packages) of one module."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == '__init__.py'
    base = module.split('.') if is_package else module.split('.')[:-1]
    inner, outer = [], []
    rel = str(path.relative_to(ROOT))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[:len(base) - node.level + 1]
                prefix = '.'.join(anchor + ([node.module] if node.module else []))
            else:
                prefix = node.module
            # "from X import y" imports the module X.y where there is one, else names of X
            names = [f'{prefix}.{a.name}' if f'{prefix}.{a.name}' in known else prefix for a in node.names]
        else:
            continue
        for name in names:
            if name == PACKAGE or name.startswith(PACKAGE + '.'):
                target = _resolve(name, known)
                if target and target != module:
                    inner.append(Edge(module, target, rel, node.lineno))
            else:
                outer.append(Edge(module, name, rel, node.lineno))
    return inner, outer


@pytest.fixture(scope='module')
def graph():
    known = modules()
    inner, outer = [], []
    for module, path in known.items():
        i, o = imports(module, path, known)
        inner += i
        outer += o
    return known, inner, outer


def report(title: str, edges) -> str:
    lines = sorted({str(e) for e in edges})
    return f'{title}: {len(lines)} edge(s)\n  ' + '\n  '.join(lines)


def test_the_scan_sees_the_package(graph):
    """The scan is not vacuous: it finds the layers and the imports known to exist."""
    known, inner, outer = graph
    assert {layer(m) for m in known} >= {'physics', 'ros', 'bag', 'mc', 'analysis', 'cli', 'kernel'}
    pairs = {(e.importer, e.imported) for e in inner}
    assert ('ringgyro_ros.physics.carrier', 'ringgyro_ros.kernel') in pairs
    assert ('ringgyro_ros.physics.carrier', 'ringgyro_ros.physics.inputs') in pairs
    assert any(top(e.imported) == 'rclpy' and layer(e.importer) == ROS_LAYER for e in outer)


@pytest.mark.parametrize('importer', sorted(FORBIDDEN))
def test_a_layer_imports_nothing_above_it(graph, importer):
    _, inner, _ = graph
    bad = [e for e in inner if layer(e.importer) == importer and layer(e.imported) in FORBIDDEN[importer]]
    assert not bad, report(f'{importer}/ imports from {", ".join(FORBIDDEN[importer])}', bad)


def test_only_the_ros_layer_imports_ros(graph):
    _, _, outer = graph
    bad = [e for e in outer if top(e.imported) in ROS_PACKAGES and layer(e.importer) != ROS_LAYER
           and not (e.importer == MESSAGE_BUILDERS and builders_may_import(e.imported))]
    assert not bad, report(f'ROS packages imported outside {ROS_LAYER}/', bad)


def _cycles(nodes, edges) -> list:
    """The strongly connected components of more than one module (Tarjan), each a sorted list."""
    succ = {n: sorted({e.imported for e in edges if e.importer == n}) for n in nodes}
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in succ[v]:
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

    for n in nodes:
        if n not in index:
            visit(n)
    return sorted(out)


def test_the_cycle_finder_finds_a_cycle():
    """The cycle check can fail: a two-module and a three-module cycle are found, a chain is not."""
    e = [Edge('a', 'b', 'a.py', 1), Edge('b', 'a', 'b.py', 1), Edge('c', 'd', 'c.py', 1),
         Edge('d', 'e', 'd.py', 1), Edge('e', 'c', 'e.py', 1), Edge('f', 'a', 'f.py', 1)]
    assert _cycles('abcdef', e) == [['a', 'b'], ['c', 'd', 'e']]
    assert _cycles('abc', [Edge('a', 'b', 'a.py', 1), Edge('b', 'c', 'b.py', 1)]) == []


def test_no_import_cycles(graph):
    known, inner, _ = graph
    cycles = _cycles(sorted(known), inner)
    lines = []
    for comp in cycles:
        members = set(comp)
        lines.append(report(' <-> '.join(comp), [e for e in inner if e.importer in members
                                                   and e.imported in members]))
    assert not cycles, f'{len(cycles)} import cycle(s)\n' + '\n'.join(lines)


MAX_MODULE_LINES = 700
"""No source module of the package (Python or C, tests aside) is longer than this (issue 21: one job per file)."""


def test_no_source_module_is_over_700_lines():
    sources = [p for p in (ROOT / PACKAGE).rglob('*') if p.suffix in ('.py', '.c', '.h')]
    assert len(sources) > 50                              # the scan sees the package
    long = sorted(f'{p.relative_to(ROOT)}: {n} lines' for p in sources
                  if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES)
    assert not long, '\n'.join(long)

"""The layers as the imports run (every import, at module level or inside a function): the physics below
the front ends, bag/ and mc/ and analysis/ below ros/, the input rules and the message builders below the
node and the bag converter, and no import cycle between modules."""
import ast
import pathlib

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'ringgyro_ros'
NAME = 'ringgyro_ros'


def module_name(path: pathlib.Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports():
    """{module: {ringgyro_ros module it imports}} over every source file."""
    modules = {module_name(p): p for p in PACKAGE.rglob('*.py')}
    out = {}
    for name, path in modules.items():
        package = name if path.name == '__init__.py' else name.rpartition('.')[0]
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package.split('.')
                base = base[:len(base) - node.level + 1] if node.level else []
                root = '.'.join([*base, node.module] if node.module else base)
                targets = [root] + [f'{root}.{a.name}' for a in node.names]
            else:
                continue
            found |= {t for t in targets if t in modules}
        out[name] = found - {name}
    return out


def layer(module: str) -> str:
    """The sub-package a module is in ('' for the top level)."""
    parts = module.split('.')
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and (PACKAGE / parts[1]).is_dir()) else ''


FORBIDDEN = {
    'physics': {'ros', 'bag', 'mc', 'analysis', 'cli', 'session', 'formats', 'parameters'},
    'kernel': {'ros', 'bag', 'mc', 'analysis', 'cli', 'session', 'formats', 'physics', 'parameters'},
    'session': {'ros', 'bag', 'mc', 'analysis', 'cli'},
    'formats': {'ros', 'bag', 'mc', 'analysis', 'cli', 'session'},
    'files': {'ros', 'bag', 'mc', 'analysis', 'cli', 'session', 'formats', 'physics', 'parameters'},
    'bag': {'ros', 'cli', 'mc', 'analysis'},
    'mc': {'ros', 'cli'},
    'analysis': {'ros', 'cli'},
}
"""What each layer may not import (the layers above it)."""


def test_no_layer_imports_one_above_it():
    wrong = sorted(f'{m} imports {t}' for m, targets in imports().items() for t in targets
                   if layer(t) in FORBIDDEN.get(layer(m), ()))
    assert not wrong, '\n'.join(wrong)


def strongly_connected(graph):
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    cycles = strongly_connected(imports())
    assert not cycles, '\n'.join(' <-> '.join(c) for c in cycles)

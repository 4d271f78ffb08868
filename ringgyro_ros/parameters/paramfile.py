"""ROS 2 parameters files and ``-p`` values, read as rcl reads them.

The node's parameters file is parsed by rcl (``rcl_yaml_param_parser``) and applied by rclpy;
the offline tools read the same file here, by the same rules, so that one file gives one
verdict everywhere. The rules, from ros2/rcl ``rcl_yaml_param_parser/src/parse.c`` and rclpy's
``_populate_node_parameters_from_rcl_params`` (Jazzy):

- A scalar's type comes from its text, not from a YAML schema, and tags are ignored. Unquoted,
  ``Y y yes Yes YES true True TRUE on On ON`` are true and ``N n no No NO false False FALSE off
  Off OFF`` false; then a whole integer as C's ``strtol(text, 0)`` reads it (``010`` is 8,
  ``0x10`` is 16), then a whole double as ``strtod`` reads it (``1e4``, ``.5``, ``inf``,
  ``0x1p3``, and ``.inf``/``.nan`` spelled as YAML does; an overflowing one stays a string);
  anything else is a string. A quoted scalar is always a string. An empty unquoted value is an
  error.
- A list holds scalars of one type: ``[x, y]`` mixes a string and a boolean, an error.
- YAML aliases are refused (rcl: "Will not support aliasing").
- Nested keys name the node (``ns: {node: ...}`` is ``ns/node``) until a key that begins with
  ``ros__parameters``; below it nested keys are joined with dots into parameter names.
- A section applies to a node whose fully qualified name matches its name, ``/*`` standing for
  one name token and ``/**`` for any number; sections apply in the order they first appear
  (a later one overrides an earlier one), a repeated section merges into the first.

Added here: the file is read only up to MAX_PARAMS_FILE_BYTES and nested at most MAX_DEPTH
levels, so ``/dev/zero``, a binary file or a 3000-deep document is one line of error. PyYAML is
imported where YAML is read, not with the module: it costs about 11 ms of a process start that
reads none. No ROS imports.
"""
from __future__ import annotations

import dataclasses
import re

from .. import files
from ..errors import ConfigError, FileError
from .registry import SPECS, did_you_mean

PARAMS_KEY = 'ros__parameters'
MAX_PARAMS_FILE_BYTES = 4 * 1024 * 1024
"""Largest parameters file read [bytes] (the shipped one is 3 kB)."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and lists accepted (node namespaces plus parameter namespaces)."""

_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_SPECIAL_FLOATS = {'.nan': float('nan'), '.NaN': float('nan'), '.NAN': float('nan'),
                   **{f'{sign}.{inf}': (-1.0 if sign == '-' else 1.0) * float('inf')
                      for sign in ('', '+', '-') for inf in ('inf', 'Inf', 'INF')}}
_SPACE = r'[ \t\n\v\f\r]*'
# patterns compiled on first use (re caches them): compiling them all costs about 1 ms of every start
_STRTOL = _SPACE + r'([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)'
_STRTOD_DEC = _SPACE + r'[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?'
_STRTOD_HEX = _SPACE + r'([+-]?)(0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?)'
_STRTOD_INF = r'(?i)' + _SPACE + r'([+-]?)(?:inf|infinity)'
_STRTOD_NAN = r'(?i)' + _SPACE + r'[+-]?nan(?:\([0-9A-Za-z_]*\))?'
_SMALLEST_NORMAL = 2.2250738585072014e-308
_INT64 = (-2**63, 2**63 - 1)
_NAME_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'

TYPE_NAMES = {bool: 'boolean', int: 'integer', float: 'double', str: 'string'}


def _strtol(text: str):
    m = re.fullmatch(_STRTOL, text)
    if m is None:
        return None
    sign, digits = m.groups()
    if digits[:2] in ('0x', '0X'):
        value = int(digits[2:], 16)
    elif digits.startswith('0'):
        value = int(digits, 8) if len(digits) > 1 else 0
    else:
        value = int(digits)
    value = -value if sign == '-' else value
    return value if _INT64[0] <= value <= _INT64[1] else None        # ERANGE: not an integer


def _strtod(text: str):
    if text in _SPECIAL_FLOATS:
        return _SPECIAL_FLOATS[text]
    if re.fullmatch(_STRTOD_NAN, text):
        return float('nan')
    m = re.fullmatch(_STRTOD_INF, text)
    if m:
        return float('-inf') if m.group(1) == '-' else float('inf')
    m = re.fullmatch(_STRTOD_HEX, text)
    if m:
        try:
            value = float.fromhex(m.group(2))
        except OverflowError:
            return None
        value = -value if m.group(1) == '-' else value
    elif re.fullmatch(_STRTOD_DEC, text):
        value = float(text)
        mantissa = re.split('[eE]', text.strip())[0]
        if value == 0.0 and re.search('[1-9]', mantissa):
            return None                                             # underflow: ERANGE
    else:
        return None
    if value in (float('inf'), float('-inf')) or 0.0 < abs(value) < _SMALLEST_NORMAL:
        return None                                                 # overflow, or underflow: ERANGE
    return value


def scalar_value(text: str, quoted: bool):
    """The value rcl gives a scalar (module docstring): bool, int, float or str."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    value = _strtol(text)
    if value is not None:
        return value
    value = _strtod(text)
    return text if value is None else value


@dataclasses.dataclass
class Section:
    """One node section of a parameters file: its name as rcl forms it (with a leading ``/``),
    the flat parameters and the line each was set on."""

    name: str
    params: dict = dataclasses.field(default_factory=dict)
    lines: dict = dataclasses.field(default_factory=dict)

    @property
    def wildcard(self) -> bool:
        """True for a section that names no node exactly (``/**``, ``/*``, ``/**/ring_gyro``)."""
        return '*' in self.name

    def applies_to(self, fqn: str) -> bool:
        """True if rclpy applies this section to the node named ``fqn`` (e.g. ``/ring_gyro``)."""
        # rclpy: the name with every "/*" replaced by "(/\w+)" as a regular expression, so "/**" is
        # "(/\w+)*"; node_name() has checked that the name holds nothing else a pattern could read
        return re.fullmatch(self.name.replace('/*', r'(/\w+)'), fqn, flags=re.ASCII) is not None


class _Reader:
    """Walks the YAML events of one document set as rcl's parser does."""

    ALIASES_REFUSED = 'are not allowed in ROS parameters (rcl refuses them)'

    def __init__(self, text: str, where: str):
        import yaml
        self.where = where
        self._events = yaml.parse(text, Loader=yaml.SafeLoader)
        self.depth = 0

    def fail(self, event, text: str):
        line = f' line {event.start_mark.line + 1}' if event is not None and event.start_mark else ''
        return ConfigError(f'{self.where}{line}: {text}')

    def next(self):
        import yaml
        try:
            event = next(self._events)
        except yaml.YAMLError as exc:
            msg = f'{self.where} is not valid YAML: {files.yaml_problem(exc)}'
            raise ConfigError(msg) from None
        if isinstance(event, yaml.AliasEvent):
            raise self.fail(event, f'YAML aliases (*{event.anchor}) {self.ALIASES_REFUSED}')
        if isinstance(event, yaml.CollectionStartEvent):
            self.depth += 1
            if self.depth > MAX_DEPTH:
                raise self.fail(event, f'nested deeper than {MAX_DEPTH} levels')
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            self.depth -= 1
        return event

    def key(self, event) -> str:
        import yaml
        if not isinstance(event, yaml.ScalarEvent):
            raise self.fail(event, 'a key must be a plain name, not a list or mapping')
        if not event.value:
            raise self.fail(event, 'empty key')
        return event.value

    # ---- values ----------------------------------------------------------------------
    def scalar(self, event, name: str):
        quoted = event.style in ("'", '"')
        if not quoted and event.value == '':
            raise self.fail(event, f'{name} has no value')
        return scalar_value(event.value, quoted)

    def value(self, event, name: str):
        """The parameter value starting at ``event`` (a scalar or a list of scalars)."""
        import yaml
        if isinstance(event, yaml.ScalarEvent):
            return self.scalar(event, name)
        if not isinstance(event, yaml.SequenceStartEvent):
            raise self.fail(event, f'{name}: a value must be a scalar or a list of scalars')
        items = []
        while True:
            item = self.next()
            if isinstance(item, yaml.SequenceEndEvent):
                break
            if not isinstance(item, yaml.ScalarEvent):
                raise self.fail(item, f'{name}: a list may hold only scalars')
            items.append(self.scalar(item, name))
        if not items:
            raise self.fail(event, f'{name}: an empty list has no type (rcl cannot read it)')
        kinds = {type(v) for v in items}
        if len(kinds) > 1:
            names = ' and '.join(sorted(TYPE_NAMES[k] for k in kinds))
            hint = ('; a bare y, n, yes, no, on or off is a boolean in ROS parameters: quote it ("y")'
                    if bool in kinds and str in kinds else '')
            raise self.fail(event, f'{name}: a list must hold values of one type, this one mixes {names}{hint}')
        return items

    # ---- structure -------------------------------------------------------------------
    def parameters(self, section: Section, prefix: str) -> None:
        """A mapping below ros__parameters (its MappingStart consumed)."""
        import yaml
        while True:
            event = self.next()
            if isinstance(event, yaml.MappingEndEvent):
                return
            key = self.key(event)
            name = f'{prefix}{key}'
            event = self.next()
            if isinstance(event, yaml.MappingStartEvent):
                self.parameters(section, name + '.')
            else:
                section.params[name] = self.value(event, name)
                section.lines[name] = event.start_mark.line + 1

    def nodes(self, tokens: list, sections: dict) -> None:
        """A mapping at the node-name level (its MappingStart consumed)."""
        import yaml
        while True:
            event = self.next()
            if isinstance(event, yaml.MappingEndEvent):
                return
            key = self.key(event)
            if key.startswith(PARAMS_KEY):
                if not tokens:
                    raise self.fail(event, f'{PARAMS_KEY} without a node name above it')
                name = self.node_name(tokens, event)
                section = sections.setdefault(name, Section(name))
                body = self.next()
                if not isinstance(body, yaml.MappingStartEvent):
                    raise self.fail(body, f'{key} of {name} must map parameter names to values')
                self.parameters(section, '')
            else:
                body = self.next()
                if not isinstance(body, yaml.MappingStartEvent):
                    raise self.fail(body, f'{key!r} holds a value outside {PARAMS_KEY} (a node section is '
                                          f'NODE: {{{PARAMS_KEY}: {{NAME: VALUE}}}})')
                self.nodes([*tokens, key], sections)

    def node_name(self, tokens: list, event) -> str:
        name = tokens[0]
        for token in tokens[1:]:
            name += token if name.endswith('/') else '/' + token
        name = name if name.startswith('/') else '/' + name
        if name == '/**':
            return name
        namespace, _, node = name.rpartition('/')
        ns_ok = namespace in ('', '/**') or all(re.fullmatch(_NAME_TOKEN, t) for t in namespace[1:].split('/'))
        if not ns_ok or not (node == '*' or re.fullmatch(_NAME_TOKEN, node)):
            raise self.fail(event, f'{name!r} is not a valid node name (names are letters, digits and _, with /** '
                                   'or * as wildcards)')
        return name

    def document_set(self) -> list[Section]:
        import yaml
        sections: dict = {}
        while True:
            event = self.next()
            if isinstance(event, yaml.StreamEndEvent):
                return list(sections.values())
            if isinstance(event, (yaml.StreamStartEvent, yaml.DocumentStartEvent, yaml.DocumentEndEvent)):
                continue
            if isinstance(event, yaml.MappingStartEvent):
                self.nodes([], sections)
            elif isinstance(event, yaml.ScalarEvent) and event.value == '' and event.style is None:
                continue                                                  # an empty document
            else:
                raise self.fail(event, f'must map node names to {PARAMS_KEY}')


def parse_params_text(text: str, where: str) -> list[Section]:
    """The node sections of parameters-file text, in rcl's order; ``where`` names the file in
    messages. ConfigError with the line on anything rcl would refuse."""
    return _Reader(text, where).document_set()


def read_params_file(path) -> list[Section]:
    """:func:`parse_params_text` of the file ``path``, read within MAX_PARAMS_FILE_BYTES."""
    try:
        text = files.read_text(path, 'parameters file', MAX_PARAMS_FILE_BYTES)
    except FileError as exc:
        raise ConfigError(str(exc)) from None
    return parse_params_text(text, f'parameters file {path}')


class _TreeReader(_Reader):
    """Any YAML document as plain data (mappings with scalar keys, lists, scalars typed by rcl's rules)."""

    ALIASES_REFUSED = 'are not accepted'

    def node(self, event, path: str):
        import yaml
        if isinstance(event, yaml.ScalarEvent):
            return self.scalar(event, path or 'the document')
        if isinstance(event, yaml.SequenceStartEvent):
            items = []
            while not isinstance(item := self.next(), yaml.SequenceEndEvent):
                items.append(self.node(item, f'{path}[{len(items)}]'))
            return items
        tree = {}
        while not isinstance(event := self.next(), yaml.MappingEndEvent):
            key = self.key(event)
            if key in tree:
                raise self.fail(event, f'{path + "." if path else ""}{key} is given twice')
            tree[key] = self.node(self.next(), f'{path + "." if path else ""}{key}')
        return tree

    def document(self):
        import yaml
        value = None
        while True:
            event = self.next()
            if isinstance(event, yaml.StreamEndEvent):
                return value
            if isinstance(event, (yaml.StreamStartEvent, yaml.DocumentStartEvent, yaml.DocumentEndEvent)):
                continue
            if value is not None:
                raise self.fail(event, 'holds more than one YAML document')
            value = self.node(event, '')


def read_yaml_tree(path, what: str, max_bytes: int = MAX_PARAMS_FILE_BYTES):
    """A YAML file (e.g. a ``ringgyro_mc`` spec) as plain data, read like a parameters file: within
    ``max_bytes``, no aliases, at most MAX_DEPTH levels, keys given once, scalars typed by rcl's rules
    (``1e-5`` is a number, as in a parameters file; a quoted scalar a string). ConfigError, one line."""
    try:
        text = files.read_text(path, what, max_bytes)
    except FileError as exc:
        raise ConfigError(str(exc)) from None
    return _TreeReader(text, f'{what} {path}').document()


_PLAIN = r"(?!\.\.\.)(?:[A-Za-z0-9_+.]|-(?=[0-9.]))[A-Za-z0-9_+.\-]*"
_QUOTED = r'"[ !#-\[\]-~]*"|' + r"'[ -&(-~]*'"
_ITEM = re.compile(f' *(?:({_PLAIN})|({_QUOTED})) *(,|\\])')
_ONE = re.compile(f'(?:({_PLAIN})|({_QUOTED}))')


def _simple_value(text: str):
    """The value of ``text`` as the YAML reader gives it, for the texts that need no YAML: one plain
    scalar of ``A-Za-z0-9_+.-``, one single- or double-quoted scalar of printable ASCII without
    escapes, or a flow list ``[...]`` of such scalars of one type. None for any other text, valid or
    not (the YAML reader then reads it and gives its verdict); test/test_start_path.py checks the two
    agree."""
    m = _ONE.fullmatch(text)
    if m:
        return scalar_value(m[1], False) if m[1] is not None else m[2][1:-1]
    if not text.startswith('[') or text == '[]':
        return None
    items, pos = [], 1
    while True:
        m = _ITEM.match(text, pos)
        if m is None:
            return None
        items.append(scalar_value(m[1], False) if m[1] is not None else m[2][1:-1])
        pos = m.end()
        if m[3] == ']':
            break
    if pos != len(text) or len({type(v) for v in items}) != 1:
        return None
    return items


def parse_value(text: str, name: str):
    """The value of ``-p NAME:=TEXT`` as rcl reads it (a scalar or a list of scalars); PyYAML is
    imported only for a text :func:`_simple_value` does not take."""
    value = _simple_value(text)
    if value is not None:
        return value
    import yaml
    reader = _Reader(text, f'-p {name}')
    value = None
    while True:
        event = reader.next()
        if isinstance(event, yaml.StreamEndEvent):
            break
        if isinstance(event, (yaml.StreamStartEvent, yaml.DocumentStartEvent, yaml.DocumentEndEvent)):
            continue
        if value is not None:
            raise reader.fail(None, 'more than one value')
        value = reader.value(event, name)
    if value is None:
        raise reader.fail(None, 'no value')
    return value


_ROS_FLAGS_WITH_VALUE = frozenset(('-r', '--remap', '-p', '--param', '--params-file', '-e', '--enclave',
                                   '--log-level', '--log-file-name', '--log-config-file'))


def _ros_args(argv):
    """Yield (flag, value) of every flag with a value inside the ``--ros-args ... [--]`` sections of ``argv``."""
    in_ros, i = False, 0
    argv = list(argv or ())
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros = True
        elif in_ros and arg == '--':
            in_ros = False
        elif in_ros and arg in _ROS_FLAGS_WITH_VALUE:
            if i + 1 < len(argv):
                yield arg, argv[i + 1]
            i += 1
        i += 1


def ros_param_overrides(argv, node_name: str = None) -> list[str]:
    """The parameter names of the ``-p``/``--param NAME:=VALUE`` arguments inside ``--ros-args ... [--]``
    sections of ``argv``, in order: those without a node prefix, and those prefixed ``node_name:`` (rcl's
    ``NODE:NAME:=VALUE``), which are this node's."""
    found = []
    for flag, value in _ros_args(argv):
        if flag in ('-p', '--param') and ':=' in value:
            prefix, _, bare = value.split(':=', 1)[0].rpartition(':')
            if not prefix or prefix.lstrip('/') == (node_name or '').lstrip('/'):
                found.append(bare)
    return found


def ros_params_files(argv) -> list[str]:
    """The ``--params-file`` arguments inside ``--ros-args ... [--]`` sections of ``argv``, in order
    (the files rcl reads at ``rclpy.init``)."""
    return [value for flag, value in _ros_args(argv) if flag == '--params-file']


NODE_NAME = 'ring_gyro'
"""The node's name: the section of a parameters file it reads."""


def params_file_text(values: dict, header: str = '', node_name: str = NODE_NAME) -> str:
    """A ROS 2 parameters file (the node's section) holding the flat ``values``, nested by the
    dots of their names, with ``header`` as comment lines on top. Floats are written so that
    YAML 1.1 and rcl both read them as floats (``1.0e-14``, not ``1e-14``)."""
    tree: dict = {}
    for name, value in values.items():
        node = tree
        parts = name.split('.')
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value

    def scalar(v):
        import yaml
        if isinstance(v, bool):
            return 'true' if v else 'false'
        if isinstance(v, float):
            text = repr(v)
            if 'e' in text and '.' not in text.split('e')[0]:
                mant, exp = text.split('e')
                text = f'{mant}.0e{exp}'
            return text
        if isinstance(v, str):
            return yaml.safe_dump(v, default_style='"').strip()
        if isinstance(v, list):
            return '[' + ', '.join(scalar(x) for x in v) + ']'
        return str(v)

    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'{node_name}:', '  ros__parameters:']

    def emit(node, indent):
        for key, value in node.items():
            if isinstance(value, dict):
                lines.append(f'{" " * indent}{key}:')
                emit(value, indent + 2)
            else:
                lines.append(f'{" " * indent}{key}: {scalar(value)}')

    emit(tree, 4)
    return '\n'.join(lines) + '\n'


ROS_NODE_PARAMETERS = ('use_sim_time', 'start_type_description_service')
"""Parameters rclpy declares on every node: accepted in the node's section (the node uses them),
unused by the offline tools."""


def load_params_file(path, node_name: str = NODE_NAME, require_section: bool = True) -> dict:
    """Read a ROS 2 parameters file as rcl does; return the parameters it gives this node (flat).

    The file is parsed by rcl's rules (:mod:`ringgyro_ros.parameters.paramfile`): every section whose name
    matches the node (``ring_gyro``, ``/ring_gyro``, ``/**``, ``/*``, ...) applies, in file order.
    One verdict for the node and the tools (README "Parameters files"):

    - a key in the node's own section that is no parameter of it is refused (a typo would
      otherwise be silently ignored, as rclpy ignores undeclared parameters);
    - a key under a wildcard section that the node does not have is ignored: it configures
      other nodes;
    - ``use_sim_time`` and ``start_type_description_service`` (rclpy's own) are accepted and
      not returned.

    Parameters
    ----------
    node_name : str
        The node's name or fully qualified name (``/ns/ring_gyro``).
    require_section : bool
        Refuse a file with no section for the node (the tools; the node accepts it, a launch
        may pass files for other nodes).

    Raises
    ------
    ConfigError, FileError
        With a one-line reason (file, line, what).
    """
    fqn = node_name if node_name.startswith('/') else '/' + node_name
    sections = [s for s in read_params_file(path) if s.applies_to(fqn)]
    if not sections and require_section:
        msg = f'parameters file {path} has no section for node {fqn} (or /**)'
        raise ConfigError(msg)
    flat = {}
    for section in sections:
        for name, value in section.params.items():
            if name in SPECS:
                flat[name] = value
            elif name not in ROS_NODE_PARAMETERS and not section.wildcard:
                msg = (f'parameters file {path} line {section.lines[name]}: {name!r} is not a parameter of '
                       f'{fqn}{did_you_mean(name)}')
                raise ConfigError(msg)
    return flat

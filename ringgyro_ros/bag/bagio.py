"""Reading and writing rosbag2 files with the pure-Python ``rosbags`` package.

Input messages are deserialised with ``rclpy.serialization``; the converter's output is encoded
by :mod:`.cdr` into the messages the node publishes (tested against rclpy); rosbags
supplies the container (sqlite3 or mcap, metadata version 9 as Jazzy's rosbag2 writes)
and the type definitions, with ringgyro_msgs registered from its installed ``.msg``
files (their RIHS01 type hashes match the ones rosidl generates).
"""
from __future__ import annotations

import contextlib
import os
import pathlib
import re
import shutil
import sqlite3
import struct

import yaml

from .. import files
from ..errors import BagError, FileError

try:
    from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
except ImportError:  # pragma: no cover - exercised only where rosbags is missing
    Reader = None

STORAGES = {'sqlite3': 'SQLITE3', 'mcap': 'MCAP'}
MAX_METADATA_BYTES = 4 * 1024 * 1024
"""Largest metadata.yaml read [bytes] (rosbag2 writes a few kB)."""
MAX_METADATA_DEPTH = 32
"""Deepest nesting accepted in metadata.yaml (rosbag2 writes 5 levels)."""
WRITE_ERRORS = (OSError, sqlite3.Error)
BAG_VERSION = 9
READ_ERRORS = (OSError, sqlite3.Error, struct.error, EOFError, ValueError, KeyError, IndexError, UnicodeError,
               OverflowError)


def _require():
    if Reader is None:
        msg = 'the rosbags package is required (pip install rosbags==0.11.9)'
        raise BagError(msg)


def typestore():
    """Jazzy's type store with ringgyro_msgs registered from the installed .msg files."""
    _require()
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    store = get_typestore(Stores.ROS2_JAZZY)
    try:
        msg_dir = pathlib.Path(get_package_share_directory('ringgyro_msgs')) / 'msg'
    except PackageNotFoundError:
        msg = 'ringgyro_msgs is not installed in this environment (source the workspace)'
        raise BagError(msg) from None
    types = {}
    for name in ('RingSample', 'RingState'):
        types.update(get_types_from_msg((msg_dir / f'{name}.msg').read_text(), f'ringgyro_msgs/msg/{name}'))
    store.register(types)
    return store


@contextlib.contextmanager
def open_reader(path):
    """Open a rosbag2 directory (or bare .mcap/.db3 file's directory) for reading."""
    _require()
    path = pathlib.Path(path)
    if not path.exists():
        msg = f'bag {path} does not exist'
        raise BagError(msg)
    _check_metadata(path)
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, *READ_ERRORS) as exc:
        msg = f'cannot read bag {path}: {_first_line(exc)}'
        raise BagError(msg) from None
    try:
        yield reader
    finally:
        with contextlib.suppress(ReaderError, *READ_ERRORS):
            reader.close()


def _check_metadata(path: pathlib.Path) -> None:
    """metadata.yaml within bounds before rosbags' YAML loader reads it: at most
    MAX_METADATA_BYTES of UTF-8, no aliases, nesting at most MAX_METADATA_DEPTH (BagError)."""
    meta = path / 'metadata.yaml'
    if not path.is_dir() or not meta.exists():
        return                      # rosbags' own one-line refusal follows
    try:
        files.scan_yaml(files.read_text(meta, 'bag metadata', MAX_METADATA_BYTES), 'bag metadata', meta,
                        MAX_METADATA_DEPTH)
    except FileError as exc:
        raise BagError(str(exc)) from None


def iter_messages(reader, connections, path):
    """(connection, bag timestamp [ns], raw CDR) in time order; corrupt data -> BagError."""
    try:
        yield from reader.messages(connections=connections)
    except (ReaderError, *READ_ERRORS) as exc:
        msg = f'bag {path} is corrupt or truncated: {_first_line(exc)}'
        raise BagError(msg) from None


def _first_line(exc) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def info_lines(path) -> list[str]:
    """A short summary like ``ros2 bag info``: storage, duration, topics with counts.

    Every message is read first (the summary of a bag is written apart from its data, so a
    corrupt or truncated data section would otherwise pass): BagError unless every message
    reads and each topic's count matches the summary's.
    """
    with open_reader(path) as reader:
        counts = dict.fromkeys((c.id for c in reader.connections), 0)
        for conn, _, _ in iter_messages(reader, reader.connections, path):
            counts[conn.id] += 1
        for c in reader.connections:
            if counts[c.id] != c.msgcount:
                msg = (f'bag {path} is corrupt or truncated: {c.topic} holds {counts[c.id]} readable messages, '
                       f'its summary says {c.msgcount}')
                raise BagError(msg)
        duration_s = reader.duration * 1e-9 if reader.message_count else 0.0
        lines = [f'Bag:       {pathlib.Path(path)}',
                 f'Storage:   {storage_identifier(path)}',
                 f'Duration:  {duration_s:.3f} s',
                 f'Messages:  {reader.message_count}']
        if reader.message_count:
            lines.append(f'Start:     {_seconds(reader.start_time)} s')
            lines.append(f'End:       {_seconds(reader.end_time)} s')
        lines.append('Topics:')
        for c in reader.connections:
            lines.append(f'  {c.topic} | {c.msgtype} | {c.msgcount} messages')
        return lines


def _seconds(ns: int) -> str:
    return f'{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def storage_identifier(path) -> str:
    """The storage of the bag ``path`` as its metadata names it (``sqlite3``, ``mcap``), or ``unknown``."""
    try:
        text = files.read_text(pathlib.Path(path) / 'metadata.yaml', 'bag metadata', MAX_METADATA_BYTES)
        meta = yaml.safe_load(text)            # checked by _check_metadata when the bag was opened
        return str(meta['rosbag2_bagfile_information']['storage_identifier'])
    except (FileError, yaml.YAMLError, KeyError, TypeError):
        return 'unknown'


class AtomicBagWriter:
    """A rosbag2 Writer on a temporary directory beside OUT, moved into place on commit().

    An existing OUT is refused unless ``force``; it is replaced only after the new bag is
    complete, and only if it is a directory (a bag is one): a file, a device or a link is
    never replaced. The temporary directory ``.OUT.partial-PID`` is removed on failure (disk
    full, a read-only directory: one line, BagError), and one left by a killed run (its PID no
    longer alive) is removed when the next run starts.
    """

    def __init__(self, out, storage: str, force: bool, store, protect=()):
        _require()
        self.out = pathlib.Path(out)
        for p in protect:
            p = pathlib.Path(p).resolve()
            o = self.out.resolve()
            if o == p or p in o.parents or o in p.parents:
                msg = f'output {self.out} would overwrite or nest with the input {p}'
                raise BagError(msg)
        if storage not in STORAGES:
            msg = f'--storage must be one of {", ".join(STORAGES)}, got {storage!r}'
            raise BagError(msg)
        if self.out.is_symlink() or (self.out.exists() and not self.out.is_dir()):
            kind = 'a symbolic link' if self.out.is_symlink() else 'not a directory'
            msg = f'output {self.out} exists and is {kind} (a bag is a directory); refusing to replace it'
            raise BagError(msg)
        if self.out.exists() and not force:
            msg = f'output {self.out} exists (use --force to overwrite)'
            raise BagError(msg)
        parent = self.out.parent if str(self.out.parent) else pathlib.Path('.')
        if not parent.is_dir():
            msg = f'output directory {parent} does not exist'
            raise BagError(msg)
        # a private directory beside OUT; the bag inside it carries OUT's own name, so its
        # storage files are named like OUT's (rosbags names them after the bag directory)
        files.remove_stale(parent, re.compile(rf'\.{re.escape(self.out.name)}\.partial-(?P<pid>\d+)'))
        self.tmp_root = parent / f'.{self.out.name}.partial-{os.getpid()}'
        self.tmp = self.tmp_root / self.out.name
        self.store = store
        self.connections = {}
        self.written = 0                 # message bytes written so far (a disk budget's estimate)
        try:
            if self.tmp_root.exists():
                shutil.rmtree(self.tmp_root)
            self.tmp_root.mkdir()
        except OSError as exc:
            msg = f'cannot write in {parent}: {exc.strerror}'
            raise BagError(msg) from None
        self.writer = Writer(self.tmp, version=BAG_VERSION, storage_plugin=getattr(StoragePlugin, STORAGES[storage]))
        self._writer_open = False
        try:
            self.writer.open()
        except (WriterError, *WRITE_ERRORS) as exc:
            self.discard()
            raise self._failed(exc) from None
        self._writer_open = True

    def _failed(self, exc) -> BagError:
        reason = getattr(exc, 'strerror', None) or _first_line(exc)
        return BagError(f'cannot write {self.out}: {reason}')

    def connection(self, topic: str, msgtype: str):
        if topic not in self.connections:
            try:
                self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
            except (WriterError, *WRITE_ERRORS) as exc:
                raise self._failed(exc) from None
        return self.connections[topic]

    def write(self, topic: str, msgtype: str, bag_ns: int, raw) -> None:
        conn = self.connection(topic, msgtype)
        try:
            self.writer.write(conn, int(bag_ns), raw)
            self.written += len(raw)
        except (WriterError, *WRITE_ERRORS) as exc:     # e.g. the disk full: sqlite3 or the mcap file
            raise self._failed(exc) from None

    def commit(self) -> None:
        backup = None
        try:
            self._writer_open = False            # rosbags' close() runs once, failing or not
            self.writer.close()
            if self.out.exists():
                backup = self.out.parent / f'.{self.out.name}.old-{os.getpid()}'
                os.replace(self.out, backup)
            os.replace(self.tmp, self.out)
        except (WriterError, *WRITE_ERRORS) as exc:
            if backup is not None and backup.exists() and not self.out.exists():
                with contextlib.suppress(OSError):
                    os.replace(backup, self.out)          # the old OUT back in place
            self.discard()
            raise self._failed(exc) from None
        shutil.rmtree(self.tmp_root, ignore_errors=True)
        if backup is not None:
            shutil.rmtree(backup, ignore_errors=True)

    def discard(self) -> None:
        if self._writer_open:
            self._writer_open = False
            with contextlib.suppress(WriterError, *WRITE_ERRORS):
                self.writer.close()
        shutil.rmtree(self.tmp_root, ignore_errors=True)

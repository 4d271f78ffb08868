"""Reading and writing rosbag2 files with the pure-Python ``rosbags`` package.

Input messages are deserialised with ``rclpy.serialization``; the converter's output is encoded
by :mod:`ringgyro_ros.formats.cdr` into the messages the node publishes (tested against rclpy); rosbags
supplies the container (sqlite3 or mcap, metadata version 9 as Jazzy's rosbag2 writes)
and the type definitions, with ringgyro_msgs registered from its installed ``.msg``
files (their RIHS01 type hashes match the ones rosidl generates).
"""
from __future__ import annotations

import array
import contextlib
import io
import os
import pathlib
import re
import shutil
import sqlite3
import struct

import numpy as np
import yaml

from .. import files
from ..errors import BagError, FileError

try:
    from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError, storage_mcap, storage_sqlite3
    from rosbags.rosbag2.enums import CompressionMode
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
            storage = self.writer.storage
            if self._plain_mcap():         # its message index is ours (_mcap_write)
                self.writer.counts[conn.id] += 1
                self.writer.min_timestamp = min(int(bag_ns), self.writer.min_timestamp)
                self.writer.max_timestamp = max(int(bag_ns), self.writer.max_timestamp)
                _mcap_write_one(storage, conn.id, int(bag_ns), raw)
            else:
                self.writer.write(conn, int(bag_ns), raw)
            self.written += len(raw)
        except (WriterError, *WRITE_ERRORS) as exc:     # e.g. the disk full: sqlite3 or the mcap file
            raise self._failed(exc) from None

    def write_interleaved(self, streams) -> None:
        """Write n messages on each of ``streams``, interleaved: for each k < n, message k of every stream, in
        the streams' order (the order :meth:`write` called message by message would give, and the same
        bytes in the bag file).

        ``streams``: (topic, msgtype, bag times (n,) [ns], runs) per stream, ``runs`` the messages as
        :func:`ringgyro_ros.formats.cdr.encode` gives them. mcap and sqlite3 bags (uncompressed, as written here)
        take each run of equal layouts in one pass (:data:`MCAP_MESSAGE`, one ``executemany``); others
        message by message.
        """
        if not streams:
            return
        n = len(streams[0][2])
        first = 0
        if n and any(topic not in self.connections for topic, *_ in streams):
            # a topic's first message adds its connection, as write() does
            for topic, msgtype, stamps, runs in streams:
                self.write(topic, msgtype, int(stamps[0]), _rows(runs, 0, 1)[0].tobytes())
            first = 1
        conns = [self.connection(topic, msgtype) for topic, msgtype, _, _ in streams]
        bounds = sorted({first, n, *(a for *_, runs in streams for a, _, _ in runs if a > first)})
        try:
            for a, b in zip(bounds[:-1], bounds[1:]):
                parts = [(conn, np.asarray(stamps[a:b], dtype=np.int64), _rows(runs, a, b))
                         for conn, (_, _, stamps, runs) in zip(conns, streams)]
                self._write_segment(parts)
        except (WriterError, *WRITE_ERRORS) as exc:
            raise self._failed(exc) from None

    def _plain_mcap(self) -> bool:
        return (self.writer.compression_mode == CompressionMode.NONE
                and isinstance(self.writer.storage, storage_mcap.McapWriter))

    def _write_segment(self, parts) -> None:
        """One message of every part per row: [(connection, bag times (m,), rows (m, length) uint8)]."""
        storage = self.writer.storage
        m = len(parts[0][1])
        plain = self.writer.compression_mode == CompressionMode.NONE
        if self._plain_mcap():
            _mcap_write(storage, parts)
        elif plain and isinstance(storage, storage_sqlite3.Sqlite3Writer):
            columns = [(conn.id, stamps.tolist(), [row.tobytes() for row in rows]) for conn, stamps, rows in parts]
            storage.cursor.executemany('INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)',
                                       [(cid, ts[i], data[i]) for i in range(m) for cid, ts, data in columns])
        else:
            for i in range(m):
                for conn, stamps, rows in parts:
                    storage.write(conn, int(stamps[i]), rows[i].tobytes())
        for conn, stamps, rows in parts:
            self.writer.counts[conn.id] += m
            self.writer.min_timestamp = min(int(stamps.min()), self.writer.min_timestamp)
            self.writer.max_timestamp = max(int(stamps.max()), self.writer.max_timestamp)
            self.written += rows.size

    def commit(self) -> None:
        backup = None
        try:
            self._writer_open = False            # rosbags' close() runs once, failing or not
            self._close_writer()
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
                self._close_writer()
        shutil.rmtree(self.tmp_root, ignore_errors=True)

    def _close_writer(self) -> None:
        """rosbags' close(), our mcap chunk (whose index rosbags' close_chunk cannot read) closed first."""
        if self._plain_mcap() and self.writer.storage.chunk.bio.tell():
            _mcap_close_chunk(self.writer.storage)
        self.writer.close()


def _rows(runs, a: int, b: int) -> np.ndarray:
    """Rows a..b of the runs (:func:`ringgyro_ros.formats.cdr.encode`), which lie in one run."""
    for start, stop, rows in runs:
        if start <= a and b <= stop:
            return rows[a - start:b - start]
    msg = f'messages {a}..{b} span two layouts'
    raise ValueError(msg)


MCAP_MESSAGE = np.dtype([('op', 'u1'), ('length', '<u8'), ('channel', '<u2'), ('sequence', '<u4'),
                         ('log_time', '<u8'), ('publish_time', '<u8')])
"""An mcap Message record's opcode, length and fields before its data (packed: 31 bytes), as rosbags'
``McapWriter.write`` frames each message."""
MCAP_CHUNK_BYTES = 2 ** 20
"""rosbags' mcap writer closes a chunk once its records pass this size [bytes]."""


def _mcap_write(storage, parts) -> None:
    """Append the messages of ``parts`` (:meth:`AtomicBagWriter._write_segment`) to rosbags' mcap writer
    ``storage`` as its ``write`` would one by one: the same records, message index, statistics and chunk
    boundaries, built for the whole segment at once."""
    m = len(parts[0][1])
    blocks, sizes, cids = [], [], []
    for conn, stamps, rows in parts:
        head = np.zeros(m, dtype=MCAP_MESSAGE)
        head['op'] = 0x05
        head['length'] = MCAP_MESSAGE.itemsize - 9 + rows.shape[1]
        head['channel'] = conn.id
        head['log_time'] = head['publish_time'] = stamps
        blocks += [head.view(np.uint8).reshape(m, MCAP_MESSAGE.itemsize), rows]
        sizes.append(MCAP_MESSAGE.itemsize + rows.shape[1])
        cids.append(conn.id)
        storage.channel_stats[conn.id] += m
    data = np.hstack(blocks).ravel()
    size = np.tile(np.array(sizes, dtype=np.int64), m)
    ends = np.cumsum(size)
    cid = np.tile(np.array(cids), m)
    stamp = np.column_stack([stamps for _, stamps, _ in parts]).ravel()
    storage.message_start_time = min(int(stamp.min()), storage.message_start_time)
    storage.message_end_time = max(int(stamp.max()), storage.message_end_time)
    pos, byte0, total = 0, 0, len(size)
    while pos < total:
        chunk = storage.chunk
        p0 = chunk.bio.tell()
        full = int(np.searchsorted(ends, MCAP_CHUNK_BYTES - p0 + byte0, side='right'))
        stop = min(full + 1, total)
        byte1 = int(ends[stop - 1])
        chunk.bio.write(data[byte0:byte1].data)
        offsets = p0 + ends[pos:stop] - size[pos:stop] - byte0
        here, times = cid[pos:stop], stamp[pos:stop]
        _, first = np.unique(here, return_index=True)
        for c in here[np.sort(first)].tolist():
            sel = here == c
            _index(chunk, c).frombytes(np.column_stack([times[sel], offsets[sel]]).astype('<u8').tobytes())
        chunk.message_start_time = min(int(times.min()), chunk.message_start_time)
        chunk.message_end_time = max(int(times.max()), chunk.message_end_time)
        if full < total:
            _mcap_close_chunk(storage)
        pos, byte0 = stop, byte1


def _index(chunk, cid: int) -> array.array:
    """The chunk's message index of channel ``cid``: (log time, offset) pairs, flat, uint64 (where rosbags'
    own ``write`` began it, a list of tuples: carried over)."""
    index = chunk.msgs.get(cid)
    if not isinstance(index, array.array):
        index = chunk.msgs[cid] = array.array('Q', [v for pair in index or () for v in pair])
    return index


def _mcap_write_one(storage, cid: int, timestamp: int, data) -> None:
    """One message as rosbags' ``McapWriter.write`` writes it, into our message index (:func:`_index`)."""
    chunk = storage.chunk
    storage.message_start_time = min(timestamp, storage.message_start_time)
    storage.message_end_time = max(timestamp, storage.message_end_time)
    storage.channel_stats[cid] += 1
    chunk.message_start_time = min(timestamp, chunk.message_start_time)
    chunk.message_end_time = max(timestamp, chunk.message_end_time)
    _index(chunk, cid).extend((timestamp, chunk.bio.tell()))
    chunk.bio.write(struct.pack('<BQHIQQ', 0x05, MCAP_MESSAGE.itemsize - 9 + len(data), cid, 0, timestamp, timestamp))
    chunk.bio.write(data)
    if chunk.bio.tell() > MCAP_CHUNK_BYTES:
        _mcap_close_chunk(storage)


def _mcap_close_chunk(storage) -> None:
    """rosbags' ``McapWriter.close_chunk`` with the message index built by NumPy: the same bytes."""
    w = storage_mcap
    chunk = storage.chunk
    rec = io.BytesIO()
    w.write_uint64(rec, chunk.message_start_time)
    w.write_uint64(rec, chunk.message_end_time)
    w.write_uint64(rec, chunk.bio.tell())
    w.write_uint32(rec, 0)
    compressed = storage.compressor(chunk.bio.getvalue())
    w.write_string(rec, storage.compression)
    w.write_uint64(rec, len(compressed))
    rec.write(compressed)
    chunk_start = storage.bio.tell()
    w.write_record(storage.bio, 0x06, rec)
    chunk_end = storage.bio.tell()
    offsets = []
    for cid, index in chunk.msgs.items():
        offsets.append((cid, storage.bio.tell()))
        pairs = np.asarray(index, dtype='<u8')     # ours (flat, native order) or rosbags' (tuples)
        storage.bio.write(struct.pack('<BQHI', 0x07, 6 + pairs.nbytes, cid, pairs.nbytes))
        storage.bio.write(pairs.tobytes())
    rec = io.BytesIO()
    w.write_uint64(rec, chunk.message_start_time)
    w.write_uint64(rec, chunk.message_end_time)
    w.write_uint64(rec, chunk_start)
    w.write_uint64(rec, chunk_end - chunk_start)
    w.write_uint32(rec, len(offsets) * 10)
    for cid, offset in offsets:
        w.write_uint16(rec, cid)
        w.write_uint64(rec, offset)
    w.write_uint64(rec, storage.bio.tell() - chunk_end)
    w.write_string(rec, storage.compression)
    w.write_uint64(rec, len(compressed))
    w.write_uint64(rec, chunk.bio.tell())
    storage.chunks.append(rec)
    storage.chunk = w.PendingChunk(2**63 - 1, 0, io.BytesIO(), {})

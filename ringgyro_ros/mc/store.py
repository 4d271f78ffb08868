"""The results directory of a Monte Carlo run: written as batches finish, resumable, never mixed.

Layout of ``DIR``::

    spec.json          the spec's identity and hash, the columns (written first)
    parts/             one CSV per finished batch: batch-w<item>-r<first>-n<count>.csv (header + rows),
                       written to a temporary name, fsynced and renamed into place, so a part is whole or
                       absent whatever kills the run
    realisations.csv   every part's rows sorted by (realisation, workload item): written atomically when
                       every realisation is done
    run.json           each session: start, wall time, realisations run, workers, versions
    summary.md, figures/   the report (:mod:`.report`)
    outputs/           --keep-outputs: each realisation's Imu stream (rosbag2, mcap)

Rules: ``DIR`` is new, empty, or a results directory (it holds spec.json); one run at a time uses it (an
advisory lock on ``DIR/.lock``, released by the kernel when a run dies); results of a spec with another
hash are refused unless ``force``, which discards every result first (only the names above are removed).
No ROS imports.
"""
from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
import pathlib
import re
import shutil

from .. import files
from ..errors import FileError, ResultsError

SPEC_NAME = 'spec.json'
PARTS = 'parts'
RESULTS_NAME = 'realisations.csv'
RUNS_NAME = 'run.json'
OUTPUTS = 'outputs'
OWNED = (PARTS, RESULTS_NAME, RUNS_NAME, OUTPUTS, 'summary.md', 'figures', SPEC_NAME)
"""Everything of ``DIR`` that --force may remove (the report's names included)."""
LOCK_NAME = '.lock'
MAX_META_BYTES = 64 * 1024 * 1024
_PART = re.compile(r'batch-w(?P<item>\d+)-r(?P<first>\d+)-n(?P<count>\d+)\.csv')
_TMP = re.compile(r'\.batch-(?P<pid>\d+)-\d+\.tmp')


def cell(value) -> str:
    """A value as realisations.csv writes it: floats by repr (they read back exactly), NaN as ``nan``."""
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else repr(value)
    return str(value)


def csv_text(rows) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator='\n')
    for row in rows:
        writer.writerow([cell(v) for v in row])
    return out.getvalue()


def _fsync_dir(path: pathlib.Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_durable(path: pathlib.Path, text: str, tmp_name: str) -> None:
    """Write ``text`` to ``path`` whole or not at all: a temporary beside it, fsynced, renamed, the
    directory fsynced (FileError, nothing left, on failure)."""
    tmp = path.parent / tmp_name
    try:
        with open(tmp, 'w', encoding='utf-8') as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        msg = f'cannot write {path}: {exc.strerror or exc}'
        raise FileError(msg) from None


class Store:
    """An open results directory (module docstring); use :meth:`open`, then :meth:`close`."""

    def __init__(self, directory: pathlib.Path, columns: list, lock_fd: int, created: bool):
        self.dir = directory
        self.columns = list(columns)
        self._lock_fd = lock_fd
        self._serial = 0
        self.created = created
        """The directory was made by this run (a run that fails before its first result removes it)."""

    @classmethod
    def open(cls, directory, spec_hash: str, meta: dict, columns: list, force: bool) -> Store:
        """Open (or create) ``directory`` for the spec of ``spec_hash`` (``meta`` goes into spec.json)."""
        directory = pathlib.Path(directory)
        created = not directory.exists()
        if directory.exists() and not directory.is_dir():
            msg = f'--out {directory} exists and is not a directory'
            raise ResultsError(msg)
        if directory.is_dir():
            names = [n for n in os.listdir(directory) if n != LOCK_NAME]
            if names and SPEC_NAME not in names:
                msg = (f'--out {directory} is not empty and holds no ringgyro_mc results (no {SPEC_NAME}); '
                       'choose another directory')
                raise ResultsError(msg)
        else:
            if not directory.parent.is_dir():
                msg = f'output directory {directory.parent} does not exist'
                raise FileError(msg)
            try:
                directory.mkdir()
            except OSError as exc:
                msg = f'cannot create {directory}: {exc.strerror}'
                raise FileError(msg) from None
        fd = cls._lock(directory)
        try:
            spec_path = directory / SPEC_NAME
            if spec_path.exists() and not force:
                read_sessions(directory / RUNS_NAME)        # a damaged run.json refused before any work
            if spec_path.exists():
                old = read_spec(spec_path) if not force else {}
                if force:
                    clear(directory)
                elif old.get('hash') != spec_hash:
                    msg = (f'--out {directory} holds results of another spec (hash {str(old.get("hash"))[:12]}, this '
                           f'one {spec_hash[:12]}); use --force to discard them, or another directory')
                    raise ResultsError(msg)
                elif old.get('columns') != list(columns):
                    msg = f'{spec_path}: its columns are not this spec\'s; `ringgyro_mc run --force` starts afresh'
                    raise ResultsError(msg)
            elif force:
                clear(directory)
            write_durable(spec_path, json.dumps({**meta, 'hash': spec_hash, 'columns': list(columns)}, indent=1) + '\n',
                          f'.{SPEC_NAME}.{os.getpid()}.tmp')
            (directory / PARTS).mkdir(exist_ok=True)
            files.remove_stale(directory / PARTS, _TMP)
        except BaseException:
            os.close(fd)
            if created:            # nothing of this run's is in it (a full disk failed spec.json): no DIR left
                shutil.rmtree(directory, ignore_errors=True)
            raise
        return cls(directory, columns, fd, created)

    @staticmethod
    def _lock(directory: pathlib.Path) -> int:
        try:
            fd = os.open(directory / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            msg = f'cannot write in {directory}: {exc.strerror}'
            raise FileError(msg) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            msg = f'--out {directory} is in use by another ringgyro_mc run'
            raise ResultsError(msg) from None
        return fd

    def close(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)        # releases the lock
            self._lock_fd = None

    def remove(self) -> None:
        """Close, and remove the directory this run created and left without a result."""
        self.close()
        if self.created and not self.part_files():
            shutil.rmtree(self.dir, ignore_errors=True)

    # ---- parts ---------------------------------------------------------------------------------------
    def part_files(self) -> list:
        out = []
        for path in sorted((self.dir / PARTS).iterdir()):
            m = _PART.fullmatch(path.name)
            if m is not None:
                out.append((int(m.group('item')), path))
        return out

    def rows(self) -> dict:
        """Every finished row: (item, realisation) -> its CSV line (as written, with its newline)."""
        found = {}
        for item, path in self.part_files():
            text = files.read_text(path, 'results part', MAX_META_BYTES)
            try:
                table = list(csv.reader(io.StringIO(text, newline='')))
            except csv.Error as exc:
                msg = f'results part {path} is damaged ({exc}); remove it to rerun it'
                raise ResultsError(msg) from None
            if not table or table[0] != self.columns:
                msg = f'results part {path} has other columns than this spec; `ringgyro_mc run --force` starts afresh'
                raise ResultsError(msg)
            for row in table[1:]:
                if len(row) != len(self.columns) or not row[0].isdigit():
                    msg = f'results part {path} is damaged (a row of {len(row)} fields); remove it to rerun it'
                    raise ResultsError(msg)
                found.setdefault((item, int(row[0])), csv_text([row]))
        return found

    def write_part(self, item: int, indices: list, rows: list) -> pathlib.Path:
        """Commit one finished batch's rows (durably) and return its file."""
        name = f'batch-w{item:03d}-r{min(indices):07d}-n{len(indices)}.csv'
        self._serial += 1
        path = self.dir / PARTS / name
        write_durable(path, csv_text([self.columns, *rows]), f'.batch-{os.getpid()}-{self._serial}.tmp')
        return path

    def finish(self, realisations: int, items: int) -> int:
        """Write realisations.csv (atomically) from the parts: rows of realisations 0 .. ``realisations`` - 1
        over ``items`` workload items, sorted; returns the number of rows. ResultsError if one is missing."""
        found = self.rows()
        keys = [(i, k) for i in range(realisations) for k in range(items)]
        missing = [key for key in keys if (key[1], key[0]) not in found]
        if missing:
            msg = f'{len(missing)} realisation runs are missing from {self.dir / PARTS}; run again to complete them'
            raise ResultsError(msg)
        out = files.AtomicOutput(self.dir / RESULTS_NAME, 'results')
        try:
            out.write((csv_text([self.columns])).encode())
            out.write(''.join(found[(k, i)] for i, k in keys).encode())
            out.commit()
        except BaseException:
            out.discard()
            raise
        return len(keys)


def read_json(path: pathlib.Path) -> dict:
    try:
        data = json.loads(files.read_text(path, 'results file', MAX_META_BYTES))
    except json.JSONDecodeError as exc:
        msg = f'{path} is damaged ({exc.msg} at line {exc.lineno}); `ringgyro_mc run --force` starts afresh'
        raise ResultsError(msg) from None
    if not isinstance(data, (dict, list)):
        msg = f'{path} is damaged; `ringgyro_mc run --force` starts afresh'
        raise ResultsError(msg)
    return data


SPEC_KEYS = {'hash': str, 'columns': list, 'identity': dict, 'draw_columns': list, 'realisations': int}
"""What spec.json must hold (its other keys are notes), with the type of each."""
SESSION_KEYS = {'wall_s': (int, float), 'runs': int, 'workers': int, 'scheduler': str, 'versions': dict}


def _damaged(path, text: str):
    return ResultsError(f'{path} is damaged ({text}); `ringgyro_mc run --force` starts afresh')


def read_spec(path: pathlib.Path) -> dict:
    """spec.json, checked for the keys the run and the report use (ResultsError, one line, if damaged)."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise _damaged(path, f'a {type(data).__name__}, not a mapping')
    for key, kind in SPEC_KEYS.items():
        if not isinstance(data.get(key), kind) or isinstance(data.get(key), bool):
            raise _damaged(path, f'no {key}' if key not in data else f'{key} is not a {kind.__name__}')
    ident = data['identity']
    if not isinstance(ident.get('parameters'), dict) or not isinstance(ident['parameters'].get('axes'), list) \
            or 'seed' not in ident:
        raise _damaged(path, 'its identity has no parameters, axes or seed')
    return data


def read_sessions(path: pathlib.Path) -> list:
    """run.json's sessions ([] if absent), each checked for the keys the report uses (ResultsError if damaged)."""
    if not path.exists():
        return []
    data = read_json(path)
    if not isinstance(data, list):
        raise _damaged(path, f'a {type(data).__name__}, not a list of sessions')
    for i, session in enumerate(data):
        if not isinstance(session, dict):
            raise _damaged(path, f'session {i} is not a mapping')
        for key, kind in SESSION_KEYS.items():
            if key in session and (not isinstance(session[key], kind) or isinstance(session[key], bool)):
                raise _damaged(path, f'session {i}: {key} is not a {getattr(kind, "__name__", "number")}')
    return data


def clear(directory: pathlib.Path) -> None:
    """Remove every result of ``directory`` (only the names it owns, :data:`OWNED`)."""
    for name in OWNED:
        path = directory / name
        try:
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()
        except OSError as exc:
            msg = f'cannot remove {path}: {exc.strerror}'
            raise FileError(msg) from None


def append_session(directory: pathlib.Path, session: dict) -> list:
    """Add one session to run.json (durably); returns every session."""
    path = directory / RUNS_NAME
    sessions = read_sessions(path)
    sessions.append(session)
    write_durable(path, json.dumps(sessions, indent=1) + '\n', f'.{RUNS_NAME}.{os.getpid()}.tmp')
    return sessions

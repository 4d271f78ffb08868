"""Users' files: read within bounds, written so that nothing partial or foreign is replaced.

No ROS imports. Every failure is a :class:`ringgyro_ros.errors.FileError` with a one-line
message naming the file (the command-line tools print it and exit 2).

Reading. A reader states what it reads and the most it will take: :func:`read_text` reads at
most ``max_bytes`` (one more byte is read to tell "too large") and decodes UTF-8 strictly;
:func:`text_lines` streams lines of at most ``max_line_bytes`` each. So ``/dev/zero``, a binary
file or a huge file gives one line, never a MemoryError, a UnicodeDecodeError or a hang. Both
open through :func:`open_input`, which refuses a FIFO or a socket (a read from a FIFO nobody
writes to would wait for ever) without blocking: it opens without waiting and checks what it
opened.
:func:`scan_yaml` refuses YAML aliases and nesting deeper than a limit before a YAML library
builds anything (an alias bomb, a 3000-deep document).

Writing (:class:`AtomicOutput`), by what the output path is now:

- missing or a regular file: written to ``.NAME.PID.part`` beside it and moved into place when
  complete (a symbolic link is followed: its target is replaced, as a shell's ``>`` writes
  through it);
- a character device (``/dev/null``, a terminal) or a FIFO: written straight through, never
  replaced (renaming a temporary file over ``/dev/null`` would replace the device node);
- anything else (a directory, a block device, a socket): refused.

A temporary file or directory left by a process that was killed (its PID no longer alive) is
removed by the next run that writes the same output (:func:`remove_stale`).
"""
from __future__ import annotations

import contextlib
import os
import pathlib
import re
import stat

from ..errors import FileError


def size_text(n_bytes: float) -> str:
    """A byte count for messages: '512 B', '64 KiB', '1.5 GiB'."""
    value = float(n_bytes)
    for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB'):
        if value < 1024.0 or unit == 'TiB':
            return f'{value:.0f} {unit}' if unit == 'B' or value >= 100 else f'{value:.3g} {unit}'
        value /= 1024.0
    return f'{value:.3g} PiB'  # pragma: no cover - the loop returns


def _decode(data: bytes, what: str, path, line: int | None = None) -> str:
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        where = f' line {line}' if line is not None else ''
        msg = f'{what} {path}{where} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})'
        raise FileError(msg) from None


def open_input(path, what: str):
    """``path`` opened for reading in binary, refused (FileError, one line) if it is a FIFO or a socket.

    The open itself does not wait (``O_NONBLOCK``: a FIFO without a writer would block it), and the
    check is made on the opened file (``fstat``), so a name swapped in between cannot slip through.
    Regular files and character devices (``/dev/zero``: bounded by the reader) are read as usual.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as exc:
        msg = f'cannot read {what} {path}: {exc.strerror or exc}'
        raise FileError(msg) from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
            kind = 'a FIFO' if stat.S_ISFIFO(mode) else 'a socket'
            msg = f'{what} {path} is {kind}, not a regular file; give a file'
            raise FileError(msg)
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, 'rb')


def read_text(path, what: str, max_bytes: int) -> str:
    """The UTF-8 text of ``path``, at most ``max_bytes`` bytes of it.

    Parameters
    ----------
    what : str
        What the file is, for messages ('parameters file', 'profile').
    max_bytes : int
        Largest accepted size [bytes]; a larger file (or an endless one such as ``/dev/zero``)
        is refused after reading one byte more.

    Raises
    ------
    FileError
        Unreadable, a FIFO or a socket (:func:`open_input`), larger than ``max_bytes`` or not UTF-8.
    """
    try:
        with open_input(path, what) as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        msg = f'cannot read {what} {path}: {exc.strerror or exc}'
        raise FileError(msg) from None
    if len(data) > max_bytes:
        msg = f'{what} {path} is larger than {size_text(max_bytes)}, the most accepted'
        raise FileError(msg)
    return _decode(data, what, path)


def text_lines(path, what: str, max_line_bytes: int):
    """Yield (line number from 1, text without the line end) of a UTF-8 text file, each line at
    most ``max_line_bytes`` long; FileError on a longer line, a decoding error or a read error."""
    f = open_input(path, what)
    with f:
        number = 0
        while True:
            try:
                raw = f.readline(max_line_bytes + 1)
            except OSError as exc:
                msg = f'cannot read {what} {path}: {exc.strerror or exc}'
                raise FileError(msg) from None
            if not raw:
                return
            number += 1
            if len(raw.rstrip(b'\r\n')) > max_line_bytes:
                msg = f'{what} {path} line {number} is longer than {size_text(max_line_bytes)}'
                raise FileError(msg)
            yield number, _decode(raw, what, path, number).rstrip('\r\n')


def scan_yaml(text: str, what: str, path, max_depth: int) -> None:
    """Refuse YAML that a loader could not build safely: aliases (``*name``, the alias bomb),
    nesting deeper than ``max_depth`` collections, or a syntax error; one line each."""
    import yaml  # here, not at the top: PyYAML costs about 11 ms of a start that reads no YAML

    depth = 0
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                msg = f'{what} {path} line {event.start_mark.line + 1}: YAML aliases (*{event.anchor}) are not accepted'
                raise FileError(msg)
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > max_depth:
                    msg = f'{what} {path} line {event.start_mark.line + 1}: nested deeper than {max_depth} levels'
                    raise FileError(msg)
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
    except yaml.YAMLError as exc:
        msg = f'{what} {path} is not valid YAML: {yaml_problem(exc)}'
        raise FileError(msg) from None


def yaml_problem(exc: Exception) -> str:
    """One line of a YAML error (a ``yaml.YAMLError``): the problem and where."""
    problem = getattr(exc, 'problem', None)
    mark = getattr(exc, 'problem_mark', None)
    if problem and mark is not None:
        return f'{problem} at line {mark.line + 1}, column {mark.column + 1}'
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


# ---- processes and stale temporaries -------------------------------------------------------

def pid_alive(pid: int) -> bool:
    """True if a process ``pid`` exists (ours, or another user's)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(directory, pattern: re.Pattern) -> list[pathlib.Path]:
    """Remove the entries of ``directory`` whose name matches ``pattern`` (with a group ``pid``)
    and whose process is no longer alive: temporaries of a killed run. Returns what was removed."""
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    for entry in entries:
        m = pattern.fullmatch(entry.name)
        if m is None or pid_alive(int(m.group('pid'))):
            continue
        path = pathlib.Path(entry.path)
        with contextlib.suppress(OSError):
            if entry.is_dir(follow_symlinks=False):
                import shutil  # here: with its bz2 and lzma, 3 ms of every start, for a stale directory only

                shutil.rmtree(path)
            else:
                path.unlink()
            removed.append(path)
    return removed


def free_bytes(directory) -> int | None:
    """Bytes available to this user on the file system of ``directory``; None if unknown."""
    try:
        st = os.statvfs(directory)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


# ---- outputs --------------------------------------------------------------------------------

def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return 'a directory'
    if stat.S_ISBLK(mode):
        return 'a block device'
    if stat.S_ISSOCK(mode):
        return 'a socket'
    return 'not a regular file'


def part_pattern(name: str) -> re.Pattern:
    """Names of :class:`AtomicOutput`'s temporaries for the output ``name``."""
    return re.compile(rf'\.{re.escape(name)}\.(?P<pid>\d+)\.part')


class AtomicOutput:
    """An output file written completely or not at all (module docstring).

    ``write(bytes)``, then ``commit()`` (moves it into place) or ``discard()`` (removes the
    temporary; safe to call twice, never raises). ``streamed`` is True for a character device
    or FIFO, written straight through.
    """

    def __init__(self, path, what: str = 'output'):
        self.path = pathlib.Path(path)
        self.what = what
        self.tmp = None
        self._file = None
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            st = None
        except OSError as exc:
            msg = f'cannot write {what} {self.path}: {exc.strerror}'
            raise FileError(msg) from None
        if st is not None and stat.S_ISDIR(st.st_mode):
            msg = f'{what} {self.path} is a directory'
            raise FileError(msg)
        self.streamed = st is not None and (stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode))
        if st is not None and not self.streamed and not stat.S_ISREG(st.st_mode):
            msg = f'{what} {self.path} is {_kind(st.st_mode)}; refusing to replace it'
            raise FileError(msg)
        if self.streamed:
            self._open_stream()
            return
        # a link is written through: its target is replaced (also a dangling link's)
        self.target = pathlib.Path(os.path.realpath(self.path))
        directory = self.target.parent
        if not directory.is_dir():
            msg = f'output directory {directory} does not exist'
            raise FileError(msg)
        remove_stale(directory, part_pattern(self.target.name))
        self.tmp = directory / f'.{self.target.name}.{os.getpid()}.part'
        try:
            fd = os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_EXCL, 0o666)
        except FileExistsError:
            self.tmp.unlink(missing_ok=True)   # our own PID's leftover: a reused PID
            fd = self._create_again()
        except OSError as exc:
            msg = f'cannot write in {directory}: {exc.strerror}'
            raise FileError(msg) from None
        if st is not None:
            with contextlib.suppress(OSError):
                os.chmod(fd, stat.S_IMODE(st.st_mode))    # the replaced file's permissions
        self._file = os.fdopen(fd, 'wb')

    def _create_again(self) -> int:
        try:
            return os.open(self.tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as exc:
            msg = f'cannot write in {self.tmp.parent}: {exc.strerror}'
            raise FileError(msg) from None

    def _open_stream(self) -> None:
        try:
            self._file = open(self.path, 'wb')  # noqa: SIM115 - closed by commit/discard
        except OSError as exc:
            msg = f'cannot write {self.what} {self.path}: {exc.strerror}'
            raise FileError(msg) from None

    def _failed(self, exc: OSError):
        if isinstance(exc, BrokenPipeError):
            raise exc               # the reader went away (e.g. `head`): the tools' quiet exit
        msg = f'cannot write {self.what} {self.path}: {exc.strerror or exc}'
        return FileError(msg)

    def write(self, data: bytes) -> None:
        try:
            self._file.write(data)
        except OSError as exc:
            raise self._failed(exc) from None

    def commit(self) -> None:
        """Flush and move the complete file into place (FileError, and nothing left, on failure)."""
        try:
            self._file.close()
            if self.tmp is not None:
                os.replace(self.tmp, self.target)
                self.tmp = None
        except OSError as exc:
            self.discard()
            raise self._failed(exc) from None

    def discard(self) -> None:
        """Remove the temporary (a streamed output is only closed); never raises."""
        if self._file is not None and not self._file.closed:
            with contextlib.suppress(OSError):
                self._file.close()       # a failing flush (disk full) still closes the descriptor
        if self.tmp is not None:
            with contextlib.suppress(OSError):
                self.tmp.unlink()
            self.tmp = None

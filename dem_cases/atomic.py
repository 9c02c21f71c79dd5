"""Output safety: atomic writes, which existing files are ours to replace, and directory locks.

The one place where stores, field files, solutions and pages are committed, and where a command asks
whether it may write a path at all.

*Atomic writes.* A file is written under a temporary name in its target directory and renamed over
the target only when the writer finished without an exception, so a crash, a kill or a full disk
never leaves a half-written file in place of a good one (``os.replace`` is atomic on POSIX within a
filesystem). The temporary is named ``.<name>.dcw@<pid>@<host>@<random><suffix>`` so that a later run
removes exactly the temporaries of dead writers of this host (:func:`remove_stale_partials`) and no
file of anyone else.

*Ours.* An existing file is replaced only if it is one of ours, of the kind about to be written,
decided from its content (:data:`KINDS`): an HDF5 run store has the root attributes
``format_version`` and ``scene`` and a ``frames`` group; a fields file has the root attribute
``format = "dcw-fields <n>"``; a solution file has ``integrator`` and ``verdict`` and a ``fields``
group; a contact table starts with the line ``# dcw contact table``; the JSON files of case and
campaign directories carry ``"format": "dcw-..."``. Anything else — a file of another kind of
ours, or a file dcw did not write — is refused (exit 2) and left as it is, as is an output that
resolves (links, ``..``, ``./``) to one of the command's inputs (:func:`guard_output`).

*Locks.* :func:`directory_lock` holds ``<dir>/.dcw.lock`` with ``flock`` (the kernel releases it
when the holder dies, however it dies, so a stale lock of a dead process is simply taken over); the
file names the holder — pid, host, start time, command — for the one-line refusal of a second
process. The lock file is opened without following a symbolic link (``O_NOFOLLOW``) and must be a
file of its own (one name, empty or a lock record of ours): it is never written through a link.

*Links where our files belong.* A symbolic link where dcw keeps a file or directory of its own
(the lock, a case's ``status.json``, a campaign's ``cases/`` or ``report/``, ...) is refused
(:func:`refuse_links`): writing through it would reach a file outside the directory.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import gc
import hashlib
import io
import json
import os
import re
import socket
import stat
import sys
import tempfile
import time
import traceback
from pathlib import Path

from dem_cases.errors import DemInputError, DemRunError

LOCK_FILE = ".dcw.lock"
_HOST = socket.gethostname().replace("@", "_").replace("/", "_") or "localhost"
_PARTIAL = re.compile(r"^\..+\.dcw@(?P<pid>\d+)@(?P<host>[^@/]+)@[^@/]*\.partial$")


# ------------------------------------------------------------------------------------ atomic writes
@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None, hold_stderr: bool = False):
    """Yield a temporary path next to ``target``; rename it onto ``target`` if the block succeeds.

    The temporary file is removed if the block raises (including KeyboardInterrupt). A full disk is
    one :class:`DemRunError` (``exit_immediately``: HDF5 can crash in its finalisers after it).
    ``hold_stderr``: what the block prints on stderr is shown after it, and dropped on a full disk (an
    HDF5 writer's destructor tracebacks; for short blocks that print nothing of their own).
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise DemInputError(f"output {target} is a directory; give a file path")
    if parent.exists() and not parent.is_dir():
        raise DemInputError(f"output {target}: {parent} is a file, not a directory")
    if not parent.exists():
        raise DemInputError(f"output directory {parent} does not exist; create it or choose another path")
    if not os.access(parent, os.W_OK):
        raise DemInputError(f"output directory {parent} is not writable")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.dcw@{os.getpid()}@{_HOST}@",
                               suffix=suffix or ".partial", dir=parent)
    os.close(fd)
    tmp = Path(tmp)
    # mkstemp makes the file private (0600); the result should carry the usual permissions.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    # HDF5 objects whose write failed complain from their destructors while the error unwinds (a
    # traceback each, printed by h5py's Cython straight to sys.stderr); held here, shown unless the
    # cause was a full disk, which is said in one line
    held, real_stderr = io.StringIO(), sys.stderr
    if hold_stderr:
        sys.stderr = held
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        # (an error of ours already says what failed, e.g. the store writer's)
        if is_disk_full(exc) and not isinstance(exc, (DemRunError, DemInputError)):
            kept = "the earlier file there is kept" if target.exists() else "nothing was written"
            failed = DemRunError(f"output {target}: no space left on its device (or quota) while writing; {kept}; "
                                 f"free space, or write elsewhere, and run again")
            # HDF5 whose write failed can crash in its finalisers at exit: the CLI leaves without them
            failed.exit_immediately = True
            # free the writer's HDF5 objects now, while stderr is held (the traceback's frames hold them)
            traceback.clear_frames(exc.__traceback__)
            gc.collect()
            held = io.StringIO()
            raise failed from None
        raise
    finally:
        if hold_stderr:
            sys.stderr = real_stderr
            real_stderr.write(held.getvalue())


def sha256_file(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of a file's content, read in 1 MiB blocks (what a checksum of ours records)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_text_atomic(target: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``target`` atomically; return the target path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)


def _alive(pid: int) -> bool:
    """Does process ``pid`` run? A zombie (killed, not yet reaped by its parent) does not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, another user's
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in ("Z", "X")


def remove_stale_partials(directory: str | os.PathLike) -> list[Path]:
    """Delete, under ``directory``, the temporaries of :func:`atomic_path` whose writer is dead.

    Only files named by this module, written on this host by a process that no longer runs, are
    removed (a temporary of another host cannot be judged and is left). Returns what was removed.
    """
    removed = []
    directory = Path(directory)
    if not directory.is_dir():
        return removed
    for p in directory.rglob(".*.partial"):
        m = _PARTIAL.match(p.name)
        if m and m["host"] == _HOST and not _alive(int(m["pid"])) and p.is_file() and not p.is_symlink():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


def is_disk_full(exc: BaseException | None) -> bool:
    """True if ``exc`` or an exception it was raised from is ENOSPC / EFBIG / EDQUOT."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
            return True
        text = str(exc)
        if "No space left" in text or "File too large" in text or "Disk quota" in text:
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def free_bytes(path) -> int | None:
    """Bytes an unprivileged writer may still use on the file system of ``path`` (None: unknown)."""
    try:
        st = os.statvfs(path)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


def disk_full(exc: BaseException | None, free: int | None, below: int) -> bool:
    """``exc`` says the disk is full (:func:`is_disk_full`), or ``free`` bytes are fewer than ``below``."""
    return is_disk_full(exc) or (free is not None and free < below)


# ------------------------------------------------------------------------------------ ours or not
def _h5_root(path: Path):
    """(root attribute names, top-level member names) of an HDF5 file, or None if it is not one."""
    try:
        with open(path, "rb") as f:
            if f.read(8) != b"\x89HDF\r\n\x1a\n":
                return None
        import h5py  # here: h5py only when a file's kind must be judged (every command imports this module)
        with h5py.File(path, "r") as h5:
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in h5.attrs.items()}
            return attrs, set(h5.keys())
    except (OSError, ValueError):
        return None


def _json_format(path: Path) -> str | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    fmt = data.get("format") if isinstance(data, dict) else None
    return fmt if isinstance(fmt, str) else None


def _is_run_store(path: Path) -> bool:
    root = _h5_root(path)
    return bool(root and "format_version" in root[0] and "scene" in root[0] and "frames" in root[1])


def _is_fields(path: Path) -> bool:
    root = _h5_root(path)
    return bool(root and str(root[0].get("format", "")).startswith("dcw-fields"))


def _is_solution(path: Path) -> bool:
    root = _h5_root(path)
    return bool(root and {"integrator", "verdict", "scene"} <= set(root[0]) and "fields" in root[1])


def _is_xdmf(path: Path) -> bool:
    """An XDMF sidecar of ours: it describes (by name) an HDF5 fields file of ours next to it."""
    try:
        head = path.read_bytes()[:1 << 16].decode("utf-8", "replace")
    except OSError:
        return False
    if "<Xdmf" not in head:
        return False
    if "dcw-fields" in head:
        return True
    names = set(re.findall(r">([^<>:/]+\.h5):/", head))
    return bool(names) and all(_is_fields(path.parent / n) for n in names)


def _text_starts(marker: str):
    def recognise(path: Path) -> bool:
        try:
            with open(path, "rb") as f:
                return f.read(len(marker)).decode("utf-8", "replace") == marker
        except OSError:
            return False
    return recognise


def _json_kind(prefix: str):
    return lambda path: (_json_format(path) or "").startswith(prefix)


#: kind -> recogniser(path) -> bool: may an existing file at the output be replaced by this kind?
KINDS = {
    "run store": _is_run_store,
    "fields": _is_fields,
    "solution": _is_solution,
    "xdmf": _is_xdmf,
    "contact table": _text_starts("# dcw contact table"),
    "ladder": _json_kind("dcw-ladder"),  # (before "json": a ladder is named as such)
    "json": _json_kind("dcw-"),
}


def is_ours(path: str | os.PathLike, kind: str) -> bool:
    """Is the existing file ``path`` one that dcw wrote, of ``kind`` (a key of :data:`KINDS`)?"""
    if kind not in KINDS:
        raise ValueError(f"unknown output kind {kind!r}; one of {', '.join(KINDS)}")
    path = Path(path)
    return path.is_file() and KINDS[kind](path)


def kind_of(path: str | os.PathLike) -> str | None:
    """The kind (:data:`KINDS`) of a file that dcw wrote at ``path``; None for anything else."""
    path = Path(path)
    return next((kind for kind, recognise in KINDS.items() if path.is_file() and recognise(path)), None)


def guard_output(out: str | os.PathLike, inputs, kind: str = "json", key: str = "--out") -> Path:
    """Refuse an output that would destroy data; return the path to write (links resolved).

    The one output guard of the command line and the Python API. Raises :class:`DemInputError`
    (CLI exit 2, one line naming ``key`` and the path) when ``out`` resolves — after symlinks,
    ``..`` and ``./`` — to one of ``inputs``; when it is a directory; or when it exists and is not
    a file of ``kind`` that dcw wrote (see :data:`KINDS`): a file of another kind of ours (a run
    store, a status) is never replaced by this one, and a file dcw did not write is never replaced
    at all. The returned path is the resolved target, so the atomic rename replaces the file a
    symlink points to rather than the link.
    """
    out = Path(out)
    target = out.resolve()  # follows symlinks, removes .. and ./ (non-strict: may not exist)
    for inp in inputs:
        inp = Path(inp)
        same = target == inp.resolve()
        if not same and target.exists() and inp.exists():
            with contextlib.suppress(OSError):
                same = os.path.samefile(target, inp)  # hard links, bind mounts
        if same:
            raise DemInputError(f"{key} {out}: is the input {inp} (the same file once links and '..' are "
                                f"resolved); writing it would destroy the input; choose another output path")
    if target.is_dir():
        raise DemInputError(f"{key} {out}: is a directory; give a file path")
    if target.exists() and not is_ours(target, kind):
        other = kind_of(target)
        if other is not None:
            raise DemInputError(f"{key} {out}: is a {other} file written by dcw, and a {kind} file never replaces "
                                f"one of another kind; it is left as it is — choose another path")
        raise DemInputError(f"{key} {out}: exists and is not a {kind} file written by dcw; it is left as it is — "
                            f"choose another path, or move the file away first")
    return target


def refuse_links(directory: str | os.PathLike, names, key: str) -> None:
    """Refuse a symbolic link at ``directory/name``, for each of ``names`` (what dcw keeps there: its
    lock, status, results, subdirectories): writing or deleting through it would reach a file or a
    directory elsewhere. One line naming the link and where it points (:class:`DemInputError`)."""
    for name in names:
        path = Path(directory) / name
        if path.is_symlink():
            try:
                to = os.readlink(path)
            except OSError:
                to = "?"
            raise DemInputError(f"{key} {directory}: {path} is a symbolic link (to {to}) where dcw keeps a file or "
                                f"directory of its own; it is not followed and nothing was changed — remove the "
                                f"link and run again")


# ------------------------------------------------------------------------------------ locks
def _holder_text() -> str:
    return json.dumps({"format": "dcw-lock 1", "pid": os.getpid(), "host": socket.gethostname(),
                       "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                       "command": " ".join(sys.argv)[:300]})


def lock_holder(directory: str | os.PathLike) -> dict:
    """What the lock file of ``directory`` says about its (last) holder; {} if nothing readable."""
    try:
        fd = os.open(Path(directory) / LOCK_FILE, os.O_RDONLY | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return {}
    try:
        return _read_lock_fd(fd) if stat.S_ISREG(os.fstat(fd).st_mode) else {}
    finally:
        os.close(fd)


#: s: how long a lock whose recorded holder is dead may still be held by that holder's exiting
#: children (forked workers share the lock until they are gone)
DEAD_HOLDER_GRACE_S = 15.0


def _holder_is_dead(directory) -> bool:
    h = lock_holder(directory)
    if h.get("host") != socket.gethostname() or not isinstance(h.get("pid"), int):
        return False
    return not _alive(h["pid"])


def _flock_or_wait_for_the_dead(fd: int, directory) -> None:
    """flock ``fd``; if the holder named in the lock file is dead, wait (DEAD_HOLDER_GRACE_S at most)
    for its children to let go. Raises BlockingIOError when a live process holds the lock."""
    deadline = time.monotonic() + DEAD_HOLDER_GRACE_S
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            if not _holder_is_dead(directory) or time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def _read_lock_fd(fd: int) -> dict:
    try:
        data = json.loads(os.pread(fd, 1 << 16, 0).decode())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _open_lock_file(path: Path, key: str) -> int:
    """Open (create) the lock file ``path`` without following a link; refuse anything but a lock
    file of its own: a symbolic link, a second name of another file (a hard link), a non-file, or a
    file holding something else than a lock record of ours (its content would be replaced)."""
    refuse_links(path.parent, (path.name,), key)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # became a link after the check above
            refuse_links(path.parent, (path.name,), key)
        raise
    st = os.fstat(fd)
    why = None
    if not stat.S_ISREG(st.st_mode):
        why = "is not a regular file"
    elif st.st_nlink != 1:
        why = f"has {st.st_nlink - 1} other name(s) (a hard link to another file)"
    elif st.st_size and not str(_read_lock_fd(fd).get("format", "")).startswith("dcw-lock"):
        why = "holds something else than a lock record of dcw"
    if why:
        os.close(fd)
        raise DemInputError(f"{key} {path.parent}: {path} {why}, where dcw keeps its lock file; it was left as it "
                            f"is and nothing was changed — move it away and run again")
    return fd


def _record_holder(fd: int) -> None:
    """Write who holds the lock (pid, host, start, command) into its file, once the flock is ours."""
    os.ftruncate(fd, 0)
    os.pwrite(fd, _holder_text().encode(), 0)


@contextlib.contextmanager
def waiting_lock(directory: str | os.PathLike, on_wait=None, key: str = "directory"):
    """Hold the exclusive lock of ``directory`` (created if needed), waiting while another process
    holds it; ``on_wait(holder)`` is called once if it has to wait (``holder``: what the lock file
    says). For work that a second process should wait for rather than redo (a shared preparation)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    fd = _open_lock_file(directory / LOCK_FILE, key)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if on_wait is not None:
                on_wait(lock_holder(directory))
            fcntl.flock(fd, fcntl.LOCK_EX)
        _record_holder(fd)
        yield directory
    finally:
        os.close(fd)


@contextlib.contextmanager
def directory_lock(directory: str | os.PathLike, what: str, key: str = "output"):
    """Hold the exclusive lock of ``directory`` (created if needed) while the block runs.

    A second process is refused at once with one line naming the holder (pid, host, start time):
    :class:`DemInputError`, exit 2. The kernel releases an ``flock`` when its holder dies, so the
    lock of a killed process is taken over without anyone removing a file. (On NFS, ``flock`` is
    emulated with byte-range locks by Linux clients; it holds between hosts of one cluster.)
    """
    path = Path(directory) / LOCK_FILE
    fd = _open_lock_file(path, key)
    try:
        try:
            _flock_or_wait_for_the_dead(fd, directory)
        except BlockingIOError:
            h = lock_holder(directory)
            raise DemInputError(
                f"{key} {directory}: in use by another {what} (pid {h.get('pid', '?')} on host "
                f"{h.get('host', '?')}, started {h.get('started_utc', '?')}); wait for it to finish, or "
                f"stop it, and run again") from None
        _record_holder(fd)
        yield path
    finally:
        os.close(fd)  # releases the flock

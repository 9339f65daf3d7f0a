"""Safe output: atomic file writes that keep the user's file modes, and a lock per output folder.

* :func:`atomic_path` -- write to a temporary file in the target folder, then rename over the target:
  a crash or a refused input never leaves a half-written file behind. The result has the mode the user
  expects: a new file ``0o666 & ~umask`` (as ``open()`` would give), a replaced file its old mode.
* :func:`folder_lock` -- every command that writes a folder holds this exclusive, non-blocking lock on it,
  so two agglo processes never interleave their files in one folder.
* :func:`check_new_or_own` -- a command that writes files of fixed names into a folder refuses one that
  holds files but no lock file of agglo's: it never writes among (or over) a user's own files.
"""
import errno
import json
import os
import re
import stat
import tempfile
from contextlib import contextmanager

from .errors import InputError

LOCK_NAME = ".agglo.lock"           # the lock of a folder agglo owns: a run, an import, a report
SHARED_LOCK_NAME = ".agglo-shared.lock"   # the lock of a user's folder agglo writes into (an export, a case)
_HELD = {}          # (real path, lock name) -> nesting depth of the folder locks this process holds


def umask():
    """The process's current umask (read without changing it for longer than the call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def target_mode(path):
    """The permission bits a write to ``path`` should leave: the existing file's, else ``0o666 & ~umask``. A
    link is replaced by the file, not written through, so the file it names lends it no mode."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is None or stat.S_ISLNK(st.st_mode):
        return 0o666 & ~umask()
    return stat.S_IMODE(st.st_mode)


def make_folders(path):
    """Create folder ``path`` and its missing parents; if that fails (a name too long, no permission), remove
    the parents it created (they are empty: nothing is left of a refused command) and raise one line."""
    made = []
    head = os.path.abspath(path)
    if os.path.islink(head) and not os.path.exists(head):
        raise InputError(f"cannot create the folder {path}: a link (to nothing) of that name is there")
    while not os.path.lexists(head):
        made.append(head)
        head = os.path.dirname(head)
    try:
        for d in reversed(made):
            os.mkdir(d)
    except OSError as e:
        for d in made:
            try:
                os.rmdir(d)
            except OSError:
                pass
        raise InputError(f"cannot create the folder {path}: {e.strerror}") from None


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success rename it to ``path``, else delete it.

    ``mkstemp`` creates the temporary file 0600; before the rename it gets :func:`target_mode`, so a new
    file follows the umask and a replaced file keeps its mode.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".part", dir=folder)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, target_mode(path))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_text(path, text):
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)


def write_texts(files):
    """Write the files {path: text} all or none: each is staged beside its target first, and only when every
    one is staged are they renamed into place (a folder that cannot be written, a full disk: every target is
    left as it was)."""
    from contextlib import ExitStack
    with ExitStack() as stack:
        for path, text in files.items():
            with open(stack.enter_context(atomic_path(path)), "w", encoding="utf-8") as f:
                f.write(text)


def json_text(obj, indent=2, other=None):
    """``obj`` as JSON (numpy arrays and numbers as lists and numbers; ``other``: how to write any other
    object, else TypeError), with every -0.0 written as 0 (a zero result is no signed quantity: a tally that
    never moved, a rebound speed of a body at rest)."""
    return json.dumps(_no_signed_zero(obj), indent=indent, default=other or _jsonable)


def _no_signed_zero(x):
    if isinstance(x, float):
        return x + 0.0
    if isinstance(x, dict):
        return {k: _no_signed_zero(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_no_signed_zero(v) for v in x]
    if type(x).__module__ == "numpy" and hasattr(x, "tolist"):
        return _no_signed_zero(x.tolist())
    return x


def write_json(path, obj):
    write_text(path, json_text(obj) + "\n")


def _jsonable(x):
    import numpy as np
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


_PID_LINE = re.compile(rb"^(\d{1,10}\n)?$")      # what folder_lock writes into its lock file: a pid, or nothing


def own_lock(path, name=LOCK_NAME):
    """True if folder ``path`` holds a lock file of agglo's: a regular file (not a link) named ``name`` whose
    content is empty or one pid line, as :func:`folder_lock` writes it."""
    lock = os.path.join(path, name)
    try:
        st = os.lstat(lock)
        if not stat.S_ISREG(st.st_mode) or st.st_size > 11:
            return False
        with open(lock, "rb") as f:
            return bool(_PID_LINE.match(f.read()))
    except OSError:
        return False


def check_new_or_own(path, flag="--out"):
    """Refuse (one line, nothing written) a folder ``path`` that holds files but no lock file of agglo's
    (:func:`own_lock`): the files a command writes there would fall among, or over, a user's own. A new or
    empty folder, or one agglo wrote before, is accepted."""
    path = os.fspath(path)
    if os.path.isdir(path) and any(e != LOCK_NAME for e in os.listdir(path)) and not own_lock(path):
        raise InputError(f"{flag} {path} holds files agglo did not write (no {LOCK_NAME} of agglo's); choose a new "
                         "or empty folder: agglo never writes among a user's files")


def physical_memory():
    """Bytes of this machine's physical memory (2^40 where the system does not say): what a size check of a
    scene's or a grid's arrays compares with."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 2 ** 40


def check_new_file(path, flag):
    """Refuse (one line, InputError) a path that is empty, a folder, in a folder that does not exist, or where a
    file or link already is: a command that writes one file there never overwrites one it did not create."""
    folder = os.path.dirname(os.path.abspath(path)) if path else ""
    if not path or os.path.isdir(path) or not os.path.isdir(folder):
        why = (" (this is a folder)" if path and os.path.isdir(path) else
               f" ({folder} is not a folder)" if path else "")
        raise InputError(f"{flag} {path!r}: give a file path in an existing folder{why}")
    if os.path.lexists(path):
        what = "a link (to nothing) of that name exists" if not os.path.exists(path) else "the file exists"
        raise InputError(f"{flag} {path}: {what}; give a new path (agglo never overwrites a file it did not create)")
    if len(os.fsencode(os.path.basename(path))) > 255:
        raise InputError(f"{flag} {path[:40]}...: the file name is longer than 255 bytes, the most a file system takes")


def writer_of(path):
    """The pid (text) of the process that holds :func:`folder_lock` on ``path``, or None when none does (or
    ``path`` has no agglo lock file): a reader refuses a folder that a run is still writing."""
    import fcntl
    lock = os.path.join(os.fspath(path), LOCK_NAME)
    if _HELD.get((os.path.realpath(os.fspath(path)), LOCK_NAME)) or not own_lock(path):
        return None
    try:
        fd = os.open(lock, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        return _flock_or_holder(fd, fcntl.LOCK_SH)
    finally:
        os.close(fd)


def _flock_or_holder(fd, mode):
    """Take ``fcntl.flock`` ``mode`` on the lock file ``fd`` without waiting: None once taken, else the pid
    (text) that its holder wrote into it."""
    import fcntl
    try:
        fcntl.flock(fd, mode | fcntl.LOCK_NB)
    except OSError as e:
        if e.errno not in (errno.EWOULDBLOCK, errno.EACCES):
            raise
        return os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
    return None


@contextmanager
def folder_lock(path, shared=False):
    """Create folder ``path`` if needed and hold an exclusive lock on it for the ``with`` block.

    The lock is ``fcntl.flock`` (non-blocking) on ``path/.agglo.lock``, which holds the owner's pid; the
    kernel releases it when the process ends, however it ends, so a stale file never blocks. Held by
    another process: :class:`~agglo.errors.InputError` with one line naming the folder and that pid. The
    lock file stays in the folder (removing it would race with the next locker). Re-entrant within a
    process (a nested ``folder_lock`` of a folder already held just runs). Yields the folder's path.

    ``shared``: the folder is a user's that agglo writes some files into (an export's ``--out``, an OpenFOAM
    case). Its lock is then ``path/.agglo-shared.lock``, which does not mark the folder as agglo's: the
    ``.agglo.lock`` that :func:`check_new_or_own` accepts is left only by the commands that own the whole
    folder, so a user's folder an export wrote into is not taken for a run's afterwards.
    """
    import fcntl
    path = os.fspath(path)
    name = SHARED_LOCK_NAME if shared else LOCK_NAME
    key = (os.path.realpath(path), name)
    if _HELD.get(key):
        _HELD[key] += 1
        try:
            yield path
        finally:
            _HELD[key] -= 1
        return
    make_folders(path)
    if not os.path.isdir(path):
        raise InputError(f"{path} is not a folder")
    if shared and (owner := writer_of(path)):
        raise InputError(f"{path} is being written by another agglo process (pid {owner}); "
                         "wait for it or choose another folder")
    lock = os.path.join(path, name)
    if os.path.lexists(lock) and not own_lock(path, name):
        raise InputError(f"{path}: its {name} was not written by agglo (a link, a folder, or other content); "
                         "refusing to write into it (choose another folder)")
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o666)
    except OSError as e:
        raise InputError(f"cannot write into the folder {path}: {e.strerror}") from None
    try:
        owner = _flock_or_holder(fd, fcntl.LOCK_EX)
        if owner:
            raise InputError(f"{path} is being written by another agglo process (pid {owner}); "
                             "wait for it or choose another folder")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _HELD[key] = 1
        try:
            yield path
        finally:
            del _HELD[key]
    finally:
        os.close(fd)  # closing the descriptor releases the flock

"""Writing output: files and whole run folders atomically, and checking where they go first.

- :func:`atomic_write`: one file through a temporary file in the same folder and a rename.
- :func:`replace_folder`: a run folder is written complete under a temporary name beside
  it and then put in place by one rename (an exchange with the old folder where the
  system has one, Linux ``renameat2(RENAME_EXCHANGE)``), so a reader sees the old folder
  (metrics.json and timeseries.parquet of the previous run) or the new one, never a mix.
  Temporaries left by a killed process (``.<name>.<pid>.partial``, ``.<file>.*.tmp``)
  are removed when their process is gone.
- :func:`check_output`: before anything is simulated, the output location must be, or be
  creatable as, a writable folder with room for the estimated bytes; names must be
  valid (no NUL, components of at most 255 bytes).
"""

from __future__ import annotations

import ctypes
import errno
import os
import re
import shutil
import tempfile
from pathlib import Path

from .errors import NscliError, short

#: longest file or folder name most file systems take [bytes]
NAME_MAX = 255
#: extra room asked for beyond the estimate [bytes]
SPACE_MARGIN = 1 << 20


class OutputError(NscliError):
    """The output location cannot take the results."""

    def __init__(self, path: str | Path, message: str) -> None:
        self.file, self.message = _printable(str(path)), message
        super().__init__(f"{self.file}: {message}")


def _printable(text: str) -> str:
    return text.replace("\x00", "\\0")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale_files(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _owner_pid(name: str, prefix: str) -> int | None:
    """The pid in ``<prefix><pid>.<rest>``, or None."""
    head = name[len(prefix):].split(".", 1)[0]
    return int(head) if head.isdigit() else None


def _clean_stale_files(path: Path) -> None:
    """Remove ``.<name>.<pid>.*.tmp`` of ``path`` whose process is gone (and the pid-less
    ``.<name>.*.tmp`` of earlier nscli versions)."""
    prefix = f".{path.name}."
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return
    for e in entries:
        if e.name.startswith(prefix) and e.name.endswith(".tmp") and e.is_file(follow_symlinks=False):
            pid = _owner_pid(e.name, prefix)
            if pid is None or not _alive(pid):
                try:
                    os.unlink(e.path)
                except OSError:
                    pass


def _clean_stale_folders(folder: Path) -> None:
    prefix = f".{folder.name}."
    try:
        entries = list(os.scandir(folder.parent))
    except OSError:
        return
    for e in entries:
        if e.name.startswith(prefix) and e.name.endswith((".partial", ".old")) and e.is_dir(follow_symlinks=False):
            pid = _owner_pid(e.name, prefix)
            if pid is not None and not _alive(pid):
                shutil.rmtree(e.path, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two paths (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def replace_folder(folder: Path, files: dict[str, bytes]) -> None:
    """Make ``folder`` hold exactly ``files`` (name -> bytes), all at once (see the module doc).

    Whatever else the old folder held (a recording or figures of the previous run) goes
    with it: the folder is one run."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    _clean_stale_folders(folder)
    stage = Path(tempfile.mkdtemp(prefix=f".{folder.name}.{os.getpid()}.", suffix=".partial", dir=folder.parent))
    try:
        os.chmod(stage, 0o777 & ~_umask())
        for name, data in files.items():
            with open(stage / name, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(stage / name, 0o666 & ~_umask())
        if not folder.exists():
            os.rename(stage, folder)
            return
        if not folder.is_dir() or folder.is_symlink():
            raise OutputError(folder, "exists and is not a folder; remove it or choose another --out")
        if _exchange(stage, folder):  # stage now holds the old run
            shutil.rmtree(stage, ignore_errors=True)
            return
        old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.{os.getpid()}.", suffix=".old", dir=folder.parent))
        os.rename(folder, old / "run")  # no exchange here: a moment without the folder, never a mix
        os.rename(stage, folder)
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


#: a name that becomes a folder below --out (scenario names, suite run names): no
#: separators, not "." or "..", not hidden
FOLDER_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
FOLDER_NAME_MAX = 100


def folder_name_problem(name: str) -> str | None:
    """Why ``name`` cannot be a results folder name below --out, or None if it can."""
    if not FOLDER_NAME.match(name):
        return (f"must be a folder name (letters, digits, _ . -, not starting with . or -), got {short(name)}: "
                "it names the results folder below --out")
    if len(name) > FOLDER_NAME_MAX:
        return f"has {len(name)} characters; a folder name may have at most {FOLDER_NAME_MAX}"
    return None


def check_name(path: Path) -> None:
    """No NUL, no component longer than :data:`NAME_MAX` bytes."""
    text = str(path)
    if "\x00" in text:
        raise OutputError(path, "the output path contains a NUL character")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise OutputError(path, f"the name {part[:40]!r}... has {len(os.fsencode(part))} bytes; "
                                    f"file systems take at most {NAME_MAX}")


def check_output(root: Path, need_bytes: int = 0, children: tuple[str, ...] = (), what: str = "--out") -> None:
    """Check, before simulating, that ``root`` is or can be a writable folder with room for
    ``need_bytes``; ``children`` are the sub-paths that will be written below it.

    Nothing is left behind: folders created for the probe are removed again."""
    root = Path(root)
    check_name(root)
    for c in children:
        check_name(root / c)
    existing = root
    while not existing.exists():
        if existing.is_symlink():
            raise OutputError(existing, "is a dangling symbolic link")
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        why = "is a file, not a folder" if existing == root else f"lies below {existing}, which is a file, not a folder"
        raise OutputError(root, f"{why}; choose another {what}")
    for c in children:  # a run folder's path must not run into a file either
        p = root
        for part in Path(c).parts:
            p = p / part
            if p.exists() and not p.is_dir():
                raise OutputError(p, f"is a file where a results folder goes; remove it or choose another {what}")
    created = []
    p = root
    while not p.exists():
        created.append(p)
        p = p.parent
    try:
        root.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".nscli-probe.", dir=root)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(root, f"cannot write results here: {exc.strerror or exc}") from None
    finally:
        for made in created:  # the probe leaves nothing behind
            try:
                made.rmdir()
            except OSError:
                pass
    free = shutil.disk_usage(existing).free
    if need_bytes and free < need_bytes + SPACE_MARGIN:
        raise OutputError(root, f"has {free / 1e6:.1f} MB free; the results need about {need_bytes / 1e6:.1f} MB")


__all__ = ["NAME_MAX", "OutputError", "atomic_write", "check_name", "check_output", "replace_folder"]

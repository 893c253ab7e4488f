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

Symbolic links: a path the user names (``--out DIR``, ``--json FILE``, ``--dir``, a run
folder given to ``nscli plot``) is taken as given, links included: ``--out`` may be a link
to a folder elsewhere, a FILE that is a link has the file it points to written
(:func:`named_file`). Nothing nscli adds below such a path (``<scenario>/<method>/``,
``comparison.csv``, ``runs/<run-id>/``, ``figures/``, a baseline) may be a link: the results
would land outside the folder the user named. :func:`check_links` refuses them before
anything is simulated, and :func:`atomic_write` / :func:`replace_folder` given ``root``
again when they write.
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


def atomic_write(path: Path, data: bytes, root: Path | None = None, what: str = "--out") -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder.

    ``root``: the folder the user named that ``path`` lies below; no component of ``path``
    below it may be a symbolic link (:func:`check_links`), checked before anything is written."""
    path = Path(path)
    if root is not None:
        check_links(root, (_relative(root, path, what),), what=what)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = new_temp_file(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def new_temp_file(path: Path) -> tuple[int, Path]:
    """A new, empty temporary file beside ``path`` for a writer that renames it onto ``path``
    (``.<name>.<pid>.<random>.tmp``, the usual mode): (open descriptor, its path).

    Made with O_EXCL by :func:`tempfile.mkstemp`, never at a name that exists: a fixed
    name (``.<name>.<pid>.tmp``) opened with ``open()`` was followed when a symbolic link
    sat there, writing the file outside the output folder and renaming the link onto
    ``path``. Stale ones of dead processes are removed first."""
    path = Path(path)
    _clean_stale_files(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
    return fd, Path(tmp)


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


def replace_folder(folder: Path, files: dict[str, bytes], root: Path | None = None, what: str = "--out") -> None:
    """Make ``folder`` hold exactly ``files`` (name -> bytes), all at once (see the module doc).

    Whatever else the old folder held (a recording or figures of the previous run) goes
    with it: the folder is one run. ``root`` as for :func:`atomic_write`; a link at
    ``folder`` itself is refused either way (it would be replaced, or written through)."""
    folder = Path(folder)
    if root is not None:
        check_links(root, (_relative(root, folder, what),), what=what)
    if folder.is_symlink():
        raise link_error(folder, what)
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
        if folder.is_symlink():
            raise link_error(folder, what)
        if not folder.is_dir():
            raise OutputError(folder, f"exists and is not a folder; remove it or choose another {what}")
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


def _link_target(p: Path) -> str:
    try:
        return _printable(os.readlink(p))
    except OSError:  # pragma: no cover - it was a link a moment ago
        return "?"


def link_error(p: Path, what: str = "--out") -> OutputError:
    """A symbolic link where nscli would write below ``what``: where it points, what to do."""
    to = _link_target(p)
    gone = "" if p.exists() else ", which does not exist"
    return OutputError(p, f"is a symbolic link (to {to}{gone}); nscli does not write through links below {what}, "
                          f"the results would land outside it: remove the link (what it points to is left alone) "
                          f"or choose another {what} ({what} itself may be a link)")


def _relative(root: Path, path: Path, what: str) -> Path:
    try:
        return Path(path).relative_to(root)
    except ValueError:
        raise OutputError(path, f"lies outside {what} {root}") from None


def check_links(root: Path, paths=(), owned=(), what: str = "--out") -> None:
    """No component of ``root/p`` below ``root`` (``root`` itself may be one) is a symbolic
    link, for each sub-path ``p`` of ``paths`` and ``owned``; and no entry of an ``owned``
    folder (one whose entries are all nscli's: a sweep's ``runs/``, ``figures/``) is one.

    Each path is looked at with lstat, component by component, never through a link."""
    root = Path(root)
    for rel in (*paths, *owned):
        rel = Path(rel)
        if rel.is_absolute() or ".." in rel.parts:
            raise OutputError(root / rel, f"lies outside {what} {root}")
        p = root
        for part in rel.parts:
            p = p / part
            if p.is_symlink():
                raise link_error(p, what)
            if not p.exists():
                break  # nothing below a missing folder
    for rel in owned:
        d = root / rel
        if not d.is_dir():
            continue
        with os.scandir(d) as entries:
            for e in entries:
                if e.is_symlink():
                    raise link_error(Path(e.path), what)


def named_file(path: Path, what: str) -> Path:
    """A file the user named (``--json FILE``, ``-o FILE``, ``--rerun FILE``), checked before
    anything runs: not a folder, its folder writable (:func:`check_output`). A symbolic link
    there is followed: the path it points to comes back (written atomically, the link kept);
    a link to nothing is refused."""
    path = Path(path)
    check_name(path)
    if path.is_symlink():
        target = Path(os.path.realpath(path))
        if not target.exists():
            raise OutputError(path, f"is a symbolic link to {_link_target(path)}, which does not exist; "
                                    f"create that file or give another {what} file")
        path = target
    if path.is_dir():
        raise OutputError(path, f"{what}: is a folder; give a file name")
    check_output(path.parent, what=f"{what} file")
    return path


def check_output(root: Path, need_bytes: int = 0, children: tuple[str, ...] = (), what: str = "--out",
                 files: tuple[str, ...] = (), owned: tuple[str, ...] = ()) -> None:
    """Check, before simulating, that ``root`` is or can be a writable folder with room for
    ``need_bytes``; ``children`` are the folders, ``files`` the files that will be written
    below it (sub-paths), ``owned`` folders whose entries are all nscli's. None of them may
    be, or lie below, a symbolic link (:func:`check_links`; ``root`` itself may be one).

    Nothing is left behind: folders created for the probe are removed again."""
    root = Path(root)
    check_name(root)
    for c in (*children, *files, *owned):
        check_name(root / c)
    existing = root
    while not existing.exists():
        if existing.is_symlink():
            raise OutputError(existing, f"is a symbolic link to {_link_target(existing)}, which does not exist; "
                                        f"create that folder, remove the link or choose another {what}")
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        why = "is a file, not a folder" if existing == root else f"lies below {existing}, which is a file, not a folder"
        raise OutputError(root, f"{why}; choose another {what}")
    check_links(root, (*children, *files), owned, what)
    for c in (*children, *owned, *(str(Path(f).parent) for f in files)):  # no folder's path runs into a file
        p = root
        for part in Path(c).parts:
            p = p / part
            if p.exists() and not p.is_dir():
                raise OutputError(p, f"is a file where a results folder goes; remove it or choose another {what}")
    for f in files:
        if (root / f).is_dir():
            raise OutputError(root / f, f"is a folder where nscli writes a file; remove it or choose another {what}")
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


__all__ = ["NAME_MAX", "OutputError", "atomic_write", "check_links", "check_name", "check_output", "link_error",
           "named_file", "new_temp_file", "replace_folder"]

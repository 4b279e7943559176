"""Output folders written completely or not at all, one writer at a time.

A command first *claims* its output folder (:func:`claim`), before any simulation: the
parent folder is created, an exclusive lock is taken on ``.<name>.lock`` beside the folder
(``fcntl.flock``: released by the kernel if the process dies), the folder is checked (absent,
empty, or replaced with ``force``) and a staging folder ``.<name>.partial-<pid>-<random>`` unique to
this process is made beside it. The command writes into the staging folder; :meth:`Claim.commit`
renames it to the output folder in one ``rename`` (atomic on one file system). Leaving the
``with`` block any other way (an error, SIGINT, SIGTERM) removes the staging folder; the lock
file is removed in every case. So a reader sees either no folder or a complete one, and two
commands aimed at one folder never mix: the later one is refused while the first holds the lock,
and after it the folder is no longer empty.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from sliding_star.scenarios.schema import ScenarioError
from sliding_star.errors import SlidingStarError

#: A scenario name: letters, digits, ``.``, ``_``, ``+``, ``-``; not starting with a dot; at most 100.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_+\-][A-Za-z0-9._+\-]{0,99}")

#: Candidates tried for a default folder name before giving up.
_DEFAULT_TRIES = 1000


class OutputError(SlidingStarError):
    """An output folder or stream that cannot be written (a file in the way, no permission, a
    read-only or full file system, a closed pipe): one line naming the path."""


def os_message(exc: OSError, path: Path | str | None = None) -> str:
    """``"PATH: reason"`` for an OS error (the path it names, else ``path``)."""
    where = exc.filename if exc.filename is not None else path
    reason = exc.strerror or str(exc)
    return f"{where}: {reason}" if where is not None else reason


def check_name(name: str, where: str) -> str:
    """A scenario name used in folder names: a name, not a path.

    Raises
    ------
    ScenarioError
        If it holds ``/``, ``..``, starts with a dot or has other characters than
        :data:`NAME_PATTERN` allows.
    """
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name) or ".." in name:
        raise ScenarioError(f"{where}: {name!r} is not a name (letters, digits, '.', '_', '+', '-'; "
                            "no '/' or '..', not starting with '.'; at most 100 characters)")
    return name


def safe_name(text: str) -> str:
    """``text`` with every character a name may not hold replaced by ``_`` (for names taken
    from file names)."""
    name = re.sub(r"[^A-Za-z0-9._+\-]", "_", text)[:100].lstrip(".") or "scenario"
    return name.replace("..", "_")


def _protected(scenario: Path | None) -> dict[Path, str]:
    """The folders no output folder may be, with what each is: the working folder and its
    parents, the scenario file's folder and its parents, the home folder and the root."""
    found: dict[Path, str] = {}
    cwd = Path.cwd().resolve()
    found[cwd] = "the working folder"
    for p in cwd.parents:
        found.setdefault(p, "a parent of the working folder")
    if scenario is not None:
        folder = Path(scenario).resolve().parent
        found.setdefault(folder, "the scenario file's folder")
        for p in folder.parents:
            found.setdefault(p, "a parent of the scenario file's folder")
    with contextlib.suppress(RuntimeError, KeyError):  # no home folder known
        found[Path.home().resolve()] = "the home folder"
    found[Path(Path.cwd().anchor or "/")] = "the root folder"
    return found


def check_out(path: Path | str, scenario: Path | None = None, what: str = "output folder",
              flag: str = "--out") -> Path:
    """An output folder that may be written (and, with ``--force``, replaced): not empty, not the
    working folder, the scenario file's folder, one of their parents, the home folder or the root.

    Parameters
    ----------
    path : Path or str
        The folder (``--out``), as given.
    scenario : Path, optional
        The scenario file being run.
    what, flag : str
        What the folder is and where it was given, for messages.

    Returns
    -------
    Path

    Raises
    ------
    ScenarioError
        One line naming the folder and what it is.
    """
    if str(path).strip() == "":
        raise ScenarioError(f"{flag} {str(path)!r}: an empty name; give the {what} a name")
    try:
        target = Path(path).resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise ScenarioError(f"{path}: cannot resolve the {what}: {exc}") from None
    what_it_is = _protected(scenario).get(target)
    if what_it_is is not None:
        raise ScenarioError(f"{path}: is {what_it_is} ({target}); refused as the {what}, which would replace "
                            "it: choose a new folder")
    return Path(path)


@dataclass
class Claim:
    """A claimed output folder: the lock held, a staging folder ready.

    Attributes
    ----------
    path : Path
        The output folder (absent or empty until :meth:`commit`, unless ``force``).
    staging : Path
        Where to write; renamed to ``path`` by :meth:`commit`.
    force : bool
        Replace a non-empty ``path`` on commit.
    """

    path: Path
    staging: Path
    force: bool = False
    committed: bool = False
    _lock_fd: int = field(default=-1, repr=False)
    _lock_path: Path | None = field(default=None, repr=False)

    def commit(self) -> Path:
        """Rename the staging folder to the output folder (replacing an empty one, or with
        ``force`` a non-empty one, which is moved aside first and then removed)."""
        old = None
        try:
            if self.path.is_dir() and any(self.path.iterdir()):
                if not self.force:
                    raise ScenarioError(f"{self.path}: folder is no longer empty; nothing written (use --force)")
                old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.old-", dir=self.path.parent))
                os.rename(self.path, old / "folder")
            os.rename(self.staging, self.path)  # an empty folder in the way is replaced
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot write the output folder: {os_message(exc)}") from None
        self.committed = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.path

    def require_space(self, nbytes: int) -> None:
        """Refuse to start when the file system of the folder has less than ``nbytes`` free.

        Raises
        ------
        OutputError
            Naming the folder, the free space and the space needed.
        """
        try:
            st = os.statvfs(self.staging)
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot check the free space: {os_message(exc)}") from None
        free = st.f_bavail * st.f_frsize
        if free < nbytes:
            raise OutputError(f"{self.path.parent}: {free / 1e6:.2f} MB free on its file system; the outputs need about "
                              f"{nbytes / 1e6:.2f} MB")

    def release(self) -> None:
        """Remove the staging folder if not committed; remove the lock file and drop the lock."""
        if not self.committed:
            shutil.rmtree(self.staging, ignore_errors=True)
        if self._lock_fd >= 0:
            with contextlib.suppress(OSError):
                if self._lock_path is not None:
                    os.unlink(self._lock_path)  # still holding the lock: nobody else has it
            os.close(self._lock_fd)
            self._lock_fd = -1


def _lock(lock_path: Path) -> int | None:
    """An exclusive lock on ``lock_path`` (the file created if needed), or None if another
    process holds it. The lock is on the file that is at ``lock_path`` now (a file removed by
    its previous holder meanwhile is opened again)."""
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


def _make_parent(parent: Path, what: str) -> list[Path]:
    """Create the parent folder of an output folder, or raise OutputError naming it; return the
    folders created (deepest first), to be removed again if nothing is written."""
    created = []
    p = parent
    while not p.exists() and not p.is_symlink() and p != p.parent:
        created.append(p)
        p = p.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{parent}: cannot hold the {what}: a file is in the way") from None
    except OSError as exc:
        raise OutputError(f"{parent}: cannot create the folder of the {what}: {os_message(exc)}") from None
    if not parent.is_dir():
        raise OutputError(f"{parent}: cannot hold the {what}: not a folder")
    return created


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders (deepest first) that are still empty."""
    for f in folders:
        try:
            f.rmdir()
        except OSError:
            return


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_stale_staging(path: Path) -> None:
    """Remove staging folders of ``path`` left by processes that were killed (SIGKILL) while
    writing it (the lock on ``path`` is held, so no live process writes them)."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.partial-(\d+)-[^/]+")
    for p in path.parent.iterdir():
        m = pattern.fullmatch(p.name)
        if m and int(m.group(1)) != os.getpid() and not _pid_alive(int(m.group(1))):
            shutil.rmtree(p, ignore_errors=True)


def _try_claim(path: Path, force: bool, what: str, default: bool) -> Claim | None:
    """Claim ``path``; None if it is taken and ``default`` (the caller tries another name)."""
    lock_path = path.with_name(f".{path.name}.lock")
    try:
        fd = _lock(lock_path)
    except OSError as exc:
        raise OutputError(f"{path.parent}: cannot write the {what} there: {os_message(exc)}") from None
    if fd is None:
        if default:
            return None
        raise ScenarioError(f"{path}: another command is writing this {what} now; choose another --out")
    claim = Claim(path, path, force, _lock_fd=fd, _lock_path=lock_path)
    try:
        if path.exists() or path.is_symlink():
            if not path.is_dir():
                raise OutputError(f"{path}: cannot write the {what}: a file is in the way")
            if any(path.iterdir()):
                if default:
                    claim.committed = True  # nothing staged yet
                    claim.release()
                    return None
                if not force:
                    raise ScenarioError(f"{path}: {what} exists and is not empty; choose another --out "
                                        "(or --force to replace it)")
        _remove_stale_staging(path)
        claim.staging = Path(tempfile.mkdtemp(prefix=f".{path.name}.partial-{os.getpid()}-", dir=path.parent))
    except OSError as exc:
        claim.committed = True
        claim.release()
        raise OutputError(f"{path}: cannot write the {what}: {os_message(exc)}") from None
    except BaseException:
        claim.committed = True
        claim.release()
        raise
    return claim


@contextlib.contextmanager
def claim(path: Path | None = None, *, parent: Path | None = None, stem: str | None = None,
          force: bool = False, what: str = "output folder", scenario: Path | None = None) -> Iterator[Claim]:
    """Claim an output folder for the ``with`` block (see the module's text).

    Parameters
    ----------
    path : Path, optional
        The folder (``--out``). Without it, a new folder ``parent/stem-YYYYmmdd-HHMMSS`` (then
        ``-2``, ``-3``, ...: the first that is free and not being written).
    parent, stem : Path, str
        Where and how to name a default folder.
    force : bool
        Replace a non-empty ``path`` (on commit).
    what : str
        What the folder is, for messages (``"run folder"``).
    scenario : Path, optional
        The scenario file being run: ``path`` may not be its folder or a parent (see :func:`check_out`).

    Raises
    ------
    ScenarioError
        The folder exists and is not empty (without ``force``), another process writes it, or it
        is a folder :func:`check_out` refuses.
    OutputError
        It cannot be written: a file in the way, no permission, a read-only file system.
    """
    if path is not None:
        path = check_out(path, scenario, what)
        if path.name in ("", ".", ".."):
            path = path.resolve()
    folder = path.parent if path is not None else Path(parent if parent is not None else ".")
    created = _make_parent(folder, what)
    try:
        c = _claim_in(path, folder, stem, force, what)
    except BaseException:
        _remove_empty(created)
        raise
    try:
        yield c
    finally:
        c.release()
        if not c.committed:
            _remove_empty(created)


def _claim_in(path: Path | None, parent: Path, stem: str | None, force: bool, what: str) -> Claim:
    """Claim ``path``, or the first free default name ``parent/stem-<time>[-n]``."""
    if path is not None:
        c = _try_claim(path, force, what, default=False)
        assert c is not None  # not a default name: taken raises
        return c
    base = f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    for n in range(1, _DEFAULT_TRIES + 1):
        c = _try_claim(parent / (base if n == 1 else f"{base}-{n}"), False, what, default=True)
        if c is not None:
            return c
    raise OutputError(f"{parent}: no free name for a new {what} ({base}-N up to N = {_DEFAULT_TRIES})")



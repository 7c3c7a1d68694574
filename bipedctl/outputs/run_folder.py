"""Run folders that never mix: claimed before the run, written atomically after it.

A run folder is written into a hidden sibling ``.<name>.partial-<pid>`` and
renamed onto its final name only once every file is complete, so a crash, a
kill or Ctrl-C while writing leaves either the previous folder or the complete
new one, never a mixture or a truncated file under its final name. An existing
non-empty folder is refused unless the caller asks to overwrite it, and default
names are claimed with an atomic ``mkdir`` so concurrent runs never share one. A
folder given by name is held by a lock file beside it while a run computes and
writes it (:func:`writer_lock`): a second writer fails at once, naming the first.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bipedctl.errors import BipedctlError

#: Prefix of the temporary sibling a folder is written into.
_PARTIAL = ".partial-"


class RunFolderError(BipedctlError):
    """An output folder or file cannot be used: a file, not empty, or not writable."""


@contextmanager
def claimed_run_folder(out: Path | None, label: str, *, overwrite: bool = False) -> Iterator[Path]:
    """:func:`claim_run_folder` for the length of a ``with`` block.

    A default folder claimed here is removed again if the block raises before
    anything was written into it, so a failed run leaves no empty folder behind.
    """
    path = claim_run_folder(out, label, overwrite=overwrite)
    try:
        if out is None:
            yield path  # a default name is this run's alone: claimed by mkdir
        else:
            with writer_lock(path):
                yield path
    except BaseException:
        if out is None and path.is_dir() and not any(path.iterdir()):
            path.rmdir()
        raise


#: A lock file without a process id yet is held for this long by its creator [s].
_LOCK_CREATION_S = 10.0


@contextmanager
def writer_lock(out: Path) -> Iterator[None]:
    """Hold ``.<name>.lock`` beside ``out`` for the block: one writer of ``out`` at a time.

    The lock file holds the writer's process id; one whose process is gone (killed)
    is taken over.

    Raises:
        RunFolderError: Another live process holds the lock, or it cannot be created.
    """
    lock = out.parent / f".{out.name}.lock"
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        while True:
            try:
                descriptor = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
                break
            except FileExistsError:
                holder = _lock_holder(lock)
                if holder is not None:
                    raise RunFolderError(
                        f"'{out}' is being written by another bipedctl process ({holder}; its"
                        f" lock is {lock})",
                        "wait for it to finish, or give this one another --out (two writers of"
                        " one folder would leave only one of their results)",
                    ) from None
                lock.unlink(missing_ok=True)  # its writer is gone
        with os.fdopen(descriptor, "w") as stream:
            stream.write(f"{os.getpid()}\n")
    except OSError as exc:
        raise RunFolderError(f"cannot create the lock '{lock}': {exc}", _WRITE_FIX) from exc
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _lock_holder(lock: Path) -> str | None:
    """Who holds ``lock`` ("pid N", alive); None if it is stale or was just removed."""
    try:
        text = lock.read_text().strip()
        age_s = time.time() - lock.stat().st_mtime
    except FileNotFoundError:
        return None
    if text.isdigit():
        return f"pid {text}" if _alive(int(text)) else None
    return "being created" if age_s < _LOCK_CREATION_S else None


def claim_run_folder(
    out: Path | None, label: str, *, overwrite: bool = False, root: Path = Path("runs")
) -> Path:
    """The folder a run will write, checked before the run starts.

    Args:
        out: The folder asked for, or None for ``runs/<label>-<date>-<time>``
            (with ``-2``, ``-3`` ... if taken), which is created empty right away
            so that no other run, even a concurrent one, can take it.
        label: Name stem of a default folder (the scenario's name).
        overwrite: Accept an existing non-empty ``out`` (replaced when the run is
            written, not before).
        root: Where default folders go.

    Raises:
        RunFolderError: ``out`` is a file, a non-empty folder without
            ``overwrite``, or its parent cannot be created or written.
    """
    if out is None:
        return _claim_default(root, label)
    check_run_folder(out, overwrite=overwrite)
    return out


def check_run_folder(out: Path, *, overwrite: bool = False) -> None:
    """Raise :class:`RunFolderError` if ``out`` cannot take a new run (:func:`claim_run_folder`)."""
    if out.exists() and not out.is_dir():
        raise RunFolderError(
            f"output folder '{out}' is an existing file", "give a folder path with --out"
        )
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise RunFolderError(
            f"output folder '{out}' exists and is not empty (an earlier run?)",
            "give another --out, or add --overwrite to replace it (its files are deleted"
            " once the new run is written)",
        )
    _check_writable(out, "output folder", "give an --out in a folder you can write")


def check_output_file(path: Path, flag: str) -> None:
    """Raise :class:`RunFolderError` unless the file ``path`` (given as ``flag``) can be written.

    Checked before the work that produces it, so a bad path fails at once.
    """
    if path.is_dir():
        raise RunFolderError(f"{flag} '{path}' is a folder", f"give {flag} a file path")
    _check_writable(path, f"{flag} file", f"give {flag} a path in a folder you can write")


def _check_writable(target: Path, label: str, fix: str) -> None:
    """Create (and remove) a folder where ``target`` would go: the only test that tells."""
    parent = _existing_ancestor(target.parent.absolute())
    try:  # permission bits do not tell for root, read-only mounts, /proc
        probe = Path(tempfile.mkdtemp(prefix=f".{target.name}.probe-", dir=parent))
        probe.rmdir()
    except OSError as exc:
        raise RunFolderError(
            f"cannot write {label} '{target}': creating a folder in '{parent}' failed"
            f" ({exc.strerror or exc})",
            fix,
        ) from exc


@contextmanager
def atomic_folder(out: Path, *, overwrite: bool = False) -> Iterator[Path]:
    """Write a folder atomically: yield a temporary sibling; on success it becomes ``out``.

    On an exception (Ctrl-C included) the temporary folder is deleted and ``out``
    is left as it was. With ``overwrite`` an existing ``out`` is replaced once the
    new folder is complete. Temporary folders of killed writers are removed.

    Raises:
        RunFolderError: As :func:`check_run_folder`.
    """
    check_run_folder(out, overwrite=overwrite)
    partial = out.parent / f".{out.name}{_PARTIAL}{os.getpid()}"
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        _remove_stale_partials(out)
        if partial.exists():
            shutil.rmtree(partial)
        partial.mkdir()
    except OSError as exc:
        raise RunFolderError(f"cannot create '{partial}': {exc}", _WRITE_FIX) from exc
    try:
        yield partial
        _move_into_place(partial, out, overwrite)
    except OSError as exc:
        shutil.rmtree(partial, ignore_errors=True)
        raise RunFolderError(f"writing output folder '{out}' failed: {exc}", _WRITE_FIX) from exc
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise


_WRITE_FIX = "check the disk has space and the folder is writable, then run again"


def _move_into_place(partial: Path, out: Path, overwrite: bool) -> None:
    """Rename the complete ``partial`` onto ``out``, replacing what was there if ``overwrite``.

    Raises:
        RunFolderError: ``out`` was filled meanwhile (by a writer that took no lock)
            and ``overwrite`` is not set: this run is kept under another name.
    """
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        kept = _claim_default(out.parent, out.name)
        os.replace(partial, kept)
        raise RunFolderError(
            f"'{out}' was written by another process while this run computed: this run is"
            f" kept in '{kept}' instead",
            "compare the two folders; give each concurrent run its own --out",
        )
    if out.is_dir() and any(out.iterdir()):
        old = out.parent / f".{out.name}.old-{os.getpid()}"
        out.rename(old)
        partial.rename(out)
        shutil.rmtree(old)
    else:
        os.replace(partial, out)  # an empty folder (a claimed default) is replaced


def _claim_default(root: Path, label: str) -> Path:
    """Create and return ``root/<label>-<date>-<time>[-n]``, the first name not taken."""
    root.mkdir(parents=True, exist_ok=True)
    base = root / f"{_safe(label)}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, count = base, 1
    while True:
        try:
            out.mkdir()
            return out
        except FileExistsError:
            count += 1
            out = base.with_name(f"{base.name}-{count}")


def _safe(label: str) -> str:
    """``label`` usable as a folder name (path separators and spaces replaced)."""
    return "".join(c if c.isalnum() or c in "-_." else "-" for c in label).strip(".") or "run"


def _existing_ancestor(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _remove_stale_partials(out: Path) -> None:
    """Delete ``.<name>.partial-<pid>`` siblings whose writer process is gone."""
    for partial in out.parent.glob(f".{out.name}{_PARTIAL}*"):
        pid = partial.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(partial, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

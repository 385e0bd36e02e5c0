# SPDX-License-Identifier: Apache-2.0
"""Output files and folders that never lose data.

Three rules, used by every command that writes:

* **Atomic writes.**  A file is written under a temporary name in its own
  folder and moved onto its final name with :func:`os.replace`, so a reader
  never sees half a file and an interrupted run leaves the old file intact.
* **A marker names what damperlab wrote.**  Each folder damperlab writes into
  holds ``.damperlab-out.json``: ``{"format": 1, "files": {name: command}}``.
  A second run of the same command replaces that command's files and removes
  the ones it no longer writes (stale run files), so
  ``damperlab dyno damper_b --out dyno_b`` can run twice.
* **Foreign files are never touched.**  An output folder holding files the
  marker does not list is refused unless ``force=True``; even then those files
  stay.  An existing output file is replaced only when the marker lists it or
  with ``force=True``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from .errors import DamperlabError

MARKER = ".damperlab-out.json"
_TMP_PREFIX = ".damperlab-tmp-"


class OutputError(DamperlabError):
    """An output path that cannot or must not be written: ``PATH: reason``."""

    def __init__(self, path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


def read_marker(folder) -> dict:
    """``{name: command}`` of the files damperlab wrote into ``folder`` (empty without a marker)."""
    p = Path(folder) / MARKER
    if not p.is_file():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        files = data["files"]
        if not isinstance(files, dict):
            raise TypeError
        return {str(k): str(v) for k, v in files.items()}
    except (OSError, ValueError, KeyError, TypeError):
        raise OutputError(p, "unreadable damperlab output marker; remove it or pass --force") from None


def _write_marker(folder: Path, files: dict):
    text = json.dumps({"format": 1, "files": dict(sorted(files.items()))}, indent=1) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX, dir=folder)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, folder / MARKER)


def _mkdir(folder: Path):
    if folder.exists() and not folder.is_dir():
        raise OutputError(folder, "exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(folder, f"cannot create the folder ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(folder, "folder is not writable")


def check_folder(path, command: str, force: bool = False) -> Path:
    """Refuse an output folder that holds files damperlab did not write (unless ``force``).

    Returns the folder as a Path; nothing is created.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OutputError(folder, "exists and is not a folder")
    if not folder.is_dir() or force:
        return folder
    ours = read_marker(folder)
    foreign = sorted(
        p.name
        for p in folder.iterdir()
        if p.name != MARKER and not p.name.startswith(_TMP_PREFIX) and p.name not in ours
    )
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise OutputError(
            folder,
            f"folder holds files damperlab did not write ({shown}); choose an empty or "
            "new folder, or pass --force (those files are kept)",
        )
    return folder


class OutputFolder:
    """Stage a command's files in a hidden folder, then move them in at :meth:`commit`.

    Use as a context manager: files written into :attr:`stage` appear in the
    output folder only when the block ends without an exception.

    Parameters
    ----------
    path : str or Path
        The output folder (created when missing).
    command : str
        The command writing it (``"dyno"``); stale files of this command are removed.
    force : bool
        Write into a folder that holds files damperlab did not write (they are kept).
    """

    def __init__(self, path, command: str, force: bool = False):
        self.folder = check_folder(path, command, force)
        self.command = command
        _mkdir(self.folder)
        try:
            self.stage = Path(tempfile.mkdtemp(prefix=_TMP_PREFIX, dir=self.folder))
        except OSError as exc:
            raise OutputError(self.folder, f"cannot write into the folder ({exc.strerror or exc})") from None

    def final(self, name: str) -> Path:
        """Where ``name`` will be once committed."""
        return self.folder / name

    def commit(self) -> list:
        """Move the staged files in, drop this command's stale files, update the marker."""
        ours = read_marker(self.folder)
        written = sorted(p.name for p in self.stage.iterdir() if p.is_file())
        for name in written:
            dest = self.folder / name
            if dest.is_dir():
                raise OutputError(dest, "is a folder; cannot replace it with a file")
            os.replace(self.stage / name, dest)
        for name, cmd in list(ours.items()):
            if cmd == self.command and name not in written:
                with contextlib.suppress(FileNotFoundError):
                    (self.folder / name).unlink()
                del ours[name]
        ours.update(dict.fromkeys(written, self.command))
        _write_marker(self.folder, ours)
        shutil.rmtree(self.stage, ignore_errors=True)
        return [self.folder / n for n in written]

    def abort(self):
        shutil.rmtree(self.stage, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.abort()
        return False


def check_file(path, command: str, force: bool = False) -> Path:
    """Refuse to replace a file damperlab did not write (unless ``force``); nothing is created."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(path, "is a folder; give a file name")
    if path.exists() and not force and read_marker(path.parent).get(path.name) is None:
        raise OutputError(path, "exists and was not written by damperlab; choose another name or pass --force")
    return path


@contextlib.contextmanager
def output_file(path, command: str, force: bool = False):
    """Yield a temporary path beside ``path`` (same suffix); on success move it onto ``path``.

    The file is recorded in the folder's marker so that the next run of any
    damperlab command may replace it.
    """
    path = check_file(path, command, force)
    folder = path.parent
    _mkdir(folder)
    try:
        fd, tmp = tempfile.mkstemp(prefix=_TMP_PREFIX, suffix=path.suffix, dir=folder)
    except OSError as exc:
        raise OutputError(path, f"cannot write into {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    ours = read_marker(folder)
    ours[path.name] = command
    _write_marker(folder, ours)


__all__ = ["MARKER", "OutputError", "OutputFolder", "check_folder", "check_file", "output_file", "read_marker"]

"""Output folders that arti3d may replace: only what it wrote itself, never a user's file.

Every folder that ``arti3d run`` / ``arti3d demo`` fills holds a marker, :data:`MARKER_NAME`, listing each
file arti3d wrote there (paths relative to the folder). Replacing such a folder (``--overwrite``) removes only
the listed files; a folder holding anything else (an unlisted file, an empty folder of the user's, the input
video) is refused with a one-line :class:`~arti3d.errors.InputError`. A sub-folder holding its own marker and
nothing else is arti3d's too (a batch run's folder per video, the demo's ``real/``): it is accepted, and left
as it is when the folder around it is replaced.

Files are first written into a temporary sibling ``.<name>.tmp-<pid>-<random>`` (:func:`staged_output`).
A new output folder is that temporary folder renamed, atomically; an existing one (empty, or arti3d's own)
keeps its inode and permissions and receives the new files by renames, after a merged marker (old and new
files) was written so that a crash half-way still leaves a folder arti3d may replace. A run killed with
SIGKILL leaves its temporary folder behind: the next run into the same folder removes it when the process
named in it is gone (and says so), or reports it when that process still runs.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from arti3d.errors import InputError
from arti3d.io.atomic import write_json_atomic

__all__ = ["MARKER_NAME", "add_outputs", "check_output_folder", "clean_inner_leftovers", "clean_leftovers",
           "foreign_entries", "is_output_folder", "owned_files", "record_outputs", "staged_output",
           "writable_location"]

_LOG = logging.getLogger(__name__)

#: The marker file of an arti3d output folder.
MARKER_NAME = ".arti3d-outputs.json"
_MARKER_FORMAT = "arti3d-outputs-v1"


# --------------------------------------------------------------------------------------------- the marker
def owned_files(folder: Path) -> set[str]:
    """The relative paths the folder's marker lists (empty when there is no readable marker)."""
    try:
        doc = json.loads((folder / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return set()
    files = doc.get("files") if isinstance(doc, dict) and doc.get("format") == _MARKER_FORMAT else None
    if not isinstance(files, list):
        return set()
    return {f for f in files if isinstance(f, str) and _is_relative_name(f)}


def _is_relative_name(name: str) -> bool:
    parts = Path(name).parts
    return bool(parts) and not Path(name).is_absolute() and ".." not in parts


def _write_marker(folder: Path, files: Iterable[str]) -> None:
    write_json_atomic(folder / MARKER_NAME, {"format": _MARKER_FORMAT, "files": sorted(set(files))})


def _files_below(folder: Path) -> list[str]:
    """Every non-folder entry below ``folder`` (symlinks not followed), relative, marker excluded."""
    out = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        for name in files + [d for d in dirs if (Path(root) / d).is_symlink()]:
            rel = (base / name).as_posix()
            if rel != MARKER_NAME:
                out.append(rel)
    return sorted(out)


def is_output_folder(folder: Path) -> bool:
    """True when ``folder`` (not a symlink) holds arti3d's marker and nothing that arti3d did not write."""
    return (not folder.is_symlink() and folder.is_dir() and bool(owned_files(folder))
            and not foreign_entries(folder, limit=1))


def foreign_entries(folder: Path, limit: int | None = None) -> list[str]:
    """Entries of ``folder`` that arti3d did not write: unlisted files, and folders holding none of its files
    (folders end with ``/``) unless they are arti3d output folders themselves (:func:`is_output_folder`). At
    most ``limit`` are returned; a folder without a marker is not walked (every entry in it is foreign), so
    checking a large folder of the user's costs one listing."""
    owned = owned_files(folder)
    if not owned:
        names = sorted(e.name + ("/" if e.is_dir() and not e.is_symlink() else "") for e in folder.iterdir()
                       if e.name != MARKER_NAME)
        return names[:limit]
    implied = {p.as_posix() for f in owned for p in Path(f).parents if p != Path(".")}
    foreign: list[str] = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        for name in files + [d for d in dirs if (Path(root) / d).is_symlink()]:
            rel = (base / name).as_posix()
            if rel != MARKER_NAME and rel not in owned:
                foreign.append(rel)
        for d in list(dirs):
            rel = (base / d).as_posix()
            if rel not in implied and not (Path(root) / d).is_symlink():
                dirs.remove(d)  # below: arti3d's own folder, or foreign as a whole: no need to walk it here
                if not is_output_folder(Path(root) / d):
                    foreign.append(rel + "/")
        if limit is not None and len(foreign) >= limit:
            break
    return sorted(foreign)[:limit]


# --------------------------------------------------------------------------------------------- checks
def _process_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OSError:
        return True
    return True


def clean_leftovers(out: Path) -> list[Path]:
    """Remove the temporary siblings of ``out`` left by killed runs (their process is gone); returns them.

    Temporary folders of a process that still runs are reported with a warning and kept."""
    removed: list[Path] = []
    parent = out.parent
    if not parent.is_dir():
        return removed
    pattern = re.compile(rf"\.{re.escape(out.name)}\.(tmp|check)-(\d+)-.+")
    legacy = re.compile(rf"\.{re.escape(out.name)}\.(tmp|old)-[^-]+")
    try:
        siblings = sorted(parent.iterdir())
    except OSError:
        return removed
    for sibling in siblings:
        match = pattern.fullmatch(sibling.name)
        if match is None:
            if legacy.fullmatch(sibling.name) and sibling.is_dir():
                _LOG.warning("%s: temporary folder of an interrupted arti3d run (older version); delete it", sibling)
            continue
        pid = int(match.group(2))
        if _process_alive(pid):
            _LOG.warning("%s: temporary folder of a run still in progress (process %d); kept", sibling, pid)
            continue
        shutil.rmtree(sibling, ignore_errors=True)
        if not sibling.exists():
            _LOG.warning("removed %s, left by an interrupted run (process %d)", sibling, pid)
            removed.append(sibling)
    return removed


def clean_inner_leftovers(folder: Path) -> list[Path]:
    """:func:`clean_leftovers` for every sub-folder of ``folder`` that a killed run was writing (a batch run's
    folders per video); returns what was removed."""
    removed: list[Path] = []
    pattern = re.compile(r"\.(.+)\.(tmp|check)-\d+-.+")
    try:
        names = {m.group(1) for e in folder.iterdir() if (m := pattern.fullmatch(e.name)) is not None}
    except OSError:
        return removed
    for name in sorted(names):
        removed += clean_leftovers(folder / name)
    return removed


def writable_location(path: Path) -> Path:
    """The nearest existing ancestor of ``path``, checked to be a folder arti3d can create entries in.

    Nothing is left behind: the check creates and removes one temporary folder.
    """
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError(f"{path}: output folder is not writable ({ancestor} is not a folder)")
    try:
        with tempfile.TemporaryDirectory(dir=ancestor, prefix=f".{path.name}.check-{os.getpid()}-"):
            pass
    except OSError as exc:
        raise InputError(f"{path}: output folder is not writable ({exc.strerror or exc})") from None
    return ancestor


def _resolve(path: str | os.PathLike[str]) -> Path:
    out = Path(path).expanduser()
    try:
        out = out.resolve()
    except (OSError, RuntimeError) as exc:  # symlink loops
        raise InputError(f"{path}: cannot resolve the output folder ({exc})") from None
    if out == out.parent:
        raise InputError(f"{path}: the file-system root cannot be an output folder")
    return out


def _contains(folder: Path, path: Path) -> bool:
    return path == folder or folder in path.parents


def check_output_folder(path: str | os.PathLike[str], *, overwrite: bool,
                        inputs: Sequence[str | os.PathLike[str]] = ()) -> Path:
    """Check, before any work is done, that ``path`` can receive arti3d's outputs; returns it absolute.

    Removes temporary folders left by killed runs into the same folder (see :func:`clean_leftovers`).

    Raises:
        InputError: ``path`` is a file; holds (or is) one of ``inputs``; is not empty and ``overwrite`` is
            False; holds anything arti3d did not write; or cannot be created.
    """
    out = _resolve(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: output path exists and is not a folder")
    for given in inputs:
        try:
            source = Path(given).expanduser().resolve()
        except (OSError, RuntimeError):  # a symlink loop: the reader reports it
            continue
        if _contains(out, source):
            raise InputError(f"{out}: output folder contains the input {given}; choose another output folder")
    clean_leftovers(out)
    if out.is_dir():
        try:
            entries = [e for e in out.iterdir()]
        except OSError as exc:
            raise InputError(f"{out}: output folder cannot be read ({exc.strerror or exc})") from None
        if entries:
            foreign = foreign_entries(out, limit=4)
            if foreign:
                shown = ", ".join(foreign[:3]) + (" and more" if len(foreign) > 3 else "")
                legacy = not (out / MARKER_NAME).exists() and (out / "result.json").is_file()
                hint = (f" (outputs of an arti3d older than {MARKER_NAME}? delete the folder yourself)" if legacy
                        else "")
                raise InputError(f"{out}: output folder is not empty and holds files arti3d did not write "
                                 f"({shown}){hint}; --overwrite only replaces arti3d's own outputs: choose a new "
                                 "folder")
            if not overwrite:
                raise InputError(f"{out}: output folder is not empty (pass --overwrite to replace it)")
    writable_location(out)
    return out


# --------------------------------------------------------------------------------------------- writing
def _make_parents(folder: Path) -> list[Path]:
    """Create ``folder`` and its missing ancestors; returns those created, outermost first."""
    missing = []
    current = folder
    while not current.exists():
        missing.append(current)
        current = current.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{folder}: cannot create the output folder ({exc.strerror or exc})") from None
    return list(reversed(missing))


def _remove_empty_dirs(folder: Path, stop: Path) -> None:
    """Remove empty folders from ``folder`` up to (not including) ``stop``."""
    current = folder
    while current != stop and stop in current.parents:
        try:
            current.rmdir()
        except OSError:
            return
        current = current.parent


def _remove_owned(out: Path, files: Iterable[str]) -> None:
    for rel in sorted(files, key=lambda f: -len(Path(f).parts)):
        target = out / rel
        if target.is_symlink() or target.is_file():
            target.unlink(missing_ok=True)
        _remove_empty_dirs(target.parent, out)


def _commit(tmp: Path, out: Path) -> None:
    new_files = _files_below(tmp)
    _write_marker(tmp, new_files)
    if not out.exists():
        tmp.rename(out)
        return
    foreign = foreign_entries(out, limit=3)  # checked again: the folder may have changed during the run
    if foreign:
        raise InputError(f"{out}: files arti3d did not write appeared during the run ({', '.join(foreign[:3])}); "
                         "nothing was replaced")
    old_files = owned_files(out)
    _write_marker(out, old_files | set(new_files))  # a crash from here on leaves only listed files
    _remove_owned(out, old_files)
    for entry in sorted(tmp.iterdir()):
        if entry.name != MARKER_NAME:
            os.replace(entry, out / entry.name)
    os.replace(tmp / MARKER_NAME, out / MARKER_NAME)
    tmp.rmdir()


@contextlib.contextmanager
def staged_output(out: Path) -> Iterator[Path]:
    """Yield a temporary sibling of ``out`` to write every file into; on success it becomes ``out``.

    ``out`` must have passed :func:`check_output_folder`. On any error (or interruption) the temporary
    folder and the parent folders created for it are removed and ``out`` is left as it was.
    """
    created = _make_parents(out.parent)
    try:
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-{os.getpid()}-"))
    except OSError as exc:
        for folder in reversed(created):
            _remove_empty_dirs(folder, folder.parent)
        raise InputError(f"{out}: output folder is not writable ({exc.strerror or exc})") from None
    try:
        yield tmp
        _commit(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for folder in reversed(created):
            _remove_empty_dirs(folder, folder.parent)
        raise


def record_outputs(out: Path, names: Iterable[str]) -> None:
    """List more relative paths in the marker of the arti3d folder ``out`` (created when missing); call it
    before writing those files, so that a crash in between leaves only listed (absent) files."""
    new = set(names)
    bad = [n for n in new if not _is_relative_name(n)]
    if bad:
        raise ValueError(f"record_outputs: {bad[0]!r} is not a relative path inside the folder")
    out.mkdir(parents=True, exist_ok=True)
    owned = owned_files(out)
    if not new <= owned:
        _write_marker(out, owned | new)


def add_outputs(out: Path, files: dict[str, Path]) -> list[Path]:
    """Copy ``{relative name: source}`` into the arti3d folder ``out`` (each atomically) and list them in its
    marker; returns the written paths."""
    written = []
    owned = owned_files(out)
    for rel, source in files.items():
        if not _is_relative_name(rel):
            raise ValueError(f"add_outputs: {rel!r} is not a relative path inside the folder")
        target = out / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
        try:
            shutil.copyfile(source, tmp)
            _write_marker(out, owned | {rel})
            os.replace(tmp, target)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        owned.add(rel)
        written.append(target)
    return written

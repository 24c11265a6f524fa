"""What is in the archive: every weld file with its size, modification time and content hash.

The nightly run must not re-read an unchanged archive, so a file whose path, size and
modification time [ns] match the ledger's is taken as unchanged without being opened (the
fast path; an archive of 10,000 files is listed with one ``stat`` each). Any other file is
hashed (sha256 of its bytes, and of its JSON sidecar for a CSV): the hash, not the name,
says whether a weld is new, so a renamed or copied file is not new and an edited one is.

What a real archive holds besides weld files: links to folders are followed (each folder
once, so a loop ends); the state folder, when it lies inside the archive, is not listed;
a file that no command could read is listed with its ``problem`` (a name that is not
UTF-8, a link to nothing), so the ledger says why instead of leaving it out; a named pipe,
device or socket is listed too and refused when hashed, unopened (opening a pipe waits for
a writer: the night would hang).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lfwbatch.io.raw import (
    BAD_NAME_FIX,
    BAD_NAME_TEXT,
    check_regular,
    is_csv,
    sidecar_path,
    utf8_path,
)
from lfwbatch.io.recording import CSV_SUFFIXES, WELD_SUFFIXES

CHUNK_BYTES = 1 << 20


@dataclass(frozen=True)
class ArchiveFile:
    """One weld file as found on disk: ``stamp`` is (size [B], mtime [ns]) of the file and of
    its sidecar (0, 0 where it has none)."""

    path: str
    size: int
    mtime_ns: int
    sidecar_size: int = 0
    sidecar_mtime_ns: int = 0
    #: Why no command can read the file ("" when it can): the ledger's quarantine reason.
    problem: str = ""
    #: The name to open it by, where ``path`` (its UTF-8 spelling) is not ("" otherwise).
    os_path: str = ""

    @property
    def stamp(self) -> tuple[int, int, int, int]:
        return self.size, self.mtime_ns, self.sidecar_size, self.sidecar_mtime_ns

    @property
    def open_path(self) -> str:
        """The path that opens the file."""
        return self.os_path or self.path


#: The ledger's reason for a file whose name is not UTF-8 (``check``'s problem).
BAD_NAME = f"bad_file_name: {BAD_NAME_TEXT}: {BAD_NAME_FIX}, then it is processed the next night"
#: ... and for a link whose target does not exist.
BROKEN_LINK = (
    "broken_link: the link points to {target}, which does not exist: restore the file or "
    "remove the link (a fixed link is processed the next night)"
)


def _stat(path: str, csv: bool) -> ArchiveFile | None:
    """The file at ``path`` as found (None: it vanished while listing)."""
    name = utf8_path(path)
    os_path = path if name != path else ""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if not os.path.islink(path):
            return None  # vanished while listing
        target = utf8_path(os.readlink(path))
        return ArchiveFile(name, 0, 0, problem=BROKEN_LINK.format(target=target), os_path=os_path)
    except OSError:  # unreadable metadata: hashing it says why (plan)
        return ArchiveFile(name, 0, 0, os_path=os_path)
    side_size = side_mtime = 0
    if csv:
        try:
            side = os.stat(sidecar_path(Path(path)))
            side_size, side_mtime = side.st_size, side.st_mtime_ns
        except OSError:
            pass
    problem = BAD_NAME if os_path else ""
    return ArchiveFile(name, st.st_size, st.st_mtime_ns, side_size, side_mtime, problem, os_path)


def list_archive(root: str | Path, skip: str | Path | None = None) -> Iterator[ArchiveFile]:
    """Every weld file (``*.parquet``, ``*.csv``) under ``root``, in sorted order, through
    links to folders (each real folder once); hidden files and folders (temporary files of
    writers, for one) and the folder ``skip`` (the state folder) are left out."""
    root = str(root)
    if os.path.isfile(root):
        found = _stat(root, is_csv(Path(root)))
        if found is not None:
            yield found
        return
    seen = {os.path.realpath(skip)} if skip is not None else set()
    for folder, dirs, files in os.walk(root, followlinks=True):
        seen.add(os.path.realpath(folder))
        dirs[:] = sorted(
            d
            for d in dirs
            if not d.startswith(".") and os.path.realpath(os.path.join(folder, d)) not in seen
        )
        for name in sorted(files):
            suffix = os.path.splitext(name)[1].lower()
            if name.startswith(".") or suffix not in WELD_SUFFIXES:
                continue
            found = _stat(os.path.join(folder, name), suffix in CSV_SUFFIXES)
            if found is not None:
                yield found


def file_sha256(path: str | Path) -> str:
    """sha256 [hex] of a weld file's bytes, followed by its sidecar's for a CSV; a named pipe,
    device or socket is not opened (:class:`~lfwbatch.io.raw.NotAFileError`)."""
    digest = hashlib.sha256()
    paths = [Path(path)]
    if is_csv(paths[0]) and sidecar_path(paths[0]).exists():
        paths.append(sidecar_path(paths[0]))
    for p in paths:
        check_regular(p)
        with open(p, "rb") as fh:
            while chunk := fh.read(CHUNK_BYTES):
                digest.update(chunk)
    return digest.hexdigest()

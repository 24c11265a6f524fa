"""What is in the archive: every weld file with its size, modification time and content hash.

The nightly run must not re-read an unchanged archive, so a file whose path, size and
modification time [ns] match the ledger's is taken as unchanged without being opened (the
fast path; an archive of 10,000 files is listed with one ``stat`` each). Any other file is
hashed (sha256 of its bytes, and of its JSON sidecar for a CSV): the hash, not the name,
says whether a weld is new, so a renamed or copied file is not new and an edited one is.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from lfwbatch.io.raw import is_csv, sidecar_path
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

    @property
    def stamp(self) -> tuple[int, int, int, int]:
        return self.size, self.mtime_ns, self.sidecar_size, self.sidecar_mtime_ns


def _stat(path: str, csv: bool) -> ArchiveFile | None:
    try:
        st = os.stat(path)
    except OSError:  # vanished while listing
        return None
    side_size = side_mtime = 0
    if csv:
        try:
            side = os.stat(sidecar_path(Path(path)))
            side_size, side_mtime = side.st_size, side.st_mtime_ns
        except OSError:
            pass
    return ArchiveFile(path, st.st_size, st.st_mtime_ns, side_size, side_mtime)


def list_archive(root: str | Path) -> Iterator[ArchiveFile]:
    """Every weld file (``*.parquet``, ``*.csv``) under ``root``, in sorted order; hidden
    files and folders (temporary files of writers, for one) are skipped."""
    root = str(root)
    if os.path.isfile(root):
        found = _stat(root, is_csv(Path(root)))
        if found is not None:
            yield found
        return
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(files):
            suffix = os.path.splitext(name)[1].lower()
            if name.startswith(".") or suffix not in WELD_SUFFIXES:
                continue
            found = _stat(os.path.join(folder, name), suffix in CSV_SUFFIXES)
            if found is not None:
                yield found


def file_sha256(path: str | Path) -> str:
    """sha256 [hex] of a weld file's bytes, followed by its sidecar's for a CSV."""
    digest = hashlib.sha256()
    paths = [Path(path)]
    if is_csv(paths[0]) and sidecar_path(paths[0]).exists():
        paths.append(sidecar_path(paths[0]))
    for p in paths:
        with open(p, "rb") as fh:
            while chunk := fh.read(CHUNK_BYTES):
                digest.update(chunk)
    return digest.hexdigest()

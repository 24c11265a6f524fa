"""Copies and clashing weld ids among the files of one batch.

Real archives hold copies and re-exports. Two rules, applied before any weld is processed:

- *Byte-identical copies* (the same bytes, and for a CSV the same sidecar bytes) are one
  weld: the first file in sorted order is processed, every later copy is reported as a
  duplicate of it (a warning in ``check``, a ``duplicate`` row in the batch commands).
- *One weld id, different content*: results and limits are kept per weld id, so none of
  these files can be processed; each is an error naming the others, for those files only
  (the rest of the batch goes on), and so is a copy of one of them.

Weld ids are peeked from the metadata alone (Parquet schema key or CSV sidecar, merged with
the read options' defaults), so finding duplicates reads each file's bytes once and parses
no samples. A file whose metadata cannot be read has no id here; the usability gate reports
why it cannot be used.
"""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow.parquet as pq

from lfwbatch.io.metadata import merge_metadata
from lfwbatch.io.options import ReadOptions
from lfwbatch.io.problems import ERROR, WARNING, Problem
from lfwbatch.io.raw import (
    PARQUET_METADATA_KEY,
    NotAFileError,
    check_regular,
    is_csv,
    read_regular,
    sidecar_path,
)


@dataclass(frozen=True)
class Duplicates:
    """``copies[path]``: the first file with the same bytes; ``clashes[path]``: the other
    files with the same weld id and other content."""

    copies: dict[str, str] = field(default_factory=dict)
    clashes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    weld_ids: dict[str, str] = field(default_factory=dict)

    def problem(self, path: str) -> Problem | None:
        """The problem of ``path`` (a warning for a copy, an error for a clash), or None."""
        if path in self.clashes:
            others = ", ".join(self.clashes[path])
            return Problem(
                file=path,
                kind="duplicate_weld_id",
                message=f"weld_id {self.weld_ids[path]!r} is also the weld_id of {others}, "
                "with other content",
                fix="give every weld a unique weld_id (results are stored by weld id); for "
                "one weld exported twice (as Parquet and as CSV, say), keep one export",
                where="metadata weld_id",
                severity=ERROR,
            )
        original = self.copies.get(path)
        if original in self.clashes:  # a copy of a file that cannot be processed: nor can it
            clash = self.problem(original)
            return Problem(
                file=path, kind=clash.kind, severity=ERROR, fix=clash.fix, where=clash.where,
                message=f"byte-identical copy of {original}, whose {clash.message}",
            )  # fmt: skip
        if path in self.copies:
            return Problem(
                file=path,
                kind="duplicate_file",
                message=f"byte-identical copy of {self.copies[path]}; it is processed once, "
                "as that file",
                fix="remove the copy from the archive (nothing is lost)",
                severity=WARNING,
            )
        return None


def file_digest(path: Path) -> str | None:
    """sha256 of the file's bytes (and of its sidecar's, for a CSV: a missing sidecar hashes
    as a fixed marker), or None when a part cannot be read (nothing is known of its bytes,
    so it is nobody's copy: two unreadable files are two problems for the gate, not one
    weld)."""
    digest = hashlib.sha256()
    for part in (path, sidecar_path(path)) if is_csv(path) else (path,):
        try:
            digest.update(read_regular(part))
        except FileNotFoundError:
            if part == path:
                return None
            digest.update(b"\0no sidecar")
        except OSError:  # a named pipe included: never opened
            return None
    return digest.hexdigest()


def peek_weld_id(path: Path, options: ReadOptions) -> str | None:
    """The weld id the metadata of ``path`` gives (with the option's defaults), or None."""
    try:
        if is_csv(path):
            meta = json.loads(read_regular(sidecar_path(path)))
        else:
            raw = (pq.read_schema(path).metadata or {}).get(PARQUET_METADATA_KEY)
            meta = json.loads(raw) if raw is not None else {}
    except FileNotFoundError:
        meta = {}
    except Exception:  # unreadable files are the gate's to report
        return None
    if not isinstance(meta, dict):
        return None
    merged, _ = merge_metadata(meta, options.defaults(), path.stem)
    weld_id = merged.get("weld_id")
    return weld_id if isinstance(weld_id, str) else None


def find_duplicates(paths: Sequence[str | Path], options: ReadOptions | None = None) -> Duplicates:
    """Byte-identical copies and clashing weld ids among ``paths`` (in the order given)."""
    opts = options if options is not None else ReadOptions()
    first_of: dict[str, str] = {}
    copies: dict[str, str] = {}
    by_id: dict[str, list[tuple[str, str]]] = defaultdict(list)
    ids: dict[str, str] = {}
    for given in paths:
        path = str(given)
        try:
            check_regular(path)
        except NotAFileError:  # the gate's to report (not_a_file), unopened
            continue
        digest = file_digest(Path(path))
        if digest is None:  # unreadable: the gate's to report
            continue
        if digest in first_of:
            copies[path] = first_of[digest]
            continue
        first_of[digest] = path
        weld_id = peek_weld_id(Path(path), opts)
        if weld_id is not None:
            ids[path] = weld_id
            by_id[weld_id].append((path, digest))
    clashes = {
        path: tuple(p for p, _ in members if p != path)
        for members in by_id.values()
        if len(members) > 1
        for path, _ in members
    }
    return Duplicates(copies, clashes, ids)

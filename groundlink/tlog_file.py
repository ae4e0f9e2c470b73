"""A tlog file read in fixed-size chunks (the I/O edge of the streaming replay).

Iterating a :class:`TlogFile` opens the file and yields its bytes ``chunk_bytes`` at a time, so
:func:`groundlink.tlog.iter_tlog_stream` replays a file of any size in constant memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

CHUNK_BYTES: Final = 1 << 20
"""Default read size (1 MiB)."""


@dataclass(frozen=True)
class TlogFile:
    """A tlog on disk, iterable as byte chunks.

    Attributes
    ----------
    path
        The file.
    chunk_bytes
        Bytes per read.
    """

    path: Path
    chunk_bytes: int = CHUNK_BYTES

    @property
    def size_bytes(self) -> int:
        """The file's size now (the progress bar's total)."""
        return self.path.stat().st_size

    def __iter__(self) -> Iterator[bytes]:
        with self.path.open("rb") as f:
            while chunk := f.read(self.chunk_bytes):
                yield chunk

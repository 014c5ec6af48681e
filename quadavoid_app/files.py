"""Writing files so that a reader never sees half of one.

A low module with no dependency inside the package: scenario files, meshes and
the other files the tool saves all go through :func:`write_atomically`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

__all__ = ["write_atomically"]


def write_atomically(path: Path, content: bytes, *, suffix: str = ".tmp",
                     check: Callable[[Path], object] | None = None) -> None:
    """Write ``content`` to ``path`` so that a reader sees the old file or the new one, whole.

    The bytes go to a temporary file beside ``path`` (``.<name>.<random><suffix>``),
    flushed to disk, then ``check(temporary path)`` when given (it raises to refuse
    the content), then the file is renamed over ``path``. Whatever fails, the
    temporary file is removed and the old file stays as it was.
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(content)
            fh.flush()
            os.fsync(fh.fileno())
        if check is not None:
            check(Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes it 0600; the files are for everyone to read
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise

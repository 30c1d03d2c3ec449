"""Atomic file output: a failed write never leaves a partial or temporary file behind."""
from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator


@contextlib.contextmanager
def atomic_write(path: str, suffix: str = "") -> Iterator[str]:
    """Yield the name of a new empty file beside ``path``; move it onto ``path`` on success.

    ``suffix`` is appended to the temporary name for writers (meshio) that look at the
    extension.  On any exception the temporary file is removed and ``path`` is untouched.
    """
    folder, name = os.path.split(os.path.abspath(path))
    tmp = os.path.join(folder, f".{name}.tmp-{secrets.token_hex(4)}{suffix}")
    # os.open with 0o666 lets the umask set the permissions as for any new file
    # (tempfile.mkstemp would leave the result readable by its owner only).
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def atomic_write_bytes(path, data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically; ``fsync`` makes it durable before the rename, so a
    crash (or a killed job) leaves either the old file or the whole new one."""
    with atomic_write(os.fspath(path)) as tmp, open(tmp, "wb") as f:
        f.write(data)
        if fsync:
            f.flush()
            os.fsync(f.fileno())


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode(), fsync=False)

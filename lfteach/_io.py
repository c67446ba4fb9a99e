"""Writing output files so that nothing half-written is ever left behind.

Every file the package writes (a result, a metrics file, a figure) goes through
:func:`atomic_file`: the bytes go to a temporary file in the same folder, which
is flushed to disk and then renamed onto the target in one step
(``os.replace``). A run that is interrupted, or a disk that fills up, leaves
either the old file or the new one, never a truncated one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_file", "check_writable_folder", "write_text_atomic"]


@contextlib.contextmanager
def atomic_file(path):
    """Open a temporary file beside ``path`` for binary writing; rename it onto ``path`` on success.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write. Its folder must exist.

    Yields
    ------
    file object
        Open for binary writing. If the ``with`` block raises (anything,
        ``KeyboardInterrupt`` included), the temporary file is removed and
        ``path`` is left as it was.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "out.txt"
    >>> with atomic_file(p) as f:
    ...     _ = f.write(b"all or nothing")
    >>> p.read_text(), sorted(x.name for x in p.parent.iterdir())
    ('all or nothing', ['out.txt'])
    """
    p = Path(path)
    tmp = tempfile.NamedTemporaryFile("wb", dir=p.parent, prefix=f".{p.name}.", suffix=".part", delete=False)
    try:
        with tmp:
            yield tmp
            tmp.flush()
            os.fsync(tmp.fileno())
        # mkstemp makes the file private (0600); give it the mode a plain open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp.name, 0o666 & ~umask)
        os.replace(tmp.name, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp.name)
        raise


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_file`; return the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = write_text_atomic(pathlib.Path(tempfile.mkdtemp()) / "m.json", "{}\\n")
    >>> p.read_text()
    '{}\\n'
    """
    p = Path(path)
    with atomic_file(p) as f:
        f.write(text.encode("utf-8"))
    return p


def check_writable_folder(path) -> Path:
    """Create the folder ``path`` if missing and check that a file can be written in it.

    Raises
    ------
    OSError
        If the folder cannot be created, is not a folder, or refuses a file
        (read-only, no permission); the caller turns it into a one-line message.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> folder = check_writable_folder(pathlib.Path(tempfile.mkdtemp()) / "a" / "b")
    >>> folder.is_dir(), list(folder.iterdir())
    (True, [])
    """
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    if not p.is_dir():
        raise NotADirectoryError(20, "not a folder", str(p))
    with tempfile.TemporaryFile(dir=p):
        pass
    return p

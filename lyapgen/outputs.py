"""Output paths the command line will write, checked before any long work (docs/cli.md §5).

A figure needs a format matplotlib can write (from the suffix) and an existing, writable
directory; a CSV an existing, writable directory; ``design -o DIR`` a directory that is or
can be created inside a writable one. Writability is tested by creating and removing a
temporary file, so permissions, read-only mounts and pseudo file systems (``/proc``) all
count; the probe restores the directory's times. Every problem is an
:class:`~lyapgen.errors.OutputError` (exit status 2).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import OutputError

# what matplotlib's savefig writes (FigureCanvasBase.get_supported_filetypes() of the Agg,
# PDF, PS, SVG and PGF backends); kept here so that checking does not import matplotlib
FIGURE_FORMATS = ("eps", "jpeg", "jpg", "pdf", "pgf", "png", "ps", "raw", "rgba", "svg", "svgz",
                  "tif", "tiff", "webp")


def _writable_dir(d: Path, option: str, path) -> None:
    if not d.exists():
        raise OutputError(f"{option} {path}: the directory {d} does not exist")
    if not d.is_dir():
        raise OutputError(f"{option} {path}: {d} is not a directory")
    st = d.stat()
    try:
        fd, tmp = tempfile.mkstemp(prefix=".lyapgen-probe-", dir=d)
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot write in {d} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(tmp)
    try:                  # the probe leaves the directory as it was (its mtime too)
        os.utime(d, ns=(st.st_atime_ns, st.st_mtime_ns))
    except OSError:  # pragma: no cover - a directory we may write in but not touch
        pass


def check_file(path, option: str, formats=None) -> None:
    """A file the command will write: its directory exists and is writable, the name is not
    a directory, and (for ``formats``) the suffix is one of them."""
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{option} {path}: is a directory; give a file name")
    if formats is not None:
        ext = p.suffix[1:].lower()
        if ext not in formats:
            what = f"'.{ext}'" if ext else "no suffix"
            raise OutputError(f"{option} {path}: unknown figure format ({what}); use one of "
                              + ", ".join("." + f for f in formats))
    _writable_dir(p.parent if str(p.parent) else Path("."), option, path)


def check_directory(path, option: str) -> None:
    """A directory the command will create if needed and write into."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{option} {path}: exists and is not a directory")
        _writable_dir(p, option, path)
        return
    parent = p.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{option} {path}: {parent} is not a directory")
    _writable_dir(parent, option, path)

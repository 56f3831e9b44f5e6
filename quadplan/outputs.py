"""Output directories: checked before any work, written all-or-nothing.

`check_out(path)` refuses an --out that is a file or cannot be written, before planning starts. `staged(out)`
gives a hidden temporary directory inside out; the caller writes every file there, and only when the block
ends without an error are the files moved into out (each by an atomic rename), so a failure leaves the files
of an earlier run untouched and no half-written set.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import ConfigError


def check_out(path: Path | None) -> None:
    """Refuse an output directory that is a file or is not writable (None: no output asked)."""
    if path is None:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"--out {p}: is a file; give a directory")
    parent = p
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {p}: {parent} is not writable; give another directory")


@contextmanager
def staged(out: Path) -> Iterator[Path]:
    """A temporary directory whose files replace out's own only if the block succeeds."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".quadplan-", dir=out))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    for f in sorted(tmp.iterdir()):
        os.replace(f, out / f.name)
    tmp.rmdir()


def final(files: list[Path], out: Path) -> list[Path]:
    """The paths of staged files once they are in out."""
    return [Path(out) / Path(f).name for f in files]

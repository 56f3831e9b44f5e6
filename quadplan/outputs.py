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

from .errors import ConfigError, OutputError

NAME_MAX = 255  # bytes in one path component (Linux, macOS)


def check_out(path: Path | None, what: str = "--out") -> None:
    """Refuse, before any work, an output directory that is empty, a file, a dangling or looping link, has a
    component longer than NAME_MAX, or where a file cannot be created (None: no output asked). what: how the
    messages name it (the option)."""
    if path is None:
        return
    if what != "--out":
        return _check_dir(Path(path), what)
    if str(path).strip() == "":
        raise ConfigError("--out '': give a directory name (an empty one would write into the current directory)")
    if str(path).strip() == "-":
        raise ConfigError("--out -: results are files, not a stream to stdout; give a directory name (--json prints "
                          "the summary)")
    _check_dir(Path(path), "--out")


def _check_dir(p: Path, what: str) -> None:
    """check_out's checks of the directory p, the messages naming it as `what p`."""
    long = [c for c in p.parts if len(os.fsencode(c)) > NAME_MAX]
    if long:
        raise ConfigError(f"{what} {p}: the name {long[0][:40]}... is longer than {NAME_MAX} bytes; give a shorter one")
    try:
        p.stat()
    except FileNotFoundError:
        if p.is_symlink():
            raise ConfigError(f"{what} {p}: a link to {os.readlink(p)}, which does not exist; give a directory") \
                from None
    except OSError as e:
        raise ConfigError(f"{what} {p}: {e.strerror}; give another directory") from None
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} {p}: is a file; give a directory")
    parent = p
    while not parent.exists():
        if parent.is_symlink():  # a dangling link on the way: makedirs would fail after the work
            raise ConfigError(f"{what} {p}: {parent} is a link to {os.readlink(parent)}, which does not exist; "
                              "give another directory")
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{what} {p}: {parent} is a file, so nothing can be made under it; give a directory")
    _probe_writable(parent, f"{what} {p}")


def _probe_writable(directory: Path, what: str) -> None:
    """A file can be created in directory (permissions alone do not say so for root, /proc or a read-only
    mount), else ConfigError."""
    if not os.access(directory, os.W_OK | os.X_OK):
        raise ConfigError(f"{what}: {directory} is not writable; give another directory")
    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as e:
        raise ConfigError(f"{what}: cannot create a file in {directory} ({e.strerror}); give another directory") \
            from None


def check_output_file(path: Path, what: str = "output") -> None:
    """Refuse an output file that exists and is not a regular file (a device, a FIFO, a directory: nothing may
    replace those) or whose directory cannot take a new file."""
    p = Path(path)
    if str(path).strip() == "":
        raise ConfigError(f"{what} '': give a file name")
    long = [c for c in p.parts if len(os.fsencode(c)) > NAME_MAX]
    if long:  # before any stat (which fails on such a name)
        raise ConfigError(f"{what} {p}: the name {long[0][:40]}... is longer than {NAME_MAX} bytes; give a shorter one")
    if p.exists() or p.is_symlink():
        import stat

        try:
            mode = os.stat(p).st_mode
        except OSError as e:
            raise ConfigError(f"{what} {p}: {e.strerror}; give another file") from None
        if not stat.S_ISREG(mode):
            raise ConfigError(f"{what} {p}: exists and is not a regular file (a device, FIFO or directory); "
                              "give another file name")
    if len(os.fsencode(p.name)) > NAME_MAX:
        raise ConfigError(f"{what} {p}: the name is longer than {NAME_MAX} bytes")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{what} {p}: {parent} is not a directory")
    _probe_writable(parent, f"{what} {p}")


@contextmanager
def staged(out: Path, written: str = "the results", instead: str = "another --out") -> Iterator[Path]:
    """A temporary directory whose files replace out's own only if the block succeeds. A write that fails (a full
    disk, a quota, an I/O error) is one OutputError naming out and the reason: the staged files are removed, an
    earlier run's files in out are kept, and a directory this call made is removed again. `written` and `instead`
    word the line for the caller (what was being written; where else to put it)."""
    out = Path(out)
    made = [p for p in (out, *out.parents) if not p.exists()]
    tmp = None
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".quadplan-", dir=out))
        yield tmp
        for f in sorted(tmp.iterdir()):
            os.replace(f, out / f.name)
        tmp.rmdir()
    except BaseException as e:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        for p in made:  # innermost first: only directories this call made, and only if empty
            try:
                p.rmdir()
            except OSError:
                break
        if isinstance(e, OSError):
            # named by the directory the user gave (not a staging folder of a nested write)
            shown = next((p for p in (out, *out.parents) if not p.name.startswith(".quadplan-")), out)
            where = f" ({Path(e.filename).name})" if getattr(e, "filename", None) else ""
            raise OutputError(f"{shown}: writing {written} failed: {e.strerror or e}{where}; none of this run's "
                              f"files were written (earlier files there are kept); free some space or give {instead}, "
                              "and run it again") from None
        raise


def json_text(data, indent: int | None = 2, default=float) -> str:
    """data as strict JSON text (indented by `indent`, None: one line; a final newline): NaN and +-inf, which
    json.dumps writes as the non-JSON NaN/Infinity, become null; numpy scalars and arrays become numbers and
    lists; anything else goes through `default`."""
    import json
    import math

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "tolist") and getattr(v, "ndim", 0) > 0:  # a numpy array
            return clean(v.tolist())
        if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # a numpy scalar
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    return json.dumps(clean(data), indent=indent, default=default, allow_nan=False) + "\n"


def final(files: list[Path], out: Path) -> list[Path]:
    """The paths of staged files once they are in out."""
    return [Path(out) / Path(f).name for f in files]

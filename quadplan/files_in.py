"""Reading an input file safely: a regular file of bounded size, or one line saying why not.

A FIFO blocks a reader forever, a device such as /dev/zero never ends, and a world of gigabytes is a mistake
long before it is a world: every input (world, query, scenario, sweep, vehicle, gains, path, trajectory) is
read through `read_regular_bytes`, which refuses them by `stat` before opening.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .errors import ConfigError, QuadplanError

MAX_INPUT_BYTES = 256 * 1024 * 1024  # 256 MiB: a 10^6-box world in text is ~60 MB

_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def read_regular_bytes(path: str | Path, what: str = "file", error: type[QuadplanError] = ConfigError,
                       cap: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most cap bytes; `error` naming the path and the fix otherwise."""
    if not isinstance(path, str | os.PathLike):  # Path(5) is a TypeError
        raise ConfigError(f"a {what}'s path (a str or Path); got {type(path).__name__} {path!r:.60}")
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such file; check the path") from None
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: is a directory, not a {what}")
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise error(f"{path}: is {kind}, not a regular file; give a {what} saved on disk")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: not a regular file; give a {what} saved on disk")
    if st.st_size > cap:
        raise error(f"{path}: {st.st_size / 2**20:.0f} MiB, larger than the {cap / 2**20:.0f} MiB an input may be")
    try:
        with open(path, "rb") as f:
            data = f.read(cap + 1)
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror})") from None
    if len(data) > cap:  # grew while we read it
        raise error(f"{path}: larger than the {cap / 2**20:.0f} MiB an input may be")
    return data


def read_regular_text(path: str | Path, what: str = "file", error: type[QuadplanError] = ConfigError) -> str:
    """read_regular_bytes decoded as UTF-8 (UnicodeDecodeError is the caller's to word)."""
    return read_regular_bytes(path, what, error).decode("utf-8")


def read_json(path: str | Path, what: str = "JSON file", error: type[QuadplanError] = ConfigError):
    """The parsed JSON of a regular file (a UTF-8 byte-order mark allowed); `error` naming the file for text
    that is not UTF-8 or not JSON, nesting too deep for the parser and integers past Python's conversion limit."""
    import json

    raw = read_regular_bytes(path, what, error)
    try:
        return json.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte {e.start}); save the {what} as UTF-8") from None
    except json.JSONDecodeError as e:
        raise error(f"{path}:{e.lineno}: invalid JSON ({e.msg}, column {e.colno}); a {what} as quadplan writes it")\
            from None
    except RecursionError:
        raise error(f"{path}: invalid JSON (nested too deeply for a {what})") from None
    except ValueError as e:  # an integer of thousands of digits (Python's int conversion limit)
        raise error(f"{path}: invalid JSON ({str(e).split(';')[0]}); a {what} holds no such number") from None


__all__ = ["MAX_INPUT_BYTES", "read_json", "read_regular_bytes", "read_regular_text"]

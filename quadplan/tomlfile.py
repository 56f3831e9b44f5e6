"""Reading a TOML file (scenario, sweep, vehicle, gains) with one-line errors that name the file."""

from __future__ import annotations

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as the tomli package
    import tomli as tomllib

from .errors import ConfigError, QuadplanError
from .files_in import read_regular_text


def read_toml(path: str | Path, what: str = "TOML file", error: type[QuadplanError] = ConfigError) -> dict:
    """The file's table; `error` naming the file for a missing file, a directory, non-UTF-8 text or bad TOML."""
    path = Path(path)
    try:  # the reader's own one-line errors (a missing file, a FIFO) pass as they are: not parse errors below
        text = read_regular_text(path, what, error)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte {e.start}); save it as UTF-8") from None
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror})") from None
    try:
        # a UTF-8 byte-order mark (Windows editors write one) is not TOML, but it is read as worlds are read
        return tomllib.loads(text.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: invalid TOML ({e})") from None
    except RecursionError:
        raise error(f"{path}: invalid TOML (nested too deeply for a {what})") from None
    except ValueError as e:  # an integer of thousands of digits (Python's int conversion limit)
        import sys

        limit = getattr(sys, "get_int_max_str_digits", lambda: 4300)()  # the message's wording differs by version
        raise error(f"{path}: invalid TOML (an integer of more than {limit} digits: {str(e).split(';')[0]}); a "
                    f"{what} holds no such number") from None

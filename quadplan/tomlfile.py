"""Reading a TOML file (scenario, sweep, vehicle, gains) with one-line errors that name the file."""

from __future__ import annotations

from pathlib import Path

import tomllib

from .errors import ConfigError, QuadplanError


def read_toml(path: str | Path, what: str = "TOML file", error: type[QuadplanError] = ConfigError) -> dict:
    """The file's table; `error` naming the file for a missing file, a directory, non-UTF-8 text or bad TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte {e.start}); save it as UTF-8") from None
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror})") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: invalid TOML ({e})") from None

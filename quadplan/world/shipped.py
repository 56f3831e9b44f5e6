"""What comes with the package, found from any directory: the maps (quadplan/maps) and the examples (the sweep
files and notebooks in quadplan/examples, copied out by `quadplan examples DIR`)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from ..errors import ConfigError
from ..outputs import staged

SHIPPED_MAPS = Path(str(files("quadplan") / "maps"))  # the assignment maps and the held-out worlds
EXAMPLES = Path(str(files("quadplan") / "examples"))  # sweeps/*.toml, notebooks/*.ipynb


def shipped_or_path(name) -> str:
    """A world argument: the path as given when it exists, else a shipped map of that name (`map1`, `map1.txt`,
    `city`), so the maps that come with the package work from any directory; else the path (refused later)."""
    text = str(name)
    try:
        if "/" in text or Path(text).exists():
            return text
    except OSError:  # a name too long for the file system: the reader says so
        return text
    for candidate in (SHIPPED_MAPS / text, SHIPPED_MAPS / f"{text}.txt", SHIPPED_MAPS / f"{text}.json"):
        if candidate.is_file():
            return str(candidate)
    return text


def copy_examples(dest: Path, force: bool = False) -> list[Path]:
    """Copy the example sweeps and notebooks to dest/sweeps and dest/notebooks (they name the maps by their
    shipped names, so they run from there); refuses to replace an existing file unless force. Returns the files."""
    import os
    import shutil

    dest = Path(dest)
    pairs = [(f, dest / sub / f.name) for sub, pattern in (("sweeps", "*.toml"), ("notebooks", "*.ipynb"))
             for f in sorted((EXAMPLES / sub).glob(pattern))]
    taken = [str(t) for _, t in pairs if t.exists()]
    if taken and not force:
        raise ConfigError(f"{taken[0]} exists (and {len(taken) - 1} more); give another directory or --force")

    # all or none: a full disk or a read-only folder half-way is one line, and nothing of this copy is left
    with staged(dest, "the examples", "another directory") as tmp:
        for src, dst in pairs:
            (tmp / dst.parent.name).mkdir(exist_ok=True)
            shutil.copyfile(src, tmp / dst.parent.name / dst.name)
        for sub in ("sweeps", "notebooks"):
            (dest / sub).mkdir(exist_ok=True)
            for f in sorted((tmp / sub).iterdir()) if (tmp / sub).is_dir() else []:
                os.replace(f, dest / sub / f.name)
            if (tmp / sub).is_dir():
                (tmp / sub).rmdir()
    return [dst for _, dst in pairs]

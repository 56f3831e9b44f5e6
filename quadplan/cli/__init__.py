"""The `quadplan` command line: the parser and the maps commands (main.py), the options and their one mapping to
a Scenario (args.py), the stage commands over pipeline.run (stages.py), the listings (listing.py), the demo
(demo.py) and the benchmark commands (bench.py). Every QuadplanError becomes one line on stderr and exit 2."""

from .main import build_parser, entry, main

__all__ = ["build_parser", "entry", "main"]

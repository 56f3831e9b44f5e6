"""`python -m quadplan.cli`: the quadplan command."""

from .main import entry

entry()

"""Worlds of axis-aligned boxes: data types, file formats, exact geometry, FCL scene, query checks."""

from .fcl_scene import FclScene
from .formats import (
    load_query,
    load_world,
    parse_json_world,
    parse_text_world,
    save_world,
    world_to_json,
    world_to_text,
)
from .geometry import ExactChecker, make_checker
from .model import Query, Robot, World, occupied_volume
from .query import CheckedQuery, Endpoint, check_endpoint, check_query

__all__ = [
    "CheckedQuery", "Endpoint", "ExactChecker", "FclScene", "Query", "Robot", "World", "check_endpoint",
    "check_query", "load_query", "load_world", "make_checker", "occupied_volume", "parse_json_world",
    "parse_text_world", "save_world", "world_to_json", "world_to_text",
]

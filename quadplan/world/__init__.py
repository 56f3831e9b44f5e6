"""Worlds of axis-aligned boxes: data types, file formats, exact geometry, FCL scene, query checks."""

import lazy_loader

# names resolve on first use (PEP 562), so importing the package costs nothing until a stage runs
__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    'fcl_scene': ['FclScene'],
    'formats': ['load_query', 'load_world', 'parse_json_world', 'parse_text_world', 'save_world', 'world_to_json',
                'world_to_text'],
    'geometry': ['ExactChecker', 'make_checker'],
    'model': ['Query', 'Robot', 'World', 'occupied_volume'],
    'query': ['CheckedQuery', 'Endpoint', 'check_endpoint', 'check_query'],
})

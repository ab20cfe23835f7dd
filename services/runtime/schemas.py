"""JSON Schemas of schemas/: every message type and every config document is checked against one.

``validate_message`` checks the wire map of a message (arrays appear there as their descriptors,
exactly as they travel); ``validate_document`` checks a config document.  Schemas are loaded once.
"""
from __future__ import annotations

import functools
import json

import jsonschema
from referencing import Registry, Resource

from .errors import SchemaError
from .paths import schemas_dir


@functools.lru_cache(maxsize=None)
def _registry() -> tuple[Registry, dict]:
    """All schemas of schemas/, keyed by file stem (``frame``, ``cameras``, ...)."""
    schemas = {}
    resources = []
    for path in sorted(schemas_dir().glob("*.schema.json")):
        doc = json.loads(path.read_text())
        schemas[path.name.removesuffix(".schema.json")] = doc
        resources.append((path.name, Resource.from_contents(doc)))
    return Registry().with_resources(resources), schemas


def schema_names() -> list[str]:
    return sorted(_registry()[1])


@functools.lru_cache(maxsize=None)
def _validator(name: str):
    registry, schemas = _registry()
    if name not in schemas:
        raise SchemaError(f"no schema named {name!r} in {schemas_dir()} (have: {', '.join(sorted(schemas))})")
    cls = jsonschema.validators.validator_for(schemas[name])
    return cls(schemas[name], registry=registry)


def errors_for(name: str, doc) -> list[str]:
    """Every violation of schema ``name`` by ``doc``, as 'path: message' strings (empty if valid)."""
    out = []
    for err in sorted(_validator(name).iter_errors(doc), key=lambda e: list(map(str, e.path))):
        where = "/".join(map(str, err.absolute_path)) or "<root>"
        out.append(f"{where}: {err.message}")
    return out


def validate_document(name: str, doc, where: str = "<memory>", error=SchemaError) -> None:
    """Raise ``error`` naming ``where`` and the first violations if ``doc`` breaks schema ``name``."""
    problems = errors_for(name, doc)
    if problems:
        raise error(f"{where}: does not match schemas/{name}.schema.json: " + "; ".join(problems[:5]))


def validate_message(wire_map: dict) -> list[str]:
    """Violations of a message's wire map against the schema it names (``schema.name``)."""
    schema = wire_map.get("schema") if isinstance(wire_map, dict) else None
    if not isinstance(schema, dict) or "name" not in schema:
        return ["<root>: message names no schema"]
    try:
        return errors_for(str(schema["name"]), wire_map)
    except SchemaError as exc:
        return [str(exc)]

"""The schema files as a contract: every message schema is `schemas/<schema.name>.schema.json` and
pins its own name, so a message checked against the wrong file fails."""
from __future__ import annotations

import json

import pytest

from kagami.runtime.paths import project_root

SCHEMAS = sorted((project_root() / "schemas").glob("*.schema.json"))
MESSAGE_SCHEMAS = [p for p in SCHEMAS if "common.schema.json#/$defs/envelope" in p.read_text()]


def test_there_are_message_schemas():
    assert len(MESSAGE_SCHEMAS) >= 8


@pytest.mark.parametrize("path", MESSAGE_SCHEMAS, ids=lambda p: p.name)
def test_every_message_schema_pins_its_name(path):
    doc = json.loads(path.read_text())
    name = path.name.removesuffix(".schema.json")
    assert doc["properties"]["schema"]["properties"]["name"] == {"const": name}
    assert doc.get("$id") == path.name

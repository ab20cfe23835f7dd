"""Typed options: resolved once from defaults, the graph and --set, converted, unknown keys refused."""
from __future__ import annotations

import dataclasses

import pytest

from kagami.runtime.errors import ConfigError
from kagami.runtime.options import parse_assignments, resolve


@dataclasses.dataclass(frozen=True)
class Opts:
    threshold: float = 0.5
    count: int = 3
    enabled: bool = True
    name: str = "tea"
    rate: float | str | None = None
    cameras: list | None = None


def test_layers_apply_in_order_and_values_are_converted():
    opts = resolve("svc", Opts, {"threshold": 1, "count": "7"}, {"threshold": "0.25", "enabled": "false"})
    assert opts == Opts(threshold=0.25, count=7, enabled=False)
    assert isinstance(opts.threshold, float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.threshold = 2.0


def test_unknown_key_names_the_service_the_key_and_the_known_keys():
    with pytest.raises(ConfigError, match=r"'svc'.*unknown option 'treshold'.*threshold"):
        resolve("svc", Opts, {"treshold": 1.0})


@pytest.mark.parametrize("key,value", [("threshold", "fast"), ("count", 2.5), ("enabled", "maybe"),
                                       ("cameras", "cam0"), ("threshold", True)])
def test_wrong_types_are_refused_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=f"option '{key}'"):
        resolve("svc", Opts, {key: value})


def test_optional_and_union_fields():
    assert resolve("svc", Opts, {"rate": "max"}).rate == "max"
    assert resolve("svc", Opts, {"rate": "30"}).rate == 30.0
    assert resolve("svc", Opts, {"rate": None, "cameras": ["a"]}) == Opts(cameras=["a"])


def test_assignments_parser_scoped_and_plain():
    assert parse_assignments(["a.b=1", "a.c=[1, 2]"], scoped=True) == {"a": {"b": 1, "c": [1, 2]}}
    assert parse_assignments(["seed=3", "scenario=door"]) == {"seed": 3, "scenario": "door"}
    with pytest.raises(ConfigError, match="expected SERVICE.KEY=VALUE"):
        parse_assignments(["oops"], scoped=True)
    with pytest.raises(ConfigError, match="not a plain YAML value"):
        parse_assignments(["k=[1,"])

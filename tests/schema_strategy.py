"""A hypothesis strategy over the scenario's JSON Schema (``sna schema``), and a TOML writer.

hypothesis-jsonschema (0.23.1, the last release) does not run on the pinned hypothesis (it calls
``conjecture.utils.many``, which hypothesis removed), so this walks the subset of JSON Schema
that pydantic emits for the scenario: ``$ref``, ``anyOf`` / ``oneOf`` (the obstacles' ``kind``
discriminator), ``const``, ``enum``, objects with ``properties`` / ``required`` /
``additionalProperties: false``, arrays with ``prefixItems`` / ``items`` / ``minItems`` /
``maxItems``, numbers and integers with their (exclusive) bounds, strings with their lengths,
booleans. TOML has no null: a ``null`` branch is an absent key.

What it draws satisfies the schema; the model's cross-field rules (distinct waypoints, ordered
areas, a strictly increasing track ...) are left to chance, so the draws cover both the inputs
``sna validate`` accepts and those it refuses. Sizes are kept small for speed (``max_items``;
``size_caps`` for counts that only cost time, such as ``forest.count``), which is stated where
the test uses it.
"""

from __future__ import annotations

import json
import math
from typing import Any

from hypothesis import strategies as st

ABSENT = object()
"""Drawn for a ``null`` branch: the key is left out of the TOML."""


def from_schema(
    schema: dict[str, Any],
    *,
    max_items: int = 4,
    size_caps: dict[str, int] | None = None,
) -> st.SearchStrategy[dict[str, Any]]:
    """Scenario-shaped dicts valid against ``schema`` (the root object)."""
    defs = schema.get("$defs", {})
    caps = size_caps or {}

    def node(sub: dict[str, Any], path: str) -> st.SearchStrategy[Any]:
        if "$ref" in sub:
            return node(defs[sub["$ref"].rsplit("/", 1)[-1]], path)
        for key in ("anyOf", "oneOf"):
            if key in sub:
                return st.one_of([node(branch, path) for branch in sub[key]])
        if "const" in sub:
            return st.just(sub["const"])
        if "enum" in sub:
            return st.sampled_from(sub["enum"])
        kind = sub.get("type")
        if kind == "null":
            return st.just(ABSENT)
        if kind == "boolean":
            return st.booleans()
        if kind == "string":
            return st.text(
                min_size=sub.get("minLength", 0), max_size=min(sub.get("maxLength", 20), 20)
            )
        if kind == "integer":
            low = sub.get("minimum", -(2**63))
            high = min(sub.get("maximum", 2**63 - 1), caps.get(path, 2**63 - 1))
            return st.integers(low, high)
        if kind == "number":
            return _number(sub)
        if kind == "array":
            return _array(sub, path)
        if kind == "object":
            return _object(sub, path)
        raise ValueError(f"{path}: schema node not handled: {sub}")

    def _array(sub: dict[str, Any], path: str) -> st.SearchStrategy[list[Any]]:
        if "prefixItems" in sub:
            return st.tuples(*(node(item, f"{path}[]") for item in sub["prefixItems"])).map(list)
        low = sub.get("minItems", 0)
        high = max(low, min(sub.get("maxItems", max_items), max_items))
        return st.lists(node(sub["items"], f"{path}[]"), min_size=low, max_size=high)

    def _object(sub: dict[str, Any], path: str) -> st.SearchStrategy[dict[str, Any]]:
        properties = sub.get("properties")
        if properties is None:  # a free table (the [campaign] section): empty or absent
            return st.just({})
        required = set(sub.get("required", ()))

        @st.composite
        def draw_object(draw: Any) -> dict[str, Any]:
            out: dict[str, Any] = {}
            for name, spec in properties.items():
                where = f"{path}.{name}" if path else name
                if name not in required and not draw(st.booleans()):
                    continue
                value = draw(node(spec, where))
                if value is not ABSENT:
                    out[name] = value
            return out

        return draw_object()

    return node(schema, "")


def _number(sub: dict[str, Any]) -> st.SearchStrategy[float]:
    low = sub.get("minimum", sub.get("exclusiveMinimum"))
    high = sub.get("maximum", sub.get("exclusiveMaximum"))
    return st.floats(
        min_value=low,
        max_value=high,
        exclude_min="exclusiveMinimum" in sub,
        exclude_max="exclusiveMaximum" in sub,
        allow_nan=False,
        allow_infinity=False,
        allow_subnormal=False,
    )


def toml_text(data: dict[str, Any]) -> str:
    """``data`` as TOML: scalars and arrays as ``key = value``, every table inline (valid TOML
    for any nesting of tables, arrays, strings, numbers and booleans)."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in data.items())


def _key(name: str) -> str:
    return name if name and all(c.isalnum() or c in "_-" for c in name) else _string(name)


def _string(text: str) -> str:
    return json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        assert math.isfinite(value)
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")

"""A small JSON Schema checker for the subset the log schemas use (type, properties, required,
additionalProperties, items, minItems, maxItems, enum). Returns the first problem as text, or None."""

from __future__ import annotations

_TYPES = {
    "object": lambda v: isinstance(v, dict),
    "array": lambda v: isinstance(v, list),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "null": lambda v: v is None,
}


def check(value, schema: dict, where: str = "$") -> str | None:
    """The first way `value` breaks `schema`, or None when it conforms."""
    kinds = schema.get("type")
    if kinds is not None:
        kinds = [kinds] if isinstance(kinds, str) else kinds
        if not any(_TYPES[k](value) for k in kinds):
            return f"{where}: expected {' or '.join(kinds)}, got {type(value).__name__}"
    if "enum" in schema and value not in schema["enum"]:
        return f"{where}: {value!r} not one of {schema['enum']}"
    if isinstance(value, dict):
        return _check_object(value, schema, where)
    if isinstance(value, list):
        return _check_array(value, schema, where)
    return None


def _check_object(value: dict, schema: dict, where: str) -> str | None:
    for key in schema.get("required", []):
        if key not in value:
            return f"{where}: missing required key {key!r}"
    props = schema.get("properties", {})
    extra = schema.get("additionalProperties", True)
    for key, item in value.items():
        if key in props:
            problem = check(item, props[key], f"{where}.{key}")
        elif extra is False:
            problem = f"{where}: unexpected key {key!r}"
        elif isinstance(extra, dict):
            problem = check(item, extra, f"{where}.{key}")
        else:
            problem = None
        if problem:
            return problem
    return None


def _check_array(value: list, schema: dict, where: str) -> str | None:
    if len(value) < schema.get("minItems", 0):
        return f"{where}: {len(value)} items, at least {schema['minItems']} required"
    if "maxItems" in schema and len(value) > schema["maxItems"]:
        return f"{where}: {len(value)} items, at most {schema['maxItems']} allowed"
    items = schema.get("items")
    if items:
        for i, item in enumerate(value):
            problem = check(item, items, f"{where}[{i}]")
            if problem:
                return problem
    return None

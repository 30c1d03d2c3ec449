"""The one checker of TOML tables against a schema: {key: (type, default)}.

A default of :data:`REQUIRED` must be given.  Floats accept integers and must be finite;
booleans are never numbers.  Every problem is an InputError that names the table.
"""
from __future__ import annotations

import math

from warp_opt.errors import InputError

REQUIRED = object()


def check_value(where: str, key: str, value, typ):
    """``value`` as ``typ`` (float for an int), or an InputError ``"{where} {key}: ..."``."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if typ is float and number:
        if not math.isfinite(value):
            raise InputError(f"{where} {key}: not a finite number")
        return float(value)
    if typ is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if typ not in (float, int) and isinstance(value, typ):
        return value
    raise InputError(f"{where} {key}: expected {typ.__name__}, got {type(value).__name__} ({value!r})")


def check_table(where: str, values: dict, schema: dict) -> dict:
    """The table with defaults filled in; ``where`` prefixes every message (e.g. ``[mesh]``)."""
    unknown = sorted(set(values) - set(schema))
    if unknown:
        raise InputError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {', '.join(sorted(schema))})")
    out = {}
    for key, (typ, default) in schema.items():
        if key not in values:
            if default is REQUIRED:
                raise InputError(f"{where}: missing key '{key}'")
            out[key] = default
        else:
            out[key] = check_value(where, key, values[key], typ)
    return out

"""Metadata records (``episode``, ``summary``) to and from MCAP's string-to-string maps.

A string field is stored as it is; every other field as compact JSON. Decoding is strict: a
missing or unknown key, or a value of the wrong type, is an error that names the record and key.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgspec

__all__ = ["decode_metadata", "encode_metadata"]

M = TypeVar("M", bound=msgspec.Struct)

_encoder = msgspec.json.Encoder()


def _is_str(annotation: Any) -> bool:
    return annotation is str


_FIELDS: dict[type, tuple[msgspec.structs.FieldInfo, ...]] = {}


def _fields(typ: type) -> tuple[msgspec.structs.FieldInfo, ...]:
    cached = _FIELDS.get(typ)
    if cached is None:
        cached = _FIELDS[typ] = msgspec.structs.fields(typ)
    return cached


def encode_metadata(record: msgspec.Struct) -> dict[str, str]:
    """Flatten ``record`` into MCAP metadata (field order preserved)."""
    out: dict[str, str] = {}
    for field in _fields(type(record)):
        value = getattr(record, field.name)
        out[field.encode_name] = value if _is_str(field.type) else _encoder.encode(value).decode()
    return out


def decode_metadata(typ: type[M], mapping: dict[str, str], *, record_name: str) -> M:
    """Rebuild a metadata record of type ``typ`` from its string map.

    Raises:
        ValueError: naming the record and the key that is missing, unknown or mistyped.
    """
    fields = {f.encode_name: f for f in _fields(typ)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ValueError(f"metadata {record_name!r} has unknown key(s) {', '.join(unknown)}")
    values: dict[str, Any] = {}
    for key, field in fields.items():
        if key not in mapping:
            if field.required:
                raise ValueError(f"metadata {record_name!r} lacks required key {key!r}")
            continue
        raw = mapping[key]
        if _is_str(field.type):
            values[field.name] = raw
            continue
        try:
            values[field.name] = msgspec.json.decode(raw, type=field.type)
        except msgspec.ValidationError as exc:
            raise ValueError(f"metadata {record_name!r} key {key!r}: {exc}") from None
        except msgspec.DecodeError as exc:
            raise ValueError(f"metadata {record_name!r} key {key!r} is not JSON: {exc}") from None
    try:
        return typ(**values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"metadata {record_name!r}: {exc}") from None

"""YAML configuration files loaded into frozen dataclasses, with strict validation.

Every config file has a ``version:`` key. Unknown keys, missing keys and values of
the wrong type are errors that name the file, the key path and what is allowed.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml

T = TypeVar("T")

SUPPORTED_VERSION = 1


class ConfigError(ValueError):
    """A configuration file or value is invalid; the message names file and key."""


def read_yaml(path: Path) -> object:
    """The parsed contents of a YAML file.

    Raises:
        ConfigError: the file is missing or not valid YAML (the message names it).
    """
    try:
        return yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {error}") from None


def load_config(path: str | Path, schema: type[T]) -> T:
    """Load a YAML file into the frozen dataclass ``schema``.

    Args:
        path: the YAML file.
        schema: a dataclass type; nested dataclasses, tuples, lists, literals,
            optionals and plain scalars are supported.

    Raises:
        ConfigError: the file is missing, unreadable or does not match ``schema``.
    """
    path = Path(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    version = raw.pop("version", None)
    if version != SUPPORTED_VERSION:
        raise ConfigError(f"{path}: key 'version' must be {SUPPORTED_VERSION}, got {version!r}")
    return parse(raw, schema, str(path), "")


def parse(value: Any, schema: Any, source: str, key: str) -> Any:
    """Convert a parsed YAML value to ``schema``; errors name ``source`` and ``key``."""
    origin = typing.get_origin(schema)
    if dataclasses.is_dataclass(schema) and isinstance(schema, type):
        return _parse_dataclass(value, schema, source, key)
    if origin is Literal:
        return _parse_literal(value, typing.get_args(schema), _where(source, key))
    if origin in (typing.Union, types.UnionType):
        return _parse_union(value, typing.get_args(schema), source, key)
    if origin is dict:
        return _parse_mapping(value, typing.get_args(schema), source, key)
    if origin is tuple:
        return _parse_tuple(value, typing.get_args(schema), source, key)
    if schema in _SCALARS:
        return _parse_scalar(value, schema, _where(source, key))
    raise TypeError(f"unsupported config type {schema!r} at {key}")


def _where(source: str, key: str) -> str:
    return f"{source}: key '{key or '<root>'}'"


def _parse_literal(value: Any, allowed: tuple[Any, ...], where: str) -> Any:
    if value not in allowed:
        raise ConfigError(f"{where} must be one of {list(allowed)}, got {value!r}")
    return value


def _parse_union(value: Any, options: tuple[Any, ...], source: str, key: str) -> Any:
    """The first option that parses (None for None where the union allows it)."""
    if value is None and type(None) in options:
        return None
    errors = []
    for option in (option for option in options if option is not type(None)):
        try:
            return parse(value, option, source, key)
        except ConfigError as error:
            errors.append(str(error))
    raise ConfigError(
        errors[0] if len(errors) == 1 else f"{_where(source, key)}: {'; '.join(errors)}"
    )


def _parse_mapping(value: Any, types_: tuple[Any, ...], source: str, key: str) -> dict[Any, Any]:
    key_type, value_type = types_
    if not isinstance(value, dict):
        raise ConfigError(f"{_where(source, key)} must be a mapping, got {value!r}")
    return {
        parse(k, key_type, source, f"{key}.{k}"): parse(v, value_type, source, f"{key}.{k}")
        for k, v in value.items()
    }


def _parse_tuple(value: Any, args: tuple[Any, ...], source: str, key: str) -> tuple[Any, ...]:
    """A list as a tuple: of any length (``tuple[X, ...]``) or of exactly the types given."""
    where = _where(source, key)
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{where} must be a list, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(parse(v, args[0], source, f"{key}[{i}]") for i, v in enumerate(value))
    if len(value) != len(args):
        raise ConfigError(f"{where} must be a list of {len(args)} values, got {value!r}")
    items = enumerate(zip(value, args, strict=True))
    return tuple(parse(v, a, source, f"{key}[{i}]") for i, (v, a) in items)


_SCALARS: dict[type, tuple[tuple[type, ...], str]] = {
    float: ((int, float), "a number"),
    int: ((int,), "an integer"),
    bool: ((bool,), "true or false"),
    str: ((str,), "a string"),
}
"""Each scalar type: the YAML values it takes, and how an error names it."""


def _parse_scalar(value: Any, schema: type, where: str) -> Any:
    accepted, name = _SCALARS[schema]
    if (isinstance(value, bool) and schema is not bool) or not isinstance(value, accepted):
        raise ConfigError(f"{where} must be {name}, got {value!r}")
    return float(typing.cast(float, value)) if schema is float else value


def _parse_dataclass(value: Any, schema: type[T], source: str, key: str) -> T:
    where = f"{source}: key '{key or '<root>'}'"
    if not isinstance(value, dict):
        raise ConfigError(f"{where} must be a mapping, got {value!r}")
    hints = typing.get_type_hints(schema)
    fields = {f.name: f for f in dataclasses.fields(schema)}  # type: ignore[arg-type]
    unknown = sorted(set(value) - set(fields))
    if unknown:
        prefix = f"{key}." if key else ""
        raise ConfigError(
            f"{source}: unknown key '{prefix}{unknown[0]}' (allowed: {', '.join(sorted(fields))})"
        )
    kwargs = {}
    for name, field in fields.items():
        child = f"{key}.{name}" if key else name
        if name in value:
            kwargs[name] = parse(value[name], hints[name], source, child)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{source}: missing key '{child}'")
    try:
        return schema(**kwargs)
    except ValueError as error:
        raise ConfigError(f"{where}: {error}") from None

"""The one serialiser of the project's config dataclasses, and dotted-path overrides.

Every config (`TrainConfig` and its sections: `AgentConfig`, `LSImagineConfig`, `CognitionConfig`,
...) is a tree of dataclasses. `to_dict` turns one into plain JSON/YAML data (tuples become lists),
`from_dict` rebuilds it and refuses keys the dataclass does not have (they mean a config written
by other code), and `set_path` applies one `section.field=value` override with the field's type
checked, so a bad value is refused with its path before anything is built.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

import yaml


def to_dict(config: Any) -> Any:
    """Plain (JSON-able) data of a config dataclass; tuples become lists."""
    if dataclasses.is_dataclass(config):
        return {f.name: to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, (tuple, list)):
        return [to_dict(v) for v in config]
    return config


def from_dict(cls: type, data: dict[str, Any], path: str = "") -> Any:
    """Inverse of `to_dict`. Keys the dataclass lacks are an error; keys it has that `data` lacks
    take their defaults."""
    if not isinstance(data, dict):
        raise ValueError(f"{path or cls.__name__}: expected a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"{path or cls.__name__}: unknown config keys {unknown}; valid: {', '.join(names)}")
    return cls(**{k: _convert(hints[k], v, f"{path}{k}") for k, v in data.items()})


def _convert(hint: Any, value: Any, path: str) -> Any:
    if value is None:
        return None
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, path + ".")
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(hint):
            if arg is type(None):
                continue
            if dataclasses.is_dataclass(arg) and isinstance(value, dict):
                return from_dict(arg, value, path + ".")
            if (arg is tuple or typing.get_origin(arg) is tuple) and isinstance(value, list):
                return _convert(arg, value, path)
        return value
    if hint is tuple:
        return tuple(value)
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts (a `to_dict` result) flattened to dotted keys ("behavior.entropy"); lists
    (the heads) stay one value."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def parse_value(text: str) -> Any:
    """A command-line value, read as a YAML scalar or list (128, 3e-4, true, [1, 2], null)."""
    return yaml.safe_load(text) if text != "" else ""


def check_type(hint: Any, value: Any, path: str) -> Any:
    """`value` coerced to a field's type hint, or ValueError naming `path` and what was expected."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return check_type(arg, value, path)
            except ValueError as e:
                errors.append(str(e))
        raise ValueError(errors[0] if errors else f"{path}: bad value {value!r}")
    if origin is typing.Literal:
        if value in typing.get_args(hint):
            return value
        raise ValueError(f"{path}: expected one of {', '.join(map(str, typing.get_args(hint)))}, got {value!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise ValueError(f"{path}: expected true/false, got {value!r}")
    if hint in (int, float) and isinstance(value, str):
        # YAML 1.1 reads exponents without a dot (3e-4, 1e5) as strings.
        try:
            value = float(value)
        except ValueError:
            pass
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise ValueError(f"{path}: expected an integer, got {value!r}")
    if hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ValueError(f"{path}: expected a number, got {value!r}")
    if hint is str:
        if isinstance(value, (dict, list)):
            raise ValueError(f"{path}: expected a string, got {value!r}")
        return str(value)
    if (hint is list or origin is list) and not isinstance(value, list):
        raise ValueError(f"{path}: expected a list, got {value!r}")
    return value


def set_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    """`obj` (a config dataclass) with the field at `path` set to `value`, type-checked; a new
    object, built through the dataclass so its own validation runs. `full`: the whole dotted key,
    for messages."""
    if not dataclasses.is_dataclass(obj):
        raise ValueError(f"{full}: {'.'.join(path)} is not a config section")
    hints = typing.get_type_hints(type(obj))
    name = path[0]
    if name not in hints:
        raise ValueError(f"unknown config field {full}; valid at this level: {', '.join(sorted(hints))}")
    current = getattr(obj, name)
    if len(path) > 1:
        return dataclasses.replace(obj, **{name: set_path(current, path[1:], value, full)})
    if dataclasses.is_dataclass(current) or (isinstance(current, tuple) and
                                             any(dataclasses.is_dataclass(v) for v in current)):
        raise ValueError(f"{full} is a section; set one of its fields instead")
    if isinstance(current, tuple) and not (value is None and type(None) in typing.get_args(hints[name])):
        # a tuple of numbers (one per phase, a range, ...): a list of the same length
        if not isinstance(value, list) or len(value) != len(current):
            raise ValueError(f"{full}: expected a list of {len(current)} values, got {value!r}")
        return dataclasses.replace(obj, **{name: tuple(check_type(type(c), v, full) for c, v in zip(current, value))})
    value = check_type(hints[name], value, full)
    return dataclasses.replace(obj, **{name: _convert(hints[name], value, full)})

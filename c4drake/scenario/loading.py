"""Loading a scenario file: pydrake's `yaml_load_typed` on the schema (`c4drake.scenario.schema`)
behind a type checker of the YAML text that names the field of any mistake, the generic
robot's values (`apply_robot`), then the checks (`Scenario.validate`, `validate_motion`).

(No `from __future__ import annotations`: see `c4drake.scenario.schema`.)
"""

import dataclasses
import typing
import warnings
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from c4drake.errors import InputError
from c4drake.model.robots import GenericRobot
from c4drake.scenario.checks import ROBOT_FIELDS, robot_values, scenario_field
from c4drake.scenario.schema import Scenario, check_duration
from c4drake.validation import parse_yaml, read_text, written_tag, yaml_repr


def apply_robot(scenario: "Scenario") -> "Scenario":
    """The scenario with a generic robot's mass, CoM, inertia and tension limits as the plant's
    and the allocator's (a C4 scenario unchanged). A field given both ways must agree; one left
    at its default takes the robot's."""
    if not isinstance(scenario.geometry, GenericRobot):
        return scenario
    values = robot_values(scenario.geometry.robot())
    defaults = Scenario(geometry=scenario.geometry)
    changes = {"plant": {}, "allocator": {}}
    for field, value in values.items():
        given = scenario_field(scenario, field)
        if given != scenario_field(defaults, field) and not np.array_equal(
                np.asarray(given, dtype=float), value):
            raise InputError(f"{field} = {given!r}: a generic robot gives it (geometry."
                             f"{dict(ROBOT_FIELDS)[field]} = {value!r}); leave {field} out")
        part, name = field.split(".")
        changes[part][name] = value
    return dataclasses.replace(
        scenario, plant=dataclasses.replace(scenario.plant, **changes["plant"]),
        allocator=dataclasses.replace(scenario.allocator, **changes["allocator"]))


def _relative_files(scenario: "Scenario", folder: Path) -> "Scenario":
    """A generic robot's CASPR file names taken relative to the scenario file's `folder`."""
    g = scenario.geometry
    if not isinstance(g, GenericRobot) or g.caspr_bodies is None and g.caspr_cables is None:
        return scenario
    files = {name: str(folder / getattr(g, name)) for name in ("caspr_bodies", "caspr_cables")
             if getattr(g, name) is not None}
    return dataclasses.replace(scenario, geometry=dataclasses.replace(g, **files))


def _schema_fields(schema):
    """{name: type} of a dataclass or of a pydrake struct bound with DefAttributesUsingSerialize."""
    if dataclasses.is_dataclass(schema):
        return {f.name: f.type for f in dataclasses.fields(schema)}
    bound = getattr(schema, "__fields__", None)
    return None if bound is None else {f.name: f.type for f in bound}


#: What a value of each primitive type must be, for the messages: (one, several).
_PRIMITIVES = {float: ("a number", "numbers"), int: ("an integer", "integers"),
               str: ("a string", "strings"), bool: ("true or false", "booleans")}


def _describe(kind, plural: bool = False) -> str:
    """What a value of the schema type `kind` must be, e.g. "a list of numbers"."""
    if kind in _PRIMITIVES:
        return _PRIMITIVES[kind][plural]
    args = [t for t in typing.get_args(kind) if t is not type(None)]
    if typing.get_origin(kind) is Union:
        return " or ".join(_describe(t, plural) for t in args if not (t is int and float in args))
    if typing.get_origin(kind) is list:
        return ("lists of " if plural else "a list of ") + _describe(args[0], plural=True)
    if typing.get_origin(kind) is dict:
        return ("mappings" if plural else "a mapping") + " of names to " + _describe(args[1], True)
    return f"{'mappings' if plural else 'a mapping'} of the keys {', '.join(_schema_fields(kind))}"


def _fits_primitive(value, kind) -> bool:
    """Whether `yaml_load_typed` takes the raw `value` for the primitive type `kind`."""
    if type(value) is kind or (kind is float and type(value) is int):
        return True
    if kind is int and type(value) is float:
        return value.is_integer()
    if kind in (float, int) and type(value) is str:
        try:
            kind(value)
        except ValueError:
            return False
        return True
    return kind is bool and value in ("true", "false")


def _check_value(value, kind, name: str) -> None:
    """InputError unless the raw YAML `value` (as `yaml_load` gives it) fits the schema type
    `kind` of the field `name` (its full path, e.g. `plant.mass`): the first unknown key, wrong
    type tag or value of the wrong type, named.

    Mirrors what `yaml_load_typed` accepts, so that its own messages are never the user's."""
    args = typing.get_args(kind)
    tag = value.get("_tag") if isinstance(value, dict) else None
    if typing.get_origin(kind) is Union:
        if value is None and type(None) in args:
            return
        options = [t for t in args if t is not type(None)]
        if tag is not None:
            tagged = [t for t in options if "!" + getattr(t, "__name__", "") == tag]
            if not tagged:
                raise InputError(f"{name}: unknown type tag {written_tag(tag)}; allowed: "
                                 f"{', '.join('!' + t.__name__ for t in options)}")
            value = {k: v for k, v in value.items() if k != "_tag"}
            options = tagged
        if all(t in _PRIMITIVES for t in options):
            if not (type(value) in options or _fits_primitive(value, options[0])):
                raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
            return
        scalars = [t for t in options if t in _PRIMITIVES]
        if scalars and typing.get_origin(options[0]) is list:  # a list, or one scalar
            # (of the scalar types exactly: pydrake would turn a string into its characters)
            if not isinstance(value, list) and type(value) not in scalars:
                raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
            if not isinstance(value, list):
                return
        _check_value(value, options[0], name)
    elif kind in _PRIMITIVES:
        if not _fits_primitive(value, kind):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
    elif typing.get_origin(kind) is dict:
        if not isinstance(value, dict) or tag is not None:
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
        for key, item in value.items():
            if not isinstance(key, str) or not _fits_primitive(item, args[1]):
                raise InputError(f"{name}.{key} = {yaml_repr(item)}: must be "
                                 f"{_describe(args[1])}")
    elif typing.get_origin(kind) is list:
        if not isinstance(value, list):
            example = f", e.g. [{value!r}]" if type(value) in (int, float) else ""
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}{example}")
        if args[0] not in _PRIMITIVES:
            for i, item in enumerate(value):
                _check_value(item, args[0], f"{name}[{i}]")
        elif not all(_fits_primitive(item, args[0]) for item in value):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
    else:
        fields = _schema_fields(kind)
        if not isinstance(value, dict):
            raise InputError(f"{name} = {yaml_repr(value)}: must be {_describe(kind)}")
        if tag is not None:
            raise InputError(f"{name}: type tag {written_tag(tag)}: not allowed here (only the "
                             "trajectory takes one)")
        for key, item in value.items():
            field = f"{name}.{key}" if name else str(key)
            if key not in fields:
                raise InputError(f"unknown key {field!r}: {name or 'a scenario'} has the keys "
                                 f"{', '.join(fields)}")
            _check_value(item, fields[key], field)


def _check_text(text: str, where: str) -> None:
    """InputError naming `where` (the file, or --set) unless `text` is YAML syntax whose raw
    mapping fits the `Scenario` schema."""
    raw = parse_yaml(text, where)
    if not isinstance(raw, dict):
        if where == "--set":
            what, example = f"--set = {text!r}", "'{controller: {omega_n: 250}}'"
        else:
            what = f"{where}: {'empty' if raw is None else f'the document is {raw!r}'}"
            example = "plant: {mass: 120}"
        raise InputError(f"{what}: must be a YAML mapping of the scenario's keys "
                         f"({', '.join(_schema_fields(Scenario))}), e.g. {example}")
    try:
        _check_value(raw, Scenario, "")
    except InputError as e:
        raise InputError(f"{where}: {e}") from None


def load_scenario(path, text: Optional[str | Sequence[str]] = None, check_motion: bool = True,
                  for_simulation: bool = False, duration: Optional[float] = None) -> Scenario:
    """Load a scenario from a YAML file, then apply the YAML `text` (overrides; several in
    order if a sequence) if given, then `duration` (s) if given, before any check.

    Unknown keys, wrong types and out-of-range values raise one InputError naming the field and
    where it came from — the file, `--set` for `text` (the command line's option), `--duration`
    for `duration`; a YAML syntax error names the line and column, e.g. `FILE:3:15: …`. So do a
    start or a path outside the frame or below the lower pulleys (`Scenario.validate_motion`),
    unless `check_motion` is False (a workspace study asks about other pulley heights than the
    scenario's). `for_simulation` also checks that the log fits (`MAX_LOG_SAMPLES`) and warns,
    with a `TensionLimitWarning` (one per finding, with the time and the size of the excess),
    where the commands would exceed the tension limits (`Scenario.tension_limit_warnings`).
    """
    path = Path(path)
    if duration is not None:
        check_duration(duration, "--duration")
    file_text = read_text(path, "scenario file", "YAML")
    _check_text(file_text, str(path))
    texts = [t for t in ([text] if isinstance(text, str) else text or ()) if t]
    for t in texts:
        _check_text(t, "--set")
    given = [option for option, value in (("--set", bool(texts)),
                                          ("--duration", duration is not None)) if value]
    where = f"{path}{' with ' + ' and '.join(given) if given else ''}"
    try:
        scenario = yaml_load_typed(schema=Scenario, data=file_text, defaults=Scenario())
        for t in texts:
            scenario = yaml_load_typed(schema=Scenario, data=t, defaults=scenario)
    except (RuntimeError, TypeError, ValueError, AssertionError, AttributeError) as e:
        raise InputError(f"{where}: {e}") from None
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=float(duration))
    try:
        scenario = apply_robot(_relative_files(scenario, path.parent))
        scenario.validate()
        if check_motion or for_simulation:
            scenario.validate_motion()
        if for_simulation:
            scenario.validate_log_size()
    except InputError as e:
        raise InputError(f"{where}: {e}") from None
    if for_simulation:
        for message in scenario.tension_limit_warnings():
            warnings.warn(TensionLimitWarning(f"{path}: {message}"), stacklevel=2)
    return scenario


class TensionLimitWarning(UserWarning):
    """The scenario's trajectory or start asks for more than the tension limits allow."""

"""Checks for user input: each returns the value (as floats, text or raw YAML) or raises one
`InputError` whose message names the field, the value and what is allowed ("field = value: must
be …"), or for YAML text the place ("FILE:LINE:COLUMN: what is wrong")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_data

from c4drake.errors import InputError


def _as_float(value) -> float:
    if isinstance(value, (bool, str)):
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan


def finite_number(value, field: str, unit: str, minimum=None, strict=False,
                  maximum=None) -> float:
    """`value` as a float; it must be finite, ≥ `minimum` (> with `strict`) and ≤ `maximum`."""
    number = _as_float(value)
    bad = not np.isfinite(number) or (minimum is not None and (
        number <= minimum if strict else number < minimum)) or (
        maximum is not None and number > maximum)
    if bad:
        allowed = "a finite number"
        if minimum is not None and maximum is not None:
            allowed += f" in {'(' if strict else '['}{minimum:g}, {maximum:g}]"
        elif minimum is not None:
            allowed += f" {'>' if strict else '≥'} {minimum:g}"
        elif maximum is not None:
            allowed += f" ≤ {maximum:g}"
        raise InputError(f"{field} = {value!r}: must be {allowed} ({unit})")
    return number


def positive_number(value, field: str, unit: str) -> float:
    """`value` as a float, or InputError unless it is a finite positive number."""
    number = _as_float(value)
    if not (np.isfinite(number) and number > 0.0):
        raise InputError(f"{field} = {value!r}: must be a positive number ({unit})")
    return number


def vector(value, field: str, size: int, unit: str, broadcast: bool = True,
           minimum=None) -> np.ndarray:
    """`value` as a float (size,) array: `size` finite numbers (or 1, repeated, if `broadcast`),
    each ≥ `minimum` if given."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        v = np.empty(0)
    if isinstance(value, bool) or (isinstance(value, (list, tuple)) and any(
            isinstance(x, bool) for x in value)):
        v = np.empty(0)
    if broadcast and v.size == 1 and size > 1:
        v = np.repeat(v, size)
    if v.shape != (size,) or not np.all(np.isfinite(v)) or (
            minimum is not None and np.any(v < minimum)):
        count = f"1 or {size}" if broadcast and size > 1 else f"{size}"
        bound = "" if minimum is None else f" ≥ {minimum:g}"
        raise InputError(f"{field} = {value!r}: must be {count} finite numbers{bound} ({unit})")
    return v


def vector3(value, field: str, unit: str = "m") -> np.ndarray:
    """`value` as a float (3,) array, or InputError unless it is three finite numbers."""
    return vector(value, field, 3, unit, broadcast=False)


def increasing_times(value, field: str) -> np.ndarray:
    """`value` as a float array of at least 2 finite times (s), from t ≥ 0, strictly increasing
    (a waypoint trajectory's or an orientation profile's knots)."""
    try:
        times = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        times = None
    if times is None or times.ndim != 1 or len(times) < 2 or not np.all(np.isfinite(times)) \
            or times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
        raise InputError(f"{field} = {value!r}: must be at least 2 finite times (s), from t ≥ 0, "
                         "strictly increasing")
    return times


def one_of(value, field: str, allowed) -> str:
    """`value` unless it is not among `allowed` (strings)."""
    if not isinstance(value, str) or value not in allowed:
        raise InputError(f"{field} = {value!r}: must be one of {', '.join(allowed)}")
    return value


#: The tags PyYAML's safe loader builds itself (standard YAML types, the merge key `<<`).
_STANDARD_TAGS = frozenset(yaml.SafeLoader.yaml_constructors) | {
    "tag:yaml.org,2002:merge", "tag:yaml.org,2002:value"}

#: What PyYAML's terse messages usually mean in a hand-written file.
_HINTS = {
    "mapping values are not allowed here":
        "check the indentation (the keys of one mapping line up) and quote a value with ': '",
    "expected <block end>": "check the indentation (the keys of one mapping line up)",
}


def yaml_repr(value, depth: int = 4, items: int = 12) -> str:
    """A raw YAML value as a message shows it: Python's repr, but true, false and null, and
    "…" past `depth` levels or `items` items (a recursive alias, `&a [*a]`, stays finite)."""
    if isinstance(value, bool) or value is None:
        return {True: "true", False: "false", None: "null"}[value]
    if isinstance(value, (list, dict)):
        if depth == 0:
            return "…"
        shown = [yaml_repr(v, depth - 1, items) if isinstance(value, list)
                 else f"{v}: {yaml_repr(value[v], depth - 1, items)}" for v in list(value)[:items]]
        shown += ["…"] if len(value) > items else []
        return ("[{}]" if isinstance(value, list) else "{{{}}}").format(", ".join(shown))
    return repr(value)


def written_tag(tag: str) -> str:
    """A YAML tag as a user writes it: `!!python/tuple` for `tag:yaml.org,2002:python/tuple`."""
    if tag.startswith("!"):
        return tag
    if tag.startswith("tag:yaml.org,2002:"):
        return "!!" + tag[len("tag:yaml.org,2002:"):]
    return f"!<{tag}>"


def read_text(path, what: str, kind: str = "YAML") -> str:
    """The UTF-8 text of the file `path`, or InputError naming it as `what` (e.g. "scenario file")
    and saying what it must be, `kind` text ("YAML", "G-code", "XML"), when it is missing, a
    directory, unreadable or not UTF-8 text."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{what} {str(path)!r}: is a directory, must be a {kind} file")
    if not path.is_file():
        raise InputError(f"{what} {str(path)!r}: no such file")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise InputError(f"{what} {str(path)!r}: cannot be read ({e.strerror})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"{what} {str(path)!r}: not a text file (byte {data[e.start]:#04x} at "
                         f"offset {e.start} is not UTF-8); must be {kind} text") from None


def parse_yaml(text: str, where: str):
    """The raw YAML of `text` (dicts, lists, scalars; a type tag on a mapping becomes its `_tag`
    key, as `pydrake.common.yaml.yaml_load` gives it).

    Raises InputError "WHERE:LINE:COLUMN: what is wrong" for a syntax error, and for a type tag
    that is not a standard YAML type on anything but a mapping. Nothing is ever constructed from
    a tag (no Python object, no code): the safe loader only builds plain data.
    """
    try:
        _check_tags(yaml.compose(text, Loader=yaml.SafeLoader), where)
        return yaml_load_data(text)
    except yaml.MarkedYAMLError as e:
        raise InputError(_syntax_message(e, where)) from None
    except yaml.reader.ReaderError as e:
        line = text.count("\n", 0, e.position) + 1
        column = e.position - text.rfind("\n", 0, e.position)
        code = e.character if isinstance(e.character, int) else ord(e.character)
        raise InputError(f"{where}:{line}:{column}: character U+{code:04X}: not allowed in YAML "
                         "(a control character)") from None
    except yaml.YAMLError as e:
        raise InputError(f"{where}: {e}") from None
    except RecursionError:
        raise InputError(f"{where}: nested too deeply (thousands of levels); a scenario needs "
                         "a few") from None


def _check_tags(root, where: str) -> None:
    """InputError at the first node with a non-standard tag that is the root or not a mapping:
    a type tag only chooses the kind of a mapping field, e.g. `trajectory: !CircleTrajectory`."""
    seen, stack = set(), [] if root is None else [(root, "the root")]
    while stack:
        node, kind = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if node.tag not in _STANDARD_TAGS and (
                kind == "the root" or not isinstance(node, yaml.MappingNode)):
            mark = node.start_mark
            raise InputError(f"{where}:{mark.line + 1}:{mark.column + 1}: type tag "
                             f"{written_tag(node.tag)} on {kind}: not allowed; a type tag only "
                             "chooses the kind of a mapping, e.g. trajectory: !CircleTrajectory "
                             "{…}")
        children = ([n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else [])
        stack += [(n, "a sequence" if isinstance(n, yaml.SequenceNode) else
                   "a scalar" if isinstance(n, yaml.ScalarNode) else "a mapping")
                  for n in reversed(children)]


def _syntax_message(error, where: str) -> str:
    """'WHERE:LINE:COLUMN: what is wrong (context from LINE:COLUMN); hint' of a PyYAML error."""
    mark = error.problem_mark or error.context_mark
    problem = (error.problem or error.context).replace("'<stream end>'", "the end of the text")
    problem = problem.replace("end of stream", "end of the text")
    context = error.context if error.problem else None
    if context and problem.startswith("but "):
        problem, context = f"{context}, {problem}", None
    message = f"{where}:{mark.line + 1}:{mark.column + 1}: {problem}"
    if context and error.context_mark is not None:
        start = error.context_mark
        message += f" ({context} from {start.line + 1}:{start.column + 1})"
    hints = [hint for start, hint in _HINTS.items() if problem.startswith(start)]
    return message + "".join(f"; {hint}" for hint in hints)

"""Reading a YAML document with key paths: each error names the file, the key, what was expected."""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from hqp.errors import InvalidStackFileError

__all__ = ["Node", "StackFileError", "key_path", "parse_yaml"]

_MISSING = object()
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class StackFileError(InvalidStackFileError):
    """A stack file is malformed.

    The message reads ``"<file>: <key path>: expected <what>, got <value>"``.

    Attributes:
        file: The file (or ``"<string>"`` for text).
        key: The key path, e.g. ``tasks.tracking.target.position`` or
            ``tasks['joint limits'].gain``; ``""`` for the document itself.
        expected: What the key should hold (or what went wrong there).
    """

    def __init__(self, file: str, key: str, expected: str) -> None:
        self.file, self.key, self.expected = file, key, expected
        where = f"{file}: {key}" if key else file
        super().__init__(f"{where}: {expected}")


def _brief(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


def key_path(path: str, key: Any) -> str:
    """``path`` extended by a mapping key (``a.b``, ``a['b c']``) or a list index (``a[2]``)."""
    if isinstance(key, int):
        return f"{path}[{key}]"
    if isinstance(key, str) and _IDENTIFIER.match(key):
        return f"{path}.{key}" if path else key
    return f"{path}[{key!r}]"


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (it would keep the last)."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            continue  # the constructor below reports an unhashable key
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"key {key!r} appears twice in one mapping (line {seen[key]} and line "
                f"{key_node.start_mark.line + 1})",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line + 1
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_mapping,  # type: ignore[arg-type]
)


def parse_yaml(text: str, file: str) -> Any:
    """The YAML document in ``text`` (safe types only; a repeated key is an error)."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise StackFileError(file, "", f"expected valid YAML{where}: {problem}") from None


@dataclass(frozen=True)
class Node:
    """A value of the document with where it is (file and key path)."""

    value: Any
    path: str
    file: str

    # ------------------------------------------------------------------ errors
    def error(self, expected: str, got: Any = _MISSING, *, hint: str = "") -> StackFileError:
        """A :class:`StackFileError` at this key: ``expected ..., got ...`` and a hint."""
        text = f"expected {expected}"
        if got is not _MISSING:
            text += f", got {_brief(got)}"
        return StackFileError(self.file, self.path, text + hint)

    def fail(self, message: str) -> StackFileError:
        """A :class:`StackFileError` at this key with a message of its own."""
        return StackFileError(self.file, self.path, message)

    # ------------------------------------------------------------------ structure
    def child(self, key: Any, value: Any) -> Node:
        """The node of ``value`` under ``key``."""
        return Node(value, key_path(self.path, key), self.file)

    def mapping(
        self, *, required: Iterable[str] = (), optional: Iterable[str] = (), what: str = ""
    ) -> dict[str, Node]:
        """A mapping with string keys: the required ones present, no others than those listed."""
        required, optional = tuple(required), tuple(optional)
        label = what or "a mapping"
        if not isinstance(self.value, dict):
            raise self.error(f"{label} (keys: {', '.join(required + optional)})", self.value)
        allowed = required + optional
        for key in self.value:
            if not isinstance(key, str):
                raise self.error(f"{label} with string keys", key)
            if allowed and key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.child(key, None).fail(
                    f"unknown key{hint}; expected one of: {', '.join(allowed)}"
                )
        for key in required:
            if key not in self.value:
                raise self.child(key, None).fail(f"missing: {label} needs the key {key!r}")
        return {k: self.child(k, v) for k, v in self.value.items()}

    def named(self, *, what: str) -> dict[str, Node]:
        """A mapping of names (non-empty strings) to values."""
        if not isinstance(self.value, dict):
            raise self.error(f"a mapping of {what}, name -> entry", self.value)
        out = {}
        for key, value in self.value.items():
            if not isinstance(key, str) or not key:
                raise self.error(f"{what} named by non-empty strings", key)
            out[key] = self.child(key, value)
        return out

    def items(self, *, what: str, min_length: int = 0) -> list[Node]:
        """A list (of at least ``min_length`` entries)."""
        if not isinstance(self.value, list) or len(self.value) < min_length:
            more = f" of at least {min_length}" if min_length else ""
            raise self.error(f"a list{more} of {what}", self.value)
        return [self.child(i, v) for i, v in enumerate(self.value)]

    # ------------------------------------------------------------------ scalars
    def string(self, *, choices: Iterable[str] | None = None, what: str = "a string") -> str:
        """A non-empty string (one of ``choices`` if given)."""
        options = tuple(choices) if choices is not None else None
        if not isinstance(self.value, str) or not self.value:
            expected = f"one of {', '.join(options)}" if options else what
            raise self.error(expected, self.value)
        if options is not None and self.value not in options:
            close = difflib.get_close_matches(self.value, options, n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.error(f"one of {', '.join(options)}", self.value, hint=hint)
        return self.value

    def number(self, *, what: str = "a number") -> float:
        """A finite number (a YAML int or float, not a boolean)."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            raise self.error(what, v)
        return float(v)

    def positive(self, *, what: str = "a number > 0") -> float:
        """A finite number > 0."""
        x = self.number(what=what)
        if x <= 0:
            raise self.error(what, self.value)
        return x

    def integer(self, *, what: str = "an integer") -> int:
        """An integer (not a boolean)."""
        v = self.value
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise self.error(what, v)
        return int(v)

    def boolean(self) -> bool:
        """``true`` or ``false``."""
        if not isinstance(self.value, bool):
            raise self.error("true or false", self.value)
        return self.value

    def vector(self, size: int | None = None, *, what: str = "numbers") -> NDArray[np.float64]:
        """A list of finite numbers (``size`` of them if given)."""
        v = self.value
        count = f"{size} " if size is not None else ""
        ok = isinstance(v, list) and (size is None or len(v) == size) and len(v) > 0
        if ok:
            ok = all(
                isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        if not ok:
            raise self.error(f"a list of {count}{what}", v)
        return np.array(v, dtype=float)

    def matrix(self, rows: int | None, cols: int, *, what: str = "numbers") -> NDArray[np.float64]:
        """A list of ``rows`` lists of ``cols`` finite numbers."""
        shape = f"{rows if rows is not None else 'k'} x {cols}"
        if not isinstance(self.value, list) or (rows is not None and len(self.value) != rows):
            raise self.error(f"a {shape} list of lists of {what}", self.value)
        if not self.value:
            raise self.error(f"a {shape} list of lists of {what}", self.value)
        out = [self.child(i, row).vector(cols, what=what) for i, row in enumerate(self.value)]
        return np.array(out)

    def strings(self, *, what: str = "names") -> list[str]:
        """A list of non-empty strings."""
        v = self.value
        if not isinstance(v, list) or not all(isinstance(s, str) and s for s in v):
            raise self.error(f"a list of {what}", v)
        return list(v)

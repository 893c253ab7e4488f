"""Reading input files: bounded, UTF-8, strict YAML. Every file nscli reads goes through here.

One function, :func:`read_yaml`, for scenarios, robot descriptions, suites and sweep files
(and :func:`parse_yaml` for YAML text from an option). What it refuses, with a message
naming the file, the line and the limit (README, "Limits"):

- anything that is not a regular file (a directory, a FIFO, ``/dev/zero``), files above
  :data:`MAX_FILE_BYTES` (checked on the bytes read, not on the size the file claims);
- text that is not UTF-8 (a UTF-8 byte order mark is allowed), NUL bytes;
- duplicate keys in any mapping (both line numbers: PyYAML lets the last one win);
- more than :data:`MAX_NODES` nodes once aliases are expanded (an alias bomb is a few hundred
  bytes), scalars above :data:`MAX_EXPANDED_CHARS` characters in total after expansion,
  recursive aliases, nesting deeper than :data:`MAX_DEPTH`, integer literals longer than
  :data:`MAX_INT_DIGITS` digits, lists longer than :data:`MAX_LIST`.

Scalars follow YAML 1.2 where PyYAML's YAML 1.1 rules surprise: ``1:30`` is the text
"1:30" (not the base-60 integer 90), ``1e-3`` is a float; ``0o17`` and ``0b1`` are text.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from .errors import NscliError, ScenarioError

#: the largest input file [bytes]; the shipped files are below 10 kB
MAX_FILE_BYTES = 1 << 20
#: nodes (mappings, lists, scalars) of one document with aliases expanded
MAX_NODES = 100_000
#: characters of all scalars of one document with aliases expanded
MAX_EXPANDED_CHARS = 4 << 20
#: nesting of mappings and lists
MAX_DEPTH = 64
#: items of one list
MAX_LIST = 10_000
#: digits of an integer literal (a float has 17 significant digits; 10^30 is plenty)
MAX_INT_DIGITS = 30

ErrorType = Callable[[str, str, str], NscliError]


class InputError(ScenarioError):
    """A file cannot be read as bounded, strict YAML (a ScenarioError: file, key path, message)."""


class _Refused(Exception):
    def __init__(self, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.message, self.line = message, line


class Loader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys, deep nesting, long lists and huge integers,
    with YAML 1.2 ints and floats (no base-60, ``1e-3`` is a float)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", mark.line + 1)
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.SequenceNode) and len(node.value) > MAX_LIST:
            raise _Refused(f"a list of {len(node.value)} items; at most {MAX_LIST} are read", node.start_mark.line + 1)
        return node

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for knode, _ in node.value:  # before merge keys (<<) are flattened in: an own key may override them
                if _merged(knode):
                    continue
                key = self.construct_object(knode, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise _Refused("a mapping key must be a plain value, not a list or mapping",
                                   knode.start_mark.line + 1) from None
                line = knode.start_mark.line + 1
                if key in seen:
                    raise _Refused(f"duplicate key {_short(key)} (lines {seen[key]} and {line}); "
                                   "YAML keeps only the last one, so give each key once", line)
                seen.setdefault(key, line)
        return super().construct_mapping(node, deep)

    def construct_yaml_int(self, node):
        text = str(node.value).replace("_", "").lstrip("+-")
        if len(text) > MAX_INT_DIGITS:
            raise _Refused(f"an integer of {len(text)} digits; at most {MAX_INT_DIGITS} are read "
                           "(write large numbers as floats, 1.0e40)", node.start_mark.line + 1)
        return super().construct_yaml_int(node)


def _merged(knode) -> bool:
    return knode.tag == "tag:yaml.org,2002:merge"


Loader.add_constructor("tag:yaml.org,2002:int", Loader.construct_yaml_int)
Loader.add_constructor("tag:yaml.org,2002:map", Loader.construct_yaml_map)
Loader.yaml_implicit_resolvers = {  # dates stay text too (2024-01-01 is not a datetime.date)
    k: [(tag, rx) for tag, rx in v if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
                                                  "tag:yaml.org,2002:timestamp")]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
Loader.add_implicit_resolver("tag:yaml.org,2002:int", re.compile(r"^[-+]?(?:0|[1-9][0-9_]*|0x[0-9a-fA-F_]+)$"),
                             list("-+0123456789"))
Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)"
               r"|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."))


def _short(v: Any, limit: int = 40) -> str:
    from .errors import short

    return short(v, limit)


def _expanded_size(root) -> None:
    """Nodes and scalar characters of the document with aliases expanded, computed on the
    node graph (each shared node once, so this is linear in the file, not in the expansion)."""
    memo: dict[int, tuple[int, int]] = {}
    active: set[int] = set()

    def size(node) -> tuple[int, int]:
        key = id(node)
        if key in memo:
            return memo[key]
        if key in active:
            raise _Refused("a recursive alias (an anchor used inside itself)", node.start_mark.line + 1)
        if isinstance(node, yaml.ScalarNode):
            out = (1, len(node.value))
        else:
            active.add(key)
            n, c = 1, 0
            children = node.value if isinstance(node, yaml.SequenceNode) else [x for kv in node.value for x in kv]
            for ch in children:
                dn, dc = size(ch)
                n, c = n + dn, c + dc
                if n > MAX_NODES:
                    raise _Refused(f"more than {MAX_NODES} values once aliases are expanded", node.start_mark.line + 1)
                if c > MAX_EXPANDED_CHARS:
                    raise _Refused(f"more than {MAX_EXPANDED_CHARS} characters of text once aliases are expanded",
                                   node.start_mark.line + 1)
            active.discard(key)
            out = (n, c)
        memo[key] = out
        return out

    size(root)


_PLAIN = (str, int, float, bool, type(None))


def _plain(data: Any) -> None:
    """Only mappings, lists, text, numbers, booleans and null (no !!set, !!binary, dates)."""
    stack, seen = [(data, "")], set()
    while stack:
        node, path = stack.pop()
        if isinstance(node, dict):
            if id(node) in seen:
                continue
            seen.add(id(node))
            stack += [(v, f"{path}.{k}" if path else str(k)) for k, v in node.items()]
            bad = [k for k in node if not isinstance(k, _PLAIN)]
        elif isinstance(node, list):
            if id(node) in seen:
                continue
            seen.add(id(node))
            stack += [(v, f"{path}[{i}]") for i, v in enumerate(node)]
            bad = []
        else:
            bad = [] if isinstance(node, _PLAIN) else [node]
        if bad:
            raise _Refused(f"{path or 'the document'}: a {type(bad[0]).__name__} value ({_short(bad[0])}); only "
                           "mappings, lists, text, numbers, true/false and null are read")


def parse_yaml(text: str, file: str = "<text>", error: ErrorType = InputError) -> Any:
    """Parse YAML ``text`` under the rules above; ``error(file, path, message)`` is raised."""
    if "\x00" in text:
        raise error(file, "", "contains NUL bytes: not a text file")
    loader = Loader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        _expanded_size(root)
        data = loader.construct_document(root)
        _plain(data)
        return data
    except _Refused as exc:
        where = f"line {exc.line}: " if exc.line else ""
        raise error(file, "", f"{where}{exc.message}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise error(file, "", f"not valid YAML: {where}{getattr(exc, 'problem', None) or exc}") from None
    except RecursionError:
        raise error(file, "", f"nested too deeply (at most {MAX_DEPTH} levels)") from None
    finally:
        loader.dispose()


_READ: dict[str, None] = {}  # files read in this process, in order (the last 50)


def forget_files_read() -> None:
    """Start a new list (at the start of a command)."""
    _READ.clear()


def files_read() -> list[str]:
    """The input files read in this process, first first (named in an internal-error message)."""
    return list(_READ)


def read_text(path: str | Path, error: ErrorType = InputError, what: str = "file") -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES`."""
    path = Path(path)
    f = str(path)
    _READ[f.replace("\x00", "\\0")] = None
    while len(_READ) > 50:
        del _READ[next(iter(_READ))]
    try:
        st = os.stat(path)
    except ValueError:
        raise error(_printable(f), "", "the file name contains a NUL character") from None
    except OSError as exc:
        raise error(f, "", f"cannot read the {what}: {_reason(exc)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f, "", f"is a directory, not a {what}; give the path of a {what} (a regular file)")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) or \
            stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file"
        raise error(f, "", f"is {kind}, not a {what} (only regular files are read)")
    if st.st_size > MAX_FILE_BYTES:
        raise error(f, "", f"is {st.st_size} bytes; a {what} may have at most {MAX_FILE_BYTES} bytes")
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise error(f, "", f"cannot read the {what}: {_reason(exc)}") from None
    if len(data) > MAX_FILE_BYTES:
        raise error(f, "", f"has more than {MAX_FILE_BYTES} bytes; a {what} may have at most {MAX_FILE_BYTES}")
    return decode(data, f, error)


def decode(data: bytes, file: str, error: ErrorType = InputError) -> str:
    """UTF-8 (with or without a byte order mark); anything else is refused with where it broke."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(file, "", "is UTF-16 text; save it as UTF-8")
    if b"\x00" in data:
        at = data.index(b"\x00")
        raise error(file, "", f"contains NUL bytes (first at byte {at}): a binary file, "
                              "or text in an encoding other than UTF-8")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise error(file, "", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); "
                              "save it as UTF-8") from None
    return text


def read_yaml(path: str | Path, error: ErrorType = InputError, what: str = "file") -> Any:
    """Read and parse a YAML file under the rules of this module."""
    return parse_yaml(read_text(path, error, what), str(path), error)


def peek_yaml(path: str | Path) -> Any:
    """The parsed file, or None if it cannot be read (for sniffing a file's type)."""
    try:
        return read_yaml(path)
    except NscliError:
        return None


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _printable(text: str) -> str:
    return text.replace("\x00", "\\0")


__all__ = ["MAX_DEPTH", "MAX_EXPANDED_CHARS", "MAX_FILE_BYTES", "MAX_INT_DIGITS", "MAX_LIST", "MAX_NODES",
           "InputError", "Loader", "decode", "parse_yaml", "peek_yaml", "read_text", "read_yaml"]

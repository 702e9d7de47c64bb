"""Reading untrusted input files and paths: regular files of bounded size, bounded nesting, safe names.

Every file a user hands to aeromanip (a config, a scenario, a vehicle, a campaign spec, a result
folder's JSON) is read through :func:`read_text`: it must be a regular file (a device such as
``/dev/zero`` would be read until memory runs out, a FIFO blocks forever), at most
:data:`MAX_INPUT_BYTES` long, and UTF-8. Parsed documents must nest at most :data:`MAX_NESTING`
levels (deeper ones overflow Python's stack in the parser or later in a deep copy). Paths that the
OS refuses (a name longer than the file-name limit, a component that is a file) become one-line
errors instead of ``OSError`` tracebacks. Names that become file names (a scenario's ``name``,
a controller) must be :func:`safe_name` s, so nothing is written outside the folder it belongs to.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from aeromanip.errors import AeromanipError, ConfigError

MAX_INPUT_BYTES = 16 << 20  # a config, scenario or spec is a few kB; 16 MiB leaves room for generated ones
MAX_NESTING = 32  # the deepest real document (an inertia in a joint table in a vehicle table) nests 5 levels
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]{0,63}$")


def show_path(path: str | os.PathLike[str]) -> str:
    """A path for a one-line message: shortened in the middle when it is very long."""
    text = os.fsdecode(path)
    if len(text) > 160:
        return f"{text[:60]}...{text[-60:]} ({len(text)} characters)"
    return text


def path_stat(path: str | os.PathLike[str], what: str, error: type[AeromanipError] = ConfigError
              ) -> os.stat_result | None:
    """``os.stat`` of ``path``, None if it does not exist; any other refusal of the OS (a name
    too long, no permission to look, a loop of links) is a one-line ``error`` naming ``what``."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:
        raise error(f"{what} '{show_path(path)}': {_reason(exc)}") from None
    except ValueError:  # an embedded NUL byte
        raise error(f"{what} '{show_path(path)}': not a valid path (contains a NUL byte)") from None


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "the path or one of its names is longer than the file system allows"
    return exc.strerror or str(exc)


def check_path(path: str | os.PathLike[str], what: str, error: type[AeromanipError] = ConfigError) -> None:
    """Refuse a path the OS cannot even look up (too long, NUL byte), before anything is made."""
    path_stat(path, what, error)
    parent = Path(path).absolute().parent
    while True:  # the nearest existing ancestor must be reachable too (a too-long middle component)
        st = path_stat(parent, what, error)
        if st is not None or parent == parent.parent:
            return
        parent = parent.parent


def read_text(path: str | os.PathLike[str], what: str, limit: int = MAX_INPUT_BYTES,
              error: type[AeromanipError] = ConfigError) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes; anything else is a one-line
    ``error`` naming ``what`` and the file."""
    shown = show_path(path)
    st = path_stat(path, what, error)
    if st is None:
        raise error(f"{what} '{shown}': not found")
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} '{shown}': is a directory, expected a file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} '{shown}': is not a regular file (a device, FIFO or socket cannot be read safely)")
    if st.st_size > limit:
        raise error(f"{what} '{shown}': is {st.st_size} bytes, more than the {limit} bytes a {what} may have")
    try:
        # O_NONBLOCK: if the file was swapped for a FIFO since the stat, opening it does not block
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"{what} '{shown}': cannot read: {_reason(exc)}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise error(f"{what} '{shown}': is not a regular file")
        chunks, size = [], 0
        while size <= limit:
            b = os.read(fd, min(1 << 20, limit + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
    except OSError as exc:
        raise error(f"{what} '{shown}': cannot read: {_reason(exc)}") from None
    finally:
        os.close(fd)
    if size > limit:  # grew after the stat
        raise error(f"{what} '{shown}': more than the {limit} bytes a {what} may have")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{what} '{shown}': cannot read: not UTF-8 text ({exc.reason} at byte {exc.start})") from None


def nesting_depth(obj: Any) -> int:
    """How deeply lists and tables nest in a parsed document (a scalar: 0), without recursion."""
    deepest = 0
    stack = [(obj, 0)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children = list(node.values())
        elif isinstance(node, (list, tuple)):
            children = list(node)
        else:
            continue
        deepest = max(deepest, depth + 1)
        if deepest > MAX_NESTING:
            return deepest
        stack.extend((c, depth + 1) for c in children)
    return deepest


def _check_depth(doc: Any, where: str, error: type[AeromanipError]) -> None:
    if nesting_depth(doc) > MAX_NESTING:
        raise error(f"{where}: nests lists or tables more than {MAX_NESTING} levels deep")


_PARSED: dict[str, dict[str, Any]] = {}
_PARSED_MAX = 64


def copy_document(v: Any) -> Any:
    """A copy of a parsed TOML or JSON document: its tables and arrays new, its scalars shared
    (immutable), about ten times faster than ``copy.deepcopy`` on such a tree."""
    if isinstance(v, dict):
        return {k: copy_document(x) for k, x in v.items()}
    if isinstance(v, list):
        return [copy_document(x) for x in v]
    return v


def parse_toml(text: str, where: str, error: type[AeromanipError] = ConfigError) -> dict[str, Any]:
    """A TOML document; a syntax error, a number Python refuses (an integer of 5,000 digits) or
    nesting beyond :data:`MAX_NESTING` is a one-line ``error`` starting with ``where``.

    A text parsed before is not parsed again (each run reads the same packaged files): the
    caller gets its own copy of the document."""
    done = _PARSED.get(text)
    if done is not None:
        return copy_document(done)
    doc = _parse_toml(text, where, error)
    if len(_PARSED) >= _PARSED_MAX:
        _PARSED.clear()
    _PARSED[text] = copy_document(doc)
    return doc


def _parse_toml(text: str, where: str, error: type[AeromanipError]) -> dict[str, Any]:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{where}: invalid TOML: {exc}") from None
    except RecursionError:
        raise error(f"{where}: nests lists or tables more than {MAX_NESTING} levels deep") from None
    except ValueError as exc:  # tomllib passes on int()'s refusal of an integer of > 4300 digits
        raise error(f"{where}: invalid TOML: {str(exc).split(';')[0]}") from None
    _check_depth(doc, where, error)
    return doc


def read_toml_file(path: str | os.PathLike[str], what: str, error: type[AeromanipError] = ConfigError
                   ) -> dict[str, Any]:
    """:func:`read_text` then :func:`parse_toml`."""
    return parse_toml(read_text(path, what, error=error), f"{what} '{show_path(path)}'", error)


def read_json_file(path: str | os.PathLike[str], what: str, error: type[AeromanipError] = ConfigError,
                   limit: int = MAX_INPUT_BYTES) -> Any:
    """A JSON file read as :func:`read_text` and parsed with bounded nesting."""
    text = read_text(path, what, limit=limit, error=error)
    where = f"{what} '{show_path(path)}'"
    try:
        doc = json.loads(text)
    except RecursionError:
        raise error(f"{where}: nests more than {MAX_NESTING} levels deep") from None
    except ValueError as exc:
        raise error(f"{where}: not valid JSON ({exc})") from None
    _check_depth(doc, where, error)
    return doc


def safe_name(name: Any, what: str, error: type[AeromanipError] = ConfigError) -> str:
    """``name`` if it can be a file name on its own (letters, digits, ``.``, ``_``, ``+``, ``-``,
    not starting with a dot, at most 64 characters): no path separator, no ``..``, nothing that
    would write outside the folder it is joined to."""
    if not isinstance(name, str) or not _NAME_RE.match(name) or name in (".", ".."):
        raise error(f"{what} = {name!r}: must be a plain name (letters, digits, '.', '_', '+', '-'; "
                    "not starting with '.' or '-', at most 64 characters), since it names files")
    return name

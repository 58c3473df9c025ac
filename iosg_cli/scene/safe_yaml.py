"""Reading scene YAML files with limits: size, text encoding, nesting depth and alias expansion.

A scene is a few kilobytes of plain mappings and lists. Files far from that (binary
content, 100000 nested brackets, anchors and aliases that multiply into millions of
values) are refused with a ``SceneError`` naming the file and the fix, before PyYAML
recurses too deep or a message tries to print the expanded value.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, SequenceNode
from yaml.resolver import Resolver

from iosg_cli.errors import SceneError

MAX_FILE_BYTES = 10 * 1024 * 1024   # shipped scenes are a few kB
MAX_DEPTH = 64                      # levels of nested lists / mappings (a scene needs about 5)
MAX_VALUES = 50_000                 # YAML values, aliases counted each time they are used (a scene: < 5000)
_DEPTH_FIX = "a scene nests a few levels (objects, then their fields): remove the extra brackets"
_ALIAS_FIX = "use anchors (&name) and aliases (*name) only to repeat small parts, such as a colour"


class _Refused(Exception):
    """A limit of this module was hit (message, where, fix)."""

    def __init__(self, message: str, mark=None, fix: str = ""):
        super().__init__(message)
        self.message, self.mark, self.fix = message, mark, fix


def _where(mark) -> str | None:
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else None


try:   # libyaml's scanner and parser (a 9 MB value: 1 s against 47 s in Python), under PyYAML's composer
    from yaml._yaml import CParser as _Parser
except ImportError:  # PyYAML built without libyaml
    from yaml.parser import Parser as _Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _Parser(Reader, Scanner, _Parser):   # type: ignore[no-redef]
        def __init__(self, stream):
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)


class LimitedLoader(Composer, _Parser, SafeConstructor, Resolver):
    """A safe loader whose (Python) composer limits nesting and counts nodes: no runaway recursion or memory."""

    def __init__(self, stream):
        _Parser.__init__(self, stream)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"lists and mappings are nested more than {MAX_DEPTH} levels deep",
                               self.peek_event().start_mark,
                               _DEPTH_FIX)
            if self._nodes > MAX_VALUES:
                raise _Refused(f"the file holds more than {MAX_VALUES} YAML values", self.peek_event().start_mark,
                               "a scene needs far fewer: remove the generated or repeated content")
            return Composer.compose_node(self, parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node, deep=False):
        try:
            return SafeConstructor.construct_object(self, node, deep)
        except (yaml.YAMLError, _Refused, RecursionError):
            raise
        except Exception as exc:   # PyYAML's constructors fail on e.g. 2001-02-30, '!!int 0x', a 5000-digit integer
            raise _Refused(f"cannot read the value ({str(exc).splitlines()[0][:100] if str(exc) else 'bad value'})",
                           node.start_mark, "write the value as a plain number or quote it as text") from None


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def expanded_size(root: Node, limit: int = MAX_VALUES) -> tuple[int, int]:
    """(values, depth) of the node graph with every alias expanded; ``_Refused`` beyond the limits.

    Iterative and memoised per node, so its cost is that of the composed file however far aliases
    multiply it. A node that contains itself (``&a [*a]``) is refused too.
    """
    sizes: dict[int, tuple[int, int]] = {}
    active: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            kids = [sizes[id(c)] for c in _children(node)]
            values, depth = 1 + sum(k[0] for k in kids), 1 + max((k[1] for k in kids), default=0)
            if values > limit or depth > MAX_DEPTH:   # the smallest part that is too large: its line is cited
                raise _Refused(f"YAML aliases expand this part to more than {limit} values" if values > limit else
                               f"YAML aliases nest lists and mappings more than {MAX_DEPTH} levels deep",
                               node.start_mark, _ALIAS_FIX)
            sizes[key] = (values, depth)
            active.discard(key)
            continue
        if key in sizes:
            continue
        if key in active:
            raise _Refused("an alias refers to the list or mapping that holds it", node.start_mark,
                           "remove the alias (*name) that points back to its own anchor (&name)")
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node) if id(c) not in sizes)
    return sizes[id(root)]


def parse_yaml_text(text: str) -> Any:
    """The one YAML document in ``text``; ``_Refused`` or ``yaml.YAMLError`` when it is unusable."""
    loader = LimitedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        expanded_size(node)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def read_text_file(path: Path, what: str = "scene", limit: int = MAX_FILE_BYTES, error=SceneError) -> str:
    """A file's text as UTF-8, refused with a clear ``error`` (a SceneError) when too large, unreadable or binary."""
    source = str(path)
    try:
        size = path.stat().st_size
        if size > limit:
            raise error(f"the file is {size / 1e6:.1f} MB, over the {limit / 1e6:.0f} MB limit for a {what} file",
                             source=source, fix=f"give the {what} file itself (a {what} file is a few kB of text)")
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read the file ({exc.strerror or exc})", source=source,
                         fix="check the path and its permissions") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"not a text file: byte 0x{data[exc.start]:02x} at offset {exc.start} is not UTF-8",
                         source=source, fix=f"give a {what} file saved as UTF-8 text") from None


def load_yaml_file(path: Path, what: str = "scene", error=SceneError) -> Any:
    """The data of a YAML file (a scene, or ``what``); every problem becomes an ``error`` (SceneError) naming the
    file, the line and the fix."""
    text = read_text_file(path, what, error=error)
    source = str(path)
    try:
        return parse_yaml_text(text)
    except _Refused as exc:
        raise error(exc.message, source=source, field=_where(exc.mark), fix=exc.fix) from None
    except RecursionError:   # a safety net: the depth limit stops nesting long before this
        raise error("lists and mappings are nested too deeply", source=source, fix=_DEPTH_FIX) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if "nesting depth" in problem:   # libyaml's own limit, met while it looks ahead
            raise error(f"lists and mappings are nested more than {MAX_DEPTH} levels deep", source=source,
                             field=_where(mark), fix=_DEPTH_FIX) from None
        raise error(f"not valid YAML: {problem[:200]}", source=source, field=_where(mark),
                         fix="fix the YAML syntax (indentation, colons, brackets)") from None

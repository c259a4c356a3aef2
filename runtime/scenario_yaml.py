"""Scenario loader, part 0: from a file's bytes to plain data, within bounds.

A scenario is read with `read_capped` (a regular file of at most MAX_BYTES; devices and FIFOs refused),
then checked event by event before anything is built: at most MAX_DEPTH nested mappings/lists, and YAML
aliases may not expand the document past MAX_EXPANDED (values counted as if every alias were copied,
text by its length) — the "billion laughs" document is refused in one pass over its ~1 KB of events
instead of being expanded. Only then is it composed (duplicate keys reported) and loaded with a
SafeLoader (no tags, nothing executed) that keeps YAML 1.2 booleans. Where libyaml is installed the
same passes run in its C parser first (the document composed once: duplicate keys walked on the node,
then built from it); any problem there sends the text through the pure-Python passes, so every message
stays theirs — a thousand generated scenes load in seconds instead of a minute.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Callable

import yaml

from bridgeact.runtime.safe_io import InputFileError, read_capped

MAX_BYTES = 256 * 1024
MAX_DEPTH = 40
MAX_EXPANDED = 4 * MAX_BYTES  # value count + text length with every alias copied

ErrorFactory = Callable[[str, str, str], Exception]  # (key, problem, fix) → the loader's error


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans: only true/false are booleans, so
    `predicate: on` stays the string "on" (YAML 1.1 would read it as True)."""


_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))


def _line(ev: Any) -> str:
    return f"line {ev.start_mark.line + 1}" if getattr(ev, "start_mark", None) is not None else ""


_CLoader: Any = None
if hasattr(yaml, "CSafeLoader"):  # libyaml: the same rules, parsed in C
    class _CLoader(yaml.CSafeLoader):  # type: ignore[no-redef]
        yaml_implicit_resolvers = _Loader.yaml_implicit_resolvers


def check_bounds(text: str, fail: ErrorFactory, loader: Any = _Loader) -> None:
    """Depth and alias expansion of `text`'s events (module note); `fail(key, problem, fix)` builds the error."""
    depth, size = 0, 0
    anchors: dict[str, int] = {}
    open_nodes: list[tuple[str | None, int]] = []
    for ev in yaml.parse(text, Loader=loader):
        if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise fail(_line(ev), f"nests lists and mappings more than {MAX_DEPTH} levels deep",
                           "A scenario is a few levels deep (scene → objects → object → position); "
                           "check for runaway brackets")
            open_nodes.append((ev.anchor, size))
            size += 1
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            anchor, start = open_nodes.pop()
            if anchor:
                anchors[anchor] = size - start
        elif isinstance(ev, yaml.ScalarEvent):
            w = 1 + len(ev.value)
            size += w
            if ev.anchor:
                anchors[ev.anchor] = w
        elif isinstance(ev, yaml.AliasEvent):
            size += anchors.get(ev.anchor, 1)
        if size > MAX_EXPANDED:
            raise fail(_line(ev), f"expands to more than {MAX_EXPANDED // 1024} K values and characters "
                                  "through YAML aliases (`*name`)",
                       "Write the values out, or use fewer nested aliases")


def check_duplicate_keys(text: str, fail: ErrorFactory) -> None:
    """YAML silently keeps the last of two equal keys; report it instead (compose only, no objects built)."""
    root = yaml.compose(text, Loader=_Loader)
    if root is not None:
        walk_duplicates(root, fail)


def walk_duplicates(root: yaml.Node, fail: ErrorFactory) -> None:
    """`fail(...)` raised at the first key written twice in one mapping of a composed document."""
    seen_nodes: set[int] = set()

    def walk(node: yaml.Node, path: str) -> None:
        if id(node) in seen_nodes:
            return
        seen_nodes.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[str, int] = {}
            for k, v in node.value:
                name = str(k.value) if isinstance(k, yaml.ScalarNode) else f"<{type(k).__name__}>"
                if name in first:
                    raise fail(f"{path}.{name}" if path else name, f"appears twice in the same mapping (lines "
                               f"{first[name]} and {k.start_mark.line + 1})", "Keep only one of them.")
                first[name] = k.start_mark.line + 1
                walk(v, f"{path}.{name}" if path else name)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                walk(v, f"{path}[{i}]")

    walk(root, "")


_UNREAD = object()


def _fast_load(text: str, fail: ErrorFactory) -> Any:
    """The document through libyaml (module note), or _UNREAD: libyaml missing, or any problem at all."""
    if _CLoader is None:
        return _UNREAD
    try:
        check_bounds(text, fail, _CLoader)
        loader = _CLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            walk_duplicates(node, fail)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except Exception:  # noqa: BLE001 - the pure-Python passes report it in their words
        return _UNREAD


def parse_text(text: str, fail: ErrorFactory) -> Any:
    """Scenario YAML text → plain data (dicts, lists, scalars), or `fail(...)` raised for one problem."""
    if len(text.encode("utf-8", "replace")) > MAX_BYTES:
        raise fail("", f"is larger than {MAX_BYTES // 1024} KiB",
                   "Scenario files are small; split it or remove generated data.")
    data = _fast_load(text, fail)
    if data is not _UNREAD:
        return data
    try:
        check_bounds(text, fail)
        check_duplicate_keys(text, fail)
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        problem = str(getattr(e, "problem", None) or e).strip()
        if "constructor for the tag" in problem:
            tag = re.findall(r"'([^']*)'", problem) or ["?"]
            raise fail(where, f"the YAML tag `{tag[-1].replace('tag:yaml.org,2002:', '!!')[:80]}` is not allowed",
                       "Scenario files are plain data: remove the `!!` tag.") from None
        raise fail(where, f"is not valid YAML: {problem[:300]}", "Check the indentation and quoting on that line.") from None
    except RecursionError:  # a bound above should have caught it; never a traceback
        raise fail("", f"nests too deeply to read", f"Keep it under {MAX_DEPTH} levels.") from None


def read_text(path: str | Path, fail: ErrorFactory, what: str = "scenario YAML") -> str:
    """The UTF-8 text of a regular file of at most MAX_BYTES, or `fail(...)` raised."""
    try:
        data = read_capped(path, MAX_BYTES)
    except InputFileError as e:
        fix = (f"Files are small; check the path." if "larger" in str(e)
               else f"Give the path of a {what} file.")
        raise fail("", str(e), fix) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise fail("", f"is not UTF-8 text (byte {e.start})", "Save it as UTF-8.") from None

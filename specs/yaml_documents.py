"""Reading YAML documents within limits, with errors that name the field and the YAML line.

Every YAML document of the toolkit (guard specs, campaigns) is read here: with the safe loader,
within :data:`MAX_DEPTH` / :data:`MAX_NODES` (aliases counted as expanded), a key given twice in
one mapping refused naming both lines, and each validation problem located at its node.

>>> from pydantic import BaseModel, ConfigDict
>>> class Box(BaseModel):
...     model_config = ConfigDict(extra="forbid")
...     size: int
>>> try:
...     parse_yaml_model("size: 3\\nsize: 4\\n", Box)
... except SpecError as err:
...     print(err.errors[0].message)
duplicate key 'size': first at line 1, again at line 2 (YAML would silently keep the last)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import SpecError

#: Deepest nesting of mappings and sequences accepted (a spec needs 4).
MAX_DEPTH = 64
#: Most YAML nodes (keys, values, items; an alias counts as the nodes it stands for).
MAX_NODES = 20_000
#: Most problems listed one by one in a :class:`SpecError` (the rest are counted).
MAX_REPORTED = 100
M = TypeVar("M", bound=BaseModel)
#: Largest spec file (and YAML text) accepted, in bytes (characters for text).
MAX_SPEC_BYTES = 1 << 20


def too_large(name: str) -> SpecError:
    """The error for a document over :data:`MAX_SPEC_BYTES`."""
    return SpecError(f"larger than the {MAX_SPEC_BYTES:,} byte limit of a spec", source=name)


def decode_spec_bytes(data: bytes, source: str = "<spec>") -> str:
    """``data`` as UTF-8 text; a :class:`SpecError` names the first bad byte and its offset.

    >>> try:
    ...     decode_spec_bytes(b"name: caf\\xe9\\n", "x.yaml")
    ... except SpecError as err:
    ...     print(err)
    x.yaml:1:10: not UTF-8: byte 0xe9 at byte offset 9 (invalid continuation byte)
    """
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        start = exc.start
        line_start = data.rfind(b"\n", 0, start) + 1
        raise SpecError(
            f"not UTF-8: byte 0x{data[start]:02x} at byte offset {start} ({exc.reason})",
            line=data.count(b"\n", 0, start) + 1,
            column=start - line_start + 1,
            source=source,
        ) from None


def parse_yaml_model(
    text: str | bytes,
    model: type[M],
    *,
    source: str = "<yaml>",
    select: Callable[[dict[str, Any]], type[BaseModel]] | None = None,
) -> M:
    """Validate YAML text as any pydantic ``model``, with :class:`SpecError` locations.

    Used for guard specs and for every other YAML document of the toolkit (campaigns); the
    limits of this module apply to all of them. ``select`` may pick another model from the
    document's data (the spec version).

    >>> from pydantic import BaseModel, ConfigDict
    >>> class Box(BaseModel):
    ...     model_config = ConfigDict(extra="forbid")
    ...     size: int
    >>> parse_yaml_model("size: 3", Box).size
    3
    """
    if isinstance(text, bytes | bytearray):
        text = decode_spec_bytes(bytes(text), source)
    if len(text) > MAX_SPEC_BYTES:
        raise too_large(source)
    root, data = _read_yaml(text, source)
    if not isinstance(data, dict):
        line = root.start_mark.line + 1 if root is not None else 1
        raise SpecError(
            f"a {model.__name__} document must be a YAML mapping",
            line=line,
            column=1,
            source=source,
        )
    if select is not None:
        model = select(data)  # type: ignore[assignment]
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        index: dict[int, dict[str, tuple[yaml.Node, yaml.Node]]] = {}
        each = [one for err in exc.errors() for one in _each_problem(err)]
        problems = [_located(one, root, source, index) for one in each[:MAX_REPORTED]]
        if len(each) > MAX_REPORTED:
            more = len(each) - MAX_REPORTED
            problems.append(SpecError(f"... and {more} more problems", source=source))
        raise _all_of(problems, source) from None


def _each_problem(err: Any) -> list[Any]:
    """A pydantic error as one error per problem: a whole-spec check that found several
    (:attr:`~deepguard.specs.model.LocatedValueError.problems`) gives one for each."""
    cause = err.get("ctx", {}).get("error")
    problems = getattr(cause, "problems", None)
    if not problems or len(problems) == 1:
        return [err]
    return [{**err, "msg": str(p), "ctx": {**err["ctx"], "error": p}} for p in problems]


def _all_of(problems: list[SpecError], source: str) -> SpecError:
    """One error for several located ``problems``: the first one's text and place, every one
    in ``errors``."""
    first = problems[0]
    return SpecError(
        first.message,
        loc=first.loc,
        line=first.line,
        column=first.column,
        source=source,
        errors=problems,
    )


#: what PyYAML's constructors raise, besides YAMLError, on values Python cannot build
_CONSTRUCTION_ERRORS = (ValueError, TypeError, OverflowError, AttributeError, KeyError, IndexError)


def _read_yaml(text: str, source: str) -> tuple[yaml.Node | None, Any]:
    """Compose (within the limits), refuse duplicate keys, construct: (root node, data)."""
    loader: _LimitedLoader | None = None
    try:
        loader = _LimitedLoader(text, source)  # the reader refuses control characters here
        root = loader.get_single_node()
        if root is not None:
            _refuse_duplicate_keys(root, source)
        data = loader.construct_document(root) if root is not None else None
    except SpecError:
        raise
    except yaml.reader.ReaderError as exc:
        offset = exc.position
        raise SpecError(
            f"invalid YAML: character #x{exc.character:04x} is not allowed "
            f"(character offset {offset})",
            line=text.count("\n", 0, offset) + 1,
            column=offset - (text.rfind("\n", 0, offset) + 1) + 1,
            source=source,
        ) from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        raise SpecError(
            f"invalid YAML: {exc.problem or exc}",
            line=mark.line + 1 if mark else None,
            column=mark.column + 1 if mark else None,
            source=source,
        ) from exc
    except yaml.YAMLError as exc:
        raise SpecError(f"invalid YAML: {exc}", source=source) from exc
    except _CONSTRUCTION_ERRORS as exc:  # e.g. a date 2020-13-45, `!!timestamp abc`
        raise SpecError(f"invalid YAML value: {exc}", source=source) from exc
    finally:
        if loader is not None:
            loader.dispose()
    return root, data


class _LimitedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that stops at :data:`MAX_DEPTH` / :data:`MAX_NODES` while the
    composer pulls events (before its recursion can overflow the stack)."""

    def __init__(self, stream: str, source: str) -> None:
        super().__init__(stream)
        self._source = source
        self._nodes = 0
        self._open: list[tuple[str | None, int]] = []  # (anchor, node count at its start)
        self._anchor_nodes: dict[str, int] = {}

    def get_event(self) -> yaml.Event:
        event = super().get_event()
        if isinstance(event, yaml.AliasEvent):
            if any(anchor == event.anchor for anchor, _ in self._open):
                raise self._refuse(event, f"alias *{event.anchor} refers to its own anchor")
            self._count(event, self._anchor_nodes.get(event.anchor, 1))
        elif isinstance(event, yaml.ScalarEvent):
            self._count(event, 1)
            if event.anchor is not None:
                self._anchor_nodes[event.anchor] = 1
        elif isinstance(event, yaml.CollectionStartEvent):
            if len(self._open) >= MAX_DEPTH:
                raise self._refuse(event, f"nested deeper than {MAX_DEPTH} levels")
            self._open.append((event.anchor, self._nodes))
            self._count(event, 1)
        elif isinstance(event, yaml.CollectionEndEvent) and self._open:
            anchor, start = self._open.pop()
            if anchor is not None:
                self._anchor_nodes[anchor] = self._nodes - start
        return event

    def _count(self, event: yaml.Event, nodes: int) -> None:
        self._nodes += nodes
        if self._nodes > MAX_NODES:
            raise self._refuse(event, f"more than {MAX_NODES:,} nodes (aliases expanded)")

    def _refuse(self, event: yaml.Event, why: str) -> SpecError:
        mark = event.start_mark
        return SpecError(
            f"document refused: {why}",
            line=mark.line + 1 if mark else None,
            column=mark.column + 1 if mark else None,
            source=self._source,
        )


def _two_merge_keys(
    first: yaml.Node, key: yaml.Node, loc: tuple[str | int, ...], source: str
) -> SpecError:
    """The error for a second ``<<`` merge key in one mapping (YAML keeps the last's values)."""
    before, again = first.start_mark.line + 1, key.start_mark.line + 1
    return SpecError(
        f"two '<<' merge keys in one mapping: first at line {before}, again at line {again} "
        "(YAML would silently let the last win); merge several with `<<: [*a, *b]`",
        loc=(*loc, "<<"),
        line=again,
        column=key.start_mark.column + 1,
        source=source,
    )


def _refuse_duplicate_keys(root: yaml.Node, source: str) -> None:
    """Raise one :class:`SpecError` listing every key given twice in the same mapping."""
    keys = yaml.constructor.SafeConstructor()
    problems: list[SpecError] = []
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[str | int, ...]]] = [(root, ())]
    while stack:
        node, loc = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, (*loc, i)) for i, child in enumerate(node.value))
            continue
        if not isinstance(node, yaml.MappingNode):
            continue
        first: dict[Any, yaml.Node] = {}
        merges: list[yaml.Node] = []
        for key, value in node.value:
            if isinstance(key, yaml.ScalarNode) and key.tag == "tag:yaml.org,2002:merge":
                stack.append((value, loc))
                merges.append(key)
                if len(merges) > 1:
                    problems.append(_two_merge_keys(merges[0], key, loc, source))
                continue
            if not isinstance(key, yaml.ScalarNode):
                continue
            stack.append((value, (*loc, key.value)))
            try:
                identity = keys.construct_object(key)
                hash(identity)
            except (yaml.YAMLError, *_CONSTRUCTION_ERRORS):
                identity = (key.tag, key.value)
            if identity not in first:
                first[identity] = key
                continue
            before = first[identity].start_mark.line + 1
            again = key.start_mark.line + 1
            problems.append(
                SpecError(
                    f"duplicate key {key.value!r}: first at line {before}, again at line "
                    f"{again} (YAML would silently keep the last)",
                    loc=(*loc, key.value),
                    line=again,
                    column=key.start_mark.column + 1,
                    source=source,
                )
            )
    if problems:
        problems.sort(key=lambda p: (p.line or 0, p.column or 0))
        raise _all_of(problems[:MAX_REPORTED], source)


def _located(
    err: Any,
    root: yaml.Node | None,
    source: str,
    index: dict[int, dict[str, tuple[yaml.Node, yaml.Node]]],
) -> SpecError:
    loc = tuple(part for part in err["loc"] if not _is_union_tag(part))
    cause = err.get("ctx", {}).get("error")
    loc += tuple(getattr(cause, "loc", ()))
    message = err["msg"]
    if err["type"] == "extra_forbidden":
        message = f"unknown field {loc[-1]!r}"
    elif err["type"] == "missing":
        message = f"missing required field {loc[-1]!r}"
    elif "input" in err and not isinstance(err["input"], dict | list):
        message = f"{message} (got {_short_repr(err['input'])})"
    message = message.removeprefix("Value error, ")
    node = _node_at(root, loc, index)
    mark = node.start_mark if node is not None else None
    return SpecError(
        message,
        loc=loc,
        line=mark.line + 1 if mark else None,
        column=mark.column + 1 if mark else None,
        source=source,
    )


def _short_repr(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_union_tag(part: str | int) -> bool:
    # pydantic adds the discriminator tag ("lane_keeping") to the loc of tagged unions.
    return isinstance(part, str) and part in (
        "lane_keeping",
        "no_collision",
        "str",
        "All",
        "Any_",
        "constrained-str",
    )


def _node_at(
    root: yaml.Node | None,
    loc: tuple[str | int, ...],
    index: dict[int, dict[str, tuple[yaml.Node, yaml.Node]]],
) -> yaml.Node | None:
    """The deepest YAML node along ``loc``; for a mapping key, the key node itself.

    ``index`` caches one dictionary per mapping node, so locating many errors stays linear.
    """
    node = root
    for depth, part in enumerate(loc):
        if isinstance(node, yaml.MappingNode):
            entries = index.get(id(node))
            if entries is None:
                entries = {}
                for key, value in node.value:
                    entries.setdefault(str(key.value), (key, value))
                index[id(node)] = entries
            match = entries.get(str(part))
            if match is None:
                return node
            key, value = match
            if depth == len(loc) - 1:
                return key
            node = value
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                return node
            node = node.value[part]
        else:
            return node
    return node

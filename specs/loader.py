"""Load guard specs from YAML with errors that name the field and the YAML line.

>>> spec = load_spec('''
... name: tiny
... requirements: {SR1: {kind: lane_keeping, max_cross_track_error: 2.0}}
... bands: {B1: 0.05, B2: 0.059, B3: 0.069}
... levels:
...   L1: {trigger: B1, protects: [SR1], actions: [self_healing, lane_departure_warning]}
...   L2: {trigger: B2, protects: [SR1], actions: [self_healing, lane_departure_warning,
...        speed_reduction]}
...   L3: {trigger: B3, protects: [SR1], actions: [self_healing, lane_departure_warning,
...        speed_reduction, emergency_brake, safe_disengagement]}
... ''')
>>> spec.name
'tiny'
>>> try:
...     load_spec("name: x\\nbands: {B1: 0.05, B2: 0.04, B3: 0.069}\\n")
... except SpecError as err:
...     print([(e.field, e.line) for e in err.errors])
[('requirements', 1), ('bands.B2', 2), ('levels', 1)]

Hostile or broken input ends in a :class:`SpecError`, never in a hang, a crash or a silent
surprise: a spec file must be a regular file of at most :data:`MAX_SPEC_BYTES` bytes of UTF-8
(FIFOs, devices and directories are refused without being read); a document may nest at most
:data:`MAX_DEPTH` collections and hold at most :data:`MAX_NODES` nodes (aliases counted as
expanded); a key given twice in one mapping is an error naming both lines (YAML itself would
keep the last one silently).

>>> try:
...     load_spec("timing: {fault_band: B3}\\ntiming: {fault_band: N}\\n")
... except SpecError as err:
...     print(err.errors[0].message)
duplicate key 'timing': first at line 1, again at line 2 (YAML would silently keep the last)
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .core import GuardSpec
from .errors import SpecError
from .v1 import SpecV1
from .v1_front_end import to_guard_spec

SHIPPED_SPECS = ("deepguard", "deepguard-calibrated", "deepguard-aware")
#: Largest spec file (and YAML text) accepted, in bytes (characters for text).
MAX_SPEC_BYTES = 1 << 20
#: Deepest nesting of mappings and sequences accepted (a spec needs 4).
MAX_DEPTH = 64
#: Most YAML nodes (keys, values, items; an alias counts as the nodes it stands for).
MAX_NODES = 20_000
#: Most problems listed one by one in a :class:`SpecError` (the rest are counted).
MAX_REPORTED = 100
M = TypeVar("M", bound=BaseModel)


def shipped_spec_path(name: str = "deepguard") -> Path:
    """Path of a spec shipped with the package (``deepguard`` or ``deepguard-calibrated``).

    >>> shipped_spec_path("deepguard").name
    'deepguard.yaml'
    """
    if name not in SHIPPED_SPECS:
        raise SpecError(f"no shipped spec {name!r}; shipped: {', '.join(SHIPPED_SPECS)}")
    return Path(str(resources.files("deepguard.specs").joinpath(f"{name}.yaml")))


def looks_like_yaml_text(source: str) -> bool:
    """How :func:`load_spec` tells YAML text from a path in a ``str``.

    Text spans several lines, starts like a YAML document (``{``, ``[``, ``#``, ``---``) or
    contains a ``key: value`` separator; anything else (``specs/mine``, ``guard.yml``) is a path.
    Pass a :class:`~pathlib.Path` to leave no doubt.

    >>> looks_like_yaml_text("name: x"), looks_like_yaml_text("specs/my-guard")
    (True, False)
    """
    text = source.strip()
    return (
        not text
        or "\n" in text
        or text.startswith(("{", "[", "#", "---"))
        or ": " in text
        or text.endswith(":")
    )


def load_spec(source: str | bytes | os.PathLike[str]) -> GuardSpec:
    """Parse and validate a spec from a file path, from YAML text or from UTF-8 bytes.

    A ``str`` is YAML text or a path as :func:`looks_like_yaml_text` says, or the name of a
    shipped spec (``deepguard-aware``) when no file of that name exists. Every spec, v1 or v2,
    comes back as the one model :class:`~deepguard.specs.core.GuardSpec`. Raises
    :class:`SpecError` carrying the field path and the 1-based line/column of the node that is
    wrong; ``err.errors`` lists every problem found.
    """
    if isinstance(source, bytes | bytearray):
        text, name = decode_spec_bytes(bytes(source), "<spec>"), "<spec>"
    elif isinstance(source, os.PathLike):
        path = Path(source)
        text, name = read_spec_file(path), str(path)
    elif isinstance(source, str):
        if looks_like_yaml_text(source):
            text, name = source, "<spec>"
        else:
            path = Path(source.strip())
            if source.strip() in SHIPPED_SPECS and not path.exists():
                path = shipped_spec_path(source.strip())
            text, name = read_spec_file(path), str(path)
    else:
        raise SpecError(
            f"a spec is given as a path, YAML text or bytes, not {type(source).__name__}"
        )
    return parse_spec(text, source=name)


def read_spec_file(path: str | os.PathLike[str]) -> str:
    """The text of a spec file: a regular file of at most :data:`MAX_SPEC_BYTES` UTF-8 bytes.

    A FIFO, a device or a directory is refused before anything is read (never a hang).

    >>> try:
    ...     read_spec_file("/")
    ... except SpecError as err:
    ...     print(err)
    /: not a regular file (a directory): a spec is a YAML file
    """
    name = str(path)
    try:
        _refuse_special(os.stat(path).st_mode, name)
        # O_NONBLOCK: should the path turn into a FIFO after the stat, open does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        with os.fdopen(fd, "rb") as handle:
            info = os.fstat(handle.fileno())
            _refuse_special(info.st_mode, name)
            if info.st_size > MAX_SPEC_BYTES:
                raise _too_large(name)
            data = handle.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read spec file: {exc.strerror or exc}", source=name) from exc
    if len(data) > MAX_SPEC_BYTES:
        raise _too_large(name)
    return decode_spec_bytes(data, name)


def _refuse_special(mode: int, name: str) -> None:
    if stat.S_ISREG(mode):
        return
    kinds = (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    kind = next((text for test, text in kinds if test(mode)), "not a plain file")
    raise SpecError(f"not a regular file ({kind}): a spec is a YAML file", source=name)


def _too_large(name: str) -> SpecError:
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


def parse_spec(text: str | bytes, *, source: str = "<spec>") -> GuardSpec:
    """Validate YAML text as a spec document — v1 (:class:`~deepguard.specs.v1.SpecV1`, then
    translated by the v1 front end) or, with ``spec_version: 2``, the one model itself — and
    return the :class:`~deepguard.specs.core.GuardSpec` (see :func:`load_spec`)."""
    document = parse_yaml_model(text, SpecV1, source=source, select=_spec_model)
    if isinstance(document, GuardSpec):
        return document
    try:
        return to_guard_spec(document)  # type: ignore[arg-type]
    except ValidationError as exc:  # a v1 document the one model cannot hold
        first = exc.errors()[0]
        raise SpecError(
            f"the v1 spec cannot be translated: {first['msg']}",
            loc=tuple(first["loc"]),
            source=source,
        ) from None


def spec_from_data(data: dict[str, Any]) -> GuardSpec:
    """Validate plain data (what YAML would give) as a v1 or v2 spec and return the one model;
    raises pydantic's ``ValidationError`` (use :func:`parse_spec` for located errors).

    >>> spec = spec_from_data({"name": "x", "requirements": {"R": {"kind": "no_collision"}},
    ...     "bands": {"B1": 1.0, "B2": 2.0, "B3": 3.0},
    ...     "levels": {n: {"trigger": b, "protects": ["R"], "actions": ["emergency_brake"]}
    ...                for n, b in (("L1", "B1"), ("L2", "B2"), ("L3", "B3"))}})
    >>> spec.spec_version, spec.signal_names
    (1, ('novelty',))
    """
    model = _spec_model(data)
    document = model.model_validate(data)
    return document if isinstance(document, GuardSpec) else to_guard_spec(document)  # type: ignore[arg-type]


def _spec_model(data: dict[str, Any]) -> type[BaseModel]:
    """The document model a spec asks for: the one model when ``spec_version`` is the
    integer 2 or the document is already in the one model's form (it declares ``signals``: a
    saved translation of a v1 spec), the v1 document model otherwise."""
    version = data.get("spec_version")
    if (type(version) is int and version == 2) or "signals" in data:
        return GuardSpec
    return SpecV1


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
        raise _too_large(source)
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
        problems = [_located(err, root, source, index) for err in exc.errors()[:MAX_REPORTED]]
        if exc.error_count() > MAX_REPORTED:
            more = exc.error_count() - MAX_REPORTED
            problems.append(SpecError(f"... and {more} more problems", source=source))
        first = problems[0]
        raise SpecError(
            first.message,
            loc=first.loc,
            line=first.line,
            column=first.column,
            source=source,
            errors=problems,
        ) from None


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
        for key, value in node.value:
            if not isinstance(key, yaml.ScalarNode) or key.tag == "tag:yaml.org,2002:merge":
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
        first_problem = problems[0]
        raise SpecError(
            first_problem.message,
            loc=first_problem.loc,
            line=first_problem.line,
            column=first_problem.column,
            source=source,
            errors=problems[:MAX_REPORTED],
        )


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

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
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import SpecError
from .model import Spec

SHIPPED_SPECS = ("deepguard", "deepguard-calibrated")
M = TypeVar("M", bound=BaseModel)


def shipped_spec_path(name: str = "deepguard") -> Path:
    """Path of a spec shipped with the package (``deepguard`` or ``deepguard-calibrated``).

    >>> shipped_spec_path("deepguard").name
    'deepguard.yaml'
    """
    if name not in SHIPPED_SPECS:
        raise SpecError(f"no shipped spec {name!r}; shipped: {', '.join(SHIPPED_SPECS)}")
    return Path(str(resources.files("deepguard.specs").joinpath(f"{name}.yaml")))


def _looks_like_path(source: str | os.PathLike[str]) -> bool:
    if isinstance(source, os.PathLike):
        return True
    return "\n" not in source and source.strip().endswith((".yaml", ".yml", ".json"))


def load_spec(source: str | os.PathLike[str]) -> Spec:
    """Parse and validate a spec from a file path or from YAML text.

    Raises :class:`SpecError` carrying the field path and the 1-based line/column of the node
    that is wrong; ``err.errors`` lists every problem found.
    """
    if _looks_like_path(source):
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise SpecError(
                f"cannot read spec file: {exc.strerror or exc}", source=str(path)
            ) from exc
        name = str(path)
    else:
        text, name = str(source), "<spec>"
    return parse_spec(text, source=name)


def parse_spec(text: str, *, source: str = "<spec>") -> Spec:
    """Validate YAML text as a :class:`Spec` (see :func:`load_spec`)."""
    return parse_yaml_model(text, Spec, source=source)


def parse_yaml_model(text: str, model: type[M], *, source: str = "<yaml>") -> M:
    """Validate YAML text as any pydantic ``model``, with :class:`SpecError` locations.

    Used for guard specs and for every other YAML document of the toolkit (campaigns).

    >>> from pydantic import BaseModel, ConfigDict
    >>> class Box(BaseModel):
    ...     model_config = ConfigDict(extra="forbid")
    ...     size: int
    >>> parse_yaml_model("size: 3", Box).size
    3
    """
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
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
    if not isinstance(data, dict):
        line = root.start_mark.line + 1 if root is not None else 1
        raise SpecError(
            f"a {model.__name__} document must be a YAML mapping",
            line=line,
            column=1,
            source=source,
        )
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = [_located(err, root, source) for err in exc.errors()]
        first = problems[0]
        raise SpecError(
            first.message,
            loc=first.loc,
            line=first.line,
            column=first.column,
            source=source,
            errors=problems,
        ) from None


def _located(err: Any, root: yaml.Node | None, source: str) -> SpecError:
    loc = tuple(part for part in err["loc"] if not _is_union_tag(part))
    cause = err.get("ctx", {}).get("error")
    loc += tuple(getattr(cause, "loc", ()))
    message = err["msg"]
    if err["type"] == "extra_forbidden":
        message = f"unknown field {loc[-1]!r}"
    elif err["type"] == "missing":
        message = f"missing required field {loc[-1]!r}"
    elif "input" in err and not isinstance(err["input"], dict | list):
        message = f"{message} (got {err['input']!r})"
    message = message.removeprefix("Value error, ")
    node = _node_at(root, loc)
    mark = node.start_mark if node is not None else None
    return SpecError(
        message,
        loc=loc,
        line=mark.line + 1 if mark else None,
        column=mark.column + 1 if mark else None,
        source=source,
    )


def _is_union_tag(part: str | int) -> bool:
    # pydantic adds the discriminator tag ("lane_keeping") to the loc of tagged unions.
    return isinstance(part, str) and part in ("lane_keeping", "no_collision")


def _node_at(root: yaml.Node | None, loc: tuple[str | int, ...]) -> yaml.Node | None:
    """The deepest YAML node along ``loc``; for a mapping key, the key node itself."""
    node = root
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            match = next(((k, v) for k, v in node.value if str(k.value) == str(part)), None)
            if match is None:
                return node
            key, value = match
            if part == loc[-1]:
                return key
            node = value
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                return node
            node = node.value[part]
        else:
            return node
    return node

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
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from .core import GuardSpec
from .errors import SpecError
from .v1 import SpecV1
from .v1_front_end import to_guard_spec
from .yaml_documents import (
    MAX_SPEC_BYTES,
    decode_spec_bytes,
    parse_yaml_model,
    too_large,
)

SHIPPED_SPECS = ("deepguard", "deepguard-calibrated", "deepguard-aware", "deepguard-resume")


def shipped_spec_path(name: str = "deepguard") -> Path:
    """Path of a spec shipped with the package (one of :data:`SHIPPED_SPECS`).

    >>> shipped_spec_path("deepguard").name
    'deepguard.yaml'
    """
    if name not in SHIPPED_SPECS:
        raise SpecError(f"no shipped spec {name!r}; shipped: {', '.join(SHIPPED_SPECS)}")
    return Path(str(resources.files("deepguard.specs").joinpath(f"{name}.yaml")))


def spec_source(ref: str | os.PathLike[str]) -> Path:
    """The spec file a command-line reference names: a shipped spec's name (``deepguard``,
    ``deepguard-calibrated``, ``deepguard-aware``) is that spec, whatever the working directory
    holds (as ``serve --spec``, ``--guard`` and campaign ``guards:`` read it); anything else is
    a path.

    >>> spec_source("deepguard-aware").name, spec_source("specs/mine.yaml").as_posix()
    ('deepguard-aware.yaml', 'specs/mine.yaml')
    """
    text = os.fspath(ref)
    return shipped_spec_path(text) if text in SHIPPED_SPECS else Path(text)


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
    shipped spec (``deepguard-aware``) when no regular file of that name exists (the command
    line reads shipped names first: :func:`spec_source`). Every spec, v1 or v2,
    comes back as the one model :class:`~deepguard.specs.core.GuardSpec`. Raises
    :class:`SpecError` carrying the field path and the 1-based line/column of the node that is
    wrong; ``err.errors`` lists every problem found.
    """
    if isinstance(source, bytes | bytearray):
        text, name = decode_spec_bytes(bytes(source), "<spec>"), "<spec>"
    elif isinstance(source, os.PathLike):
        path = Path(source)
        text, name = _read_spec(path), str(path)
    elif isinstance(source, str):
        if looks_like_yaml_text(source):
            text, name = source, "<spec>"
        else:
            path = Path(source.strip())
            if source.strip() in SHIPPED_SPECS and not path.is_file():
                path = shipped_spec_path(source.strip())
            text, name = _read_spec(path), str(path)
    else:
        raise SpecError(
            f"a spec is given as a path, YAML text or bytes, not {type(source).__name__}"
        )
    return parse_spec(text, source=name)


def _read_spec(path: Path) -> str:
    """:func:`read_spec_file`; a missing file's error names the shipped specs."""
    try:
        return read_spec_file(path)
    except SpecError as exc:
        if isinstance(exc.__cause__, FileNotFoundError):
            message = f"{exc.message} (shipped specs: {', '.join(SHIPPED_SPECS)})"
            raise SpecError(message, source=exc.source) from None
        raise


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
                raise too_large(name)
            data = handle.read(MAX_SPEC_BYTES + 1)
    except OSError as exc:
        raise SpecError(f"cannot read spec file: {exc.strerror or exc}", source=name) from exc
    if len(data) > MAX_SPEC_BYTES:
        raise too_large(name)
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

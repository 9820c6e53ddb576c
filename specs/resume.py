"""Resuming the ADS after a stop or a fallback: the ``resume:`` section of a guard spec.

Without it the ADS gets control back only by a human ``reengage`` at a step that demands no
level, which a persisting anomaly (weather that makes every frame unfamiliar) never gives.
With it the guard gives control back on *evidence*: the human, or a fallback controller, that
drives in ``MANUAL`` may re-engage once the signals the guard relies on (``calm``: by default
every decisive signal) have been in band ``N``, with no fault and no step that demands the top
level, for ``after`` consecutive steps, the re-engage step included. The ADS then drives in
the *resumed* states: the highest level below the top, and on top of it ``speed_cap`` (a
``speed_limit``: throttle 0 and brake above its target, a throttle cap at or below it), held
until the level's ``recover_after`` consecutive all-nominal steps (every signal ``N``, so every
advisory signal too; ``timing.recover_after`` when the level is latched). A step that demands
the top level stops the car again at once. After a stop (``DISENGAGED``) a re-engage is not
enough: the human or fallback takes over first, and gives back through this rule.

>>> rule = Resume(after=50, calm=("cte",), speed_cap=SpeedLimit(target=10.0))
>>> rule.after, rule.speed_cap.brake, manual_state(3), manual_count("MANUAL.c3")
(50, 0.2, 'MANUAL.c3', 3)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from pydantic import Field

from .model import SpeedLimit, _Frozen

if TYPE_CHECKING:
    from .core import GuardSpec

#: Largest ``resume.after`` (the bound of every timing in steps: 40 s at 50 fps).
MAX_RESUME_AFTER = 2000
#: The state the human or fallback drives in (count 0 of the resume evidence).
MANUAL_STATE = "MANUAL"


class Resume(_Frozen):
    """When the ADS may get control back after a stop or a fallback (module docstring).

    ``after``: consecutive steps of evidence in ``MANUAL`` (the re-engage step included);
    ``calm``: the signals that must be in band ``N`` on each of them (default: every decisive
    signal; the prover requires every decisive signal whatever is listed); ``speed_cap``: the
    speed limit the resumed ADS drives under.
    """

    after: Annotated[int, Field(ge=1, le=MAX_RESUME_AFTER, strict=True)]
    calm: tuple[str, ...] | None = Field(
        default=None,
        min_length=1,
        description="signals that must be in band N on every step of the evidence "
        "(default: every decisive signal)",
    )
    speed_cap: SpeedLimit = Field(
        description="the speed limit the resumed ADS drives under until every signal has been "
        "nominal for the resumed level's recover_after steps"
    )
    description: str = ""


def manual_state(count: int) -> str:
    """The manual state after ``count`` consecutive steps of evidence (``MANUAL`` for 0).

    >>> manual_state(0), manual_state(2)
    ('MANUAL', 'MANUAL.c2')
    """
    return MANUAL_STATE if count == 0 else f"{MANUAL_STATE}.c{count}"


def manual_count(name: str) -> int:
    """The count of evidence steps a manual state holds (inverse of :func:`manual_state`).

    >>> manual_count("MANUAL"), manual_count("MANUAL.c7")
    (0, 7)
    """
    return 0 if name == MANUAL_STATE else int(name.rsplit(".c", 1)[1])


def resumed_state(level: str, count: int) -> str:
    """The resumed state of level ``level`` after ``count`` consecutive all-nominal steps.

    >>> resumed_state("slow", 3)
    'slow.resumed.r3'
    """
    return f"{level}.resumed.r{count}"


def resume_recover(spec: GuardSpec) -> int:
    """All-nominal steps after which the resumed ADS leaves the cap (back to ``NOMINAL``): the
    ``recover_after`` of the level it resumes in (the highest below the top), or
    ``timing.recover_after`` when that level is latched (a latched resumed state would keep the
    cap for ever, and NOMINAL could never be reached again).

    >>> from pathlib import Path
    >>> from deepguard.specs import load_spec
    >>> resume_recover(load_spec(Path("examples/specs/v2-resume.yaml")))
    25
    """
    return spec.recover_bound(len(spec.levels) - 1) or spec.timing.recover_after


def cap_restriction(cuts: tuple[float, ...], cap: SpeedLimit, speed: int) -> tuple[float, float]:
    """``(max_throttle, min_brake)`` of ``cap`` in speed zone ``speed`` (``cuts``: the spec's
    speed cuts, the cap's target among them): above the target throttle 0 and the cap's
    brake, at or below it the hold throttle.

    >>> cap = SpeedLimit(target=10.0)
    >>> cap_restriction((0.5, 10.0), cap, 2), cap_restriction((0.5, 10.0), cap, 1)
    ((0.0, 0.2), (0.3, 0.0))
    """
    if speed > cuts.index(cap.target):
        return 0.0, cap.brake
    return cap.hold_throttle, 0.0


def resume_signals(spec: GuardSpec) -> tuple[str, ...]:
    """The signals that must be in band ``N`` on every step of the resume evidence: the rule's
    ``calm``, by default every decisive signal (``()`` without a rule).

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> resume_signals(load_spec(shipped_spec_path("deepguard-aware")))
    ()
    """
    rule = spec.resume
    if rule is None:
        return ()
    if rule.calm is not None:
        return rule.calm
    return tuple(name for name in spec.signals if spec.decided(name))

"""What a campaign is: the matrix of ADS × detectors × anomalies × tracks and its budgets, the
two built-in campaigns of ``deepguard demo``, and campaign files (YAML).

>>> cfg = quick_demo_config()
>>> cfg.ads, cfg.detectors, [(s.label if s else "nominal", t) for s, t in cfg.runs]
(('dave2',), ('vae',), [('nominal', 1000), ('fog@1', 1000)])
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from .metrics import WindowProtocol
from .names import ModelName, MonitorBackend


def _known_detector(name: str) -> str:
    from deepguard.monitors import DETECTORS

    if name not in DETECTORS:
        raise ValueError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}")
    return name


#: A detector's name, checked against :data:`deepguard.monitors.DETECTORS`.
KnownDetector = Annotated[str, AfterValidator(_known_detector)]

#: A campaign name: a plain file-name token (it names the output folder ``runs/<name>``).
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")


def _plain_name(name: str) -> str:
    """A campaign name that is one safe path component, never a path.

    >>> _plain_name("demo-quick")
    'demo-quick'
    >>> try:
    ...     _plain_name("../x")
    ... except ValueError as exc:
    ...     print(str(exc).split(":")[0])
    not a plain file name
    """
    if not NAME_PATTERN.fullmatch(name):
        raise ValueError(
            "not a plain file name: a campaign name names its output folder "
            "runs/<name>, so it is 1 to 64 letters, digits, '.', '_' or '-', starting with a "
            "letter or digit (no '/', no '..')"
        )
    return name


def _not_empty(values: tuple[object, ...]) -> tuple[object, ...]:
    """Refuse an empty list: the campaign would drive nothing and report nothing.

    >>> _not_empty((1000,))
    (1000,)
    """
    if not values:
        raise ValueError("must list at least one: an empty list leaves nothing to drive")
    return values


class AnomalySetting(BaseModel):
    """One anomaly condition: effect(s) and the intensity the ramp ends at.

    >>> AnomalySetting(kind="rain+fog", intensity=0.5).label
    'rain+fog@0.5'
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: str
    intensity: float = Field(1.0, gt=0, le=1)

    @field_validator("kind")
    @classmethod
    def _known_effects(cls, kind: str) -> str:
        from pydantic import ValidationError

        from .anomalies import AnomalyConfig

        try:  # the effects the simulator can render, by the anomalies' own rule
            AnomalyConfig(kind=kind)
        except ValidationError as exc:
            raise ValueError(str(exc.errors()[0]["msg"]).removeprefix("Value error, ")) from None
        return kind

    @property
    def label(self) -> str:
        """``fog@1``: the effect(s) and the final intensity."""
        return f"{self.kind}@{self.intensity:g}"


def _operating_points(points: tuple[float, ...]) -> tuple[float, ...]:
    """Frontier points: distinct FAR multipliers, none of them 1 (the guard itself).

    >>> _operating_points((0.5, 2.0))
    (0.5, 2.0)
    """
    if len(set(points)) != len(points):
        raise ValueError(f"operating points must be distinct, got {list(points)}")
    if 1.0 in points:
        raise ValueError("point 1 is the guard itself (always on the frontier): do not list it")
    return tuple(sorted(points))


class FrontierConfig(BaseModel):
    """The trade-off of each guard as a frontier (:mod:`.frontier`): every guard of ``guards``
    (default: all) driven again in the closed loop with every false-alarm-rate cut of its
    spec multiplied by each of ``points`` (an a-priori choice: no anomaly picks them), on the
    runs of ``tracks`` (default: every test track). Point 1 is the guard as written.

    >>> FrontierConfig().points
    (0.25, 0.5, 2.0, 4.0)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    points: Annotated[
        tuple[Annotated[float, Field(gt=0, le=20)], ...],
        AfterValidator(_not_empty),
        AfterValidator(_operating_points),
    ] = (0.25, 0.5, 2.0, 4.0)
    guards: tuple[str, ...] | None = Field(
        None, description="the guards (spec names) given a frontier; None: every guard"
    )
    tracks: tuple[int, ...] | None = Field(
        None, description="the test tracks whose runs the other points drive; None: all"
    )


class CampaignConfig(BaseModel):
    """A campaign: the matrix of ADS × detectors × anomalies × tracks, and its budgets.

    >>> CampaignConfig().ads
    ('dave2',)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: Annotated[str, AfterValidator(_plain_name)] = "demo"
    ads: Annotated[tuple[ModelName, ...], AfterValidator(_not_empty)] = ("dave2",)
    detectors: tuple[KnownDetector, ...] = ("vae", "denoising", "dae")
    deeproad: bool = True
    anomalies: tuple[AnomalySetting, ...] = (
        AnomalySetting(kind="fog"),
        AnomalySetting(kind="rain"),
        AnomalySetting(kind="snow"),
        AnomalySetting(kind="night"),
    )
    train_tracks: tuple[int, ...] = tuple(range(1, 11))
    test_tracks: Annotated[tuple[int, ...], AfterValidator(_not_empty)] = (1000, 1001, 1002)
    steps: int = Field(600, ge=50, description="control steps per run")
    ramp_start: int = Field(100, ge=0)
    ramp_steps: int = Field(300, ge=1)
    collect_steps: int = Field(1200, ge=50)
    ads_epochs: int = Field(5, ge=1)
    detector_epochs: int = Field(10, ge=1)
    threshold_far: float = Field(0.05, gt=0, lt=1)
    spec: Literal["deepguard-calibrated", "deepguard"] = "deepguard-calibrated"
    ar_horizon: int = Field(10, ge=1, description="AR forecast horizon (steps)")
    ar_mode: Literal["forecast", "max"] = "max"
    selforacle_window: int = Field(15, ge=1, description="SelfOracle window-max length")
    monitor_backend: MonitorBackend = Field(
        "torch",
        description="who scores the camera monitors' frames (deepguard.monitors.backends): the "
        "float32 torch reference, or ONNX Runtime in float32 or with int8 weights; the "
        "calibration is the same for every backend",
    )
    protocol: WindowProtocol = WindowProtocol()
    guarded: bool = True
    guarded_detectors: tuple[str, ...] | None = Field(
        None, description="detectors whose DeepGuard monitor drives guarded runs (None = all)"
    )
    guards: tuple[str, ...] = Field(
        (),
        description="the guards evaluated side by side: shipped spec names or spec YAML paths "
        "(v1 or v2; a relative path is read from the working directory, else from the campaign "
        "file's folder); empty: the paper guard `spec` alone",
    )
    allow_unproved: bool = Field(
        False,
        description="run guards whose spec `deepguard check` rejects (each is printed, noted "
        "in its audit logs and listed in results.json under meta.unproved_guards)",
    )
    calibration_tracks: tuple[int, ...] = Field(
        (500, 501, 502),
        description="tracks of the ADS's own nominal drives that calibrate the vehicle-state and "
        "uncertainty signals (unseen by the ADS, disjoint from the test tracks)",
    )
    survival_signals: tuple[str, ...] = Field(
        ("cte", "drift_rate", "tlc", "heading", "oscillation", "uncertainty"),
        description="testbed signals scored alone in the survival-aware table",
    )
    frontier: FrontierConfig | None = Field(
        None,
        description="drive each guard at several operating points (FAR cuts scaled) and "
        "report prevented %, needless stops % and autonomous distance as a frontier",
    )

    @model_validator(mode="after")
    def _disjoint(self) -> CampaignConfig:
        shared = sorted(set(self.train_tracks) & set(self.test_tracks))
        if shared:
            raise ValueError(f"test tracks must be unseen: {shared} are also training tracks")
        unknown = sorted(set(self.guarded_detectors or ()) - set(self.detectors))
        if unknown:
            raise ValueError(f"guarded_detectors {unknown} are not among the detectors")
        shared = sorted(set(self.calibration_tracks) & set(self.test_tracks))
        if shared:
            raise ValueError(f"calibration tracks must not be test tracks: {shared}")
        from .guards import TESTBED_SIGNALS

        alone = [name for name in TESTBED_SIGNALS if name != "novelty"]  # novelty is DeepGuard
        unknown = sorted(set(self.survival_signals) - set(alone))
        if unknown:
            raise ValueError(
                f"survival_signals {unknown}: not a testbed signal scored alone "
                f"(known: {', '.join(alone)})"
            )
        if self.frontier is not None and self.frontier.tracks is not None:
            outside = sorted(set(self.frontier.tracks) - set(self.test_tracks))
            if outside:
                raise ValueError(f"frontier tracks {outside} are not test tracks")
        return self

    @property
    def guard_refs(self) -> tuple[str, ...]:
        """The guards' specs (names or paths): ``guards``, or the paper guard ``spec``.

        >>> CampaignConfig().guard_refs
        ('deepguard-calibrated',)
        """
        return self.guards or (self.spec,)

    @property
    def full_intensity_step(self) -> int:
        """The step at which the anomaly ramp reaches its final intensity."""
        return self.ramp_start + self.ramp_steps

    @property
    def runs(self) -> list[tuple[AnomalySetting | None, int]]:
        """(anomaly or None for nominal, track) of every run of one ADS."""
        settings: list[AnomalySetting | None] = [None, *self.anomalies]
        return [(s, track) for s in settings for track in self.test_tracks]

    @property
    def guarded_by(self) -> tuple[str, ...]:
        """The detectors whose monitor drives guarded runs (none unless ``guarded``)."""
        if not self.guarded:
            return ()
        return self.guarded_detectors if self.guarded_detectors is not None else self.detectors


#: The demo's anomalies: each effect at half and at full intensity.
DEMO_ANOMALIES = tuple(
    AnomalySetting(kind=kind, intensity=level)
    for kind in ("fog", "rain", "snow", "night")
    for level in (0.5, 1.0)
)


def demo_config() -> CampaignConfig:
    """``deepguard demo``: DAVE-2; VAE, denoising and deep AE scored side by side with
    SelfOracle and DeepRoad; the paper's guard and the combined guard (``deepguard-aware``)
    driven side by side with the paper's best detector, the VAE; fog, rain, snow and night at
    half and full intensity with 500 steps (10 s) at the final intensity, so that a real share
    of anomalous runs survive unguarded. The vehicle-state signals are scored alone beside them
    (the ADS's MC-dropout uncertainty, 8 forward passes a frame, only in the full campaign,
    ``examples/campaigns/aware.yaml``). Each guard's frontier has three points: its FAR cuts
    × 0.25, as written and × 4, the other two driven on the first test track's runs.

    >>> cfg = demo_config()
    >>> cfg.guarded_by, cfg.guard_refs, len(cfg.runs), cfg.steps - cfg.full_intensity_step
    (('vae',), ('deepguard-calibrated', 'deepguard-aware'), 27, 500)
    """
    return CampaignConfig(
        guarded_detectors=("vae",),
        guards=("deepguard-calibrated", "deepguard-aware"),
        anomalies=DEMO_ANOMALIES,
        steps=900,
        survival_signals=("cte", "drift_rate", "tlc", "heading", "oscillation"),
        frontier=FrontierConfig(points=(0.25, 4.0), tracks=(1000,)),
    )


def quick_demo_config() -> CampaignConfig:
    """The reduced demo that CI runs (``deepguard demo --quick``).

    >>> quick_demo_config().name
    'demo-quick'
    """
    return CampaignConfig(
        name="demo-quick",
        detectors=("vae",),
        guards=("deepguard-calibrated", "deepguard-aware"),
        anomalies=(AnomalySetting(kind="fog"),),
        train_tracks=(1, 2, 3),
        test_tracks=(1000,),
        steps=260,
        ramp_start=30,
        ramp_steps=120,
        collect_steps=300,
        ads_epochs=1,
        detector_epochs=2,
        frontier=FrontierConfig(points=(0.25, 4.0)),
    )


class CampaignFile(CampaignConfig):
    """A campaign as a file gives it: besides :class:`CampaignConfig`'s rules, its anomaly
    list may not be empty (a file's campaign would drive nominal runs only and report no
    prediction, no prevention: an empty report).

    >>> try:
    ...     CampaignFile(anomalies=())
    ... except ValueError as exc:
    ...     print("nothing to drive" in str(exc))
    True
    """

    anomalies: Annotated[tuple[AnomalySetting, ...], AfterValidator(_not_empty)] = (
        CampaignConfig.model_fields["anomalies"].default
    )


def load_campaign(path: str | os.PathLike[str]) -> CampaignConfig:
    """Read and validate a campaign YAML; a :class:`~deepguard.specs.SpecError` names the wrong
    field and its line, like a spec's. The file is read as a spec file is
    (:func:`~deepguard.specs.loader.read_spec_file`: a regular file, bounded in size; a FIFO or
    a device is refused unread); its name, ADS, test tracks and anomalies must not be empty.

    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "mini.yaml"
    >>> _ = path.write_text("name: mini\\ndetectors: [vae]\\nanomalies: [{kind: fog}]\\n")
    >>> load_campaign(path).detectors
    ('vae',)
    >>> _ = path.write_text("name: mini\\ntest_tracks: []\\n")
    >>> try:
    ...     load_campaign(path)
    ... except ValueError as exc:
    ...     print(exc.field, exc.line)
    test_tracks 2
    """
    from deepguard.specs import SpecError, parse_yaml_model
    from deepguard.specs.loader import read_spec_file

    try:
        text = read_spec_file(path)
    except SpecError as exc:
        message = exc.message.removeprefix("cannot read spec file: ")
        message = message.replace("a spec is a YAML file", "a campaign is a YAML file")
        raise SpecError(f"cannot read campaign: {message}", source=str(path)) from None
    data = parse_yaml_model(text, CampaignFile, source=str(path)).model_dump()
    cfg = CampaignConfig.model_validate(data)
    return cfg.model_copy(update={"guards": tuple(_beside(g, Path(path)) for g in cfg.guards)})


def _beside(ref: str, campaign: Path) -> str:
    """A guard's spec path as given, or read from the campaign file's folder when it is there."""
    from deepguard.specs import SHIPPED_SPECS

    if ref in SHIPPED_SPECS or Path(ref).is_absolute():
        return ref
    candidate = campaign.parent / ref
    return str(candidate) if candidate.is_file() and not Path(ref).is_file() else ref

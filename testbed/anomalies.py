"""Unexpected driving conditions injected on the camera stream (an observation transform).

Each effect has an intensity in [0, 1] that ramps over time; for the particle effects it maps
to SelfOracle's emission rates (rain 100–10,000 particles/s, fog 100–2,000/s, snow 100–800/s),
and the rate sets the number of particles in the frame and how much they veil the scene.
Effects: ``rain``, ``fog``, ``snow``, ``night`` (darkness with headlights and sensor noise),
``daynight`` (a day/night cycle whose depth ramps), and combinations joined by ``+``
(``rain+night``). Everything is numpy-vectorised and seeded.

>>> inj = AnomalyInjector(AnomalyConfig(kind="fog", ramp=Ramp(start=0, duration=1, lo=1, hi=1)))
>>> frame = np.full((96, 96, 3), 100, np.uint8)
>>> out = inj(frame, step=10)
>>> out.shape, out.dtype, int(out.mean()) > 150
((96, 96, 3), dtype('uint8'), True)
>>> round(inj.rate("fog", 10))
2000
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

#: Emission-rate ranges (particles/s) of SelfOracle's particle systems.
RATES: dict[str, tuple[float, float]] = {
    "rain": (100.0, 10_000.0),
    "fog": (100.0, 2_000.0),
    "snow": (100.0, 800.0),
}
EFFECTS: tuple[str, ...] = ("rain", "fog", "snow", "night", "daynight")
FPS = 50.0


class Ramp(BaseModel):
    """Intensity over time: ``lo`` until ``start``, linear to ``hi`` over ``duration`` steps.

    >>> r = Ramp(start=100, duration=200, lo=0.0, hi=1.0)
    >>> r.at(0), r.at(200), r.at(1000)
    (0.0, 0.5, 1.0)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    start: int = Field(100, ge=0)
    duration: int = Field(300, ge=1)
    lo: float = Field(0.0, ge=0, le=1)
    hi: float = Field(1.0, ge=0, le=1)

    def at(self, step: int) -> float:
        """Intensity at control step ``step``."""
        u = min(1.0, max(0.0, (step - self.start) / self.duration))
        return self.lo + (self.hi - self.lo) * u


class AnomalyConfig(BaseModel):
    """Which effect(s), the intensity ramp, the seed and the day/night period."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: str = "none"
    ramp: Ramp = Ramp()
    seed: int = 0
    day_period: int = Field(800, ge=2, description="steps of one day/night cycle")

    @field_validator("kind")
    @classmethod
    def _known(cls, kind: str) -> str:
        if kind == "none":
            return kind
        unknown = [k for k in kind.split("+") if k not in EFFECTS]
        if unknown:
            raise ValueError(f"unknown effect(s) {unknown}; known: {', '.join(EFFECTS)}")
        return kind

    @property
    def effects(self) -> tuple[str, ...]:
        """The effects, in application order (lighting first, then weather)."""
        if self.kind == "none":
            return ()
        parts = self.kind.split("+")
        return tuple(sorted(parts, key=lambda k: (k not in ("night", "daynight"), k)))


@dataclass(frozen=True)
class _ParticleStyle:
    """How the particles of one effect look and move: streaks of ``length`` pixels (``width``
    1 or 2), moved by ``velocity`` (x, y pixels per frame, scaled by each particle's speed)
    and blended over the scene in grey level ``color`` with opacity ``alpha``."""

    length: int
    velocity: tuple[float, float]
    color: float
    alpha: float
    width: int = 1


#: Rain streaks and snow flakes in the air.
_RAIN_STREAKS = _ParticleStyle(length=8, velocity=(1.5, 5.0), color=215.0, alpha=0.75)
_SNOW_FLAKES = _ParticleStyle(length=1, velocity=(0.3, 0.6), color=255.0, alpha=0.9, width=2)


_YY, _XX = np.mgrid[0:96, 0:96].astype(np.float32)
# Headlight cone: the car sits at column 48, row ~72, facing up.
_HEAD = np.clip(
    1.0 - np.hypot((_XX - 48) / (4 + 0.45 * np.clip(72 - _YY, 0, None)), (72 - _YY) / 30.0),
    0.0,
    1.0,
)
_HEAD[_YY > 76] = 0.0
_HEAD = _HEAD[..., None]


class AnomalyInjector:
    """Callable transform ``(frame, step) -> frame`` for an :class:`AnomalyConfig`.

    >>> inj = AnomalyInjector(AnomalyConfig(kind="rain+night", seed=1))
    >>> inj(np.zeros((96, 96, 3), np.uint8), step=0).shape
    (96, 96, 3)
    """

    def __init__(self, config: AnomalyConfig | None = None) -> None:
        self.config = config or AnomalyConfig()
        self.reset()

    def reset(self) -> None:
        """Restart the random stream (same seed, same particles)."""
        self.rng = np.random.default_rng(self.config.seed)
        # smooth low-frequency fog density texture in [0, 1] (a few random sinusoids)
        tex = np.zeros((96, 96), np.float32)
        for _ in range(4):
            fx, fy = self.rng.uniform(0.02, 0.08, 2)
            px, py = self.rng.uniform(0, 2 * np.pi, 2)
            tex += np.sin(_XX * fx * 2 * np.pi / 4 + px) * np.cos(_YY * fy * 2 * np.pi / 4 + py)
        self._fog_tex = ((tex - tex.min()) / (np.ptp(tex) + 1e-6))[..., None]
        # persistent particles (image coordinates), moved every frame and respawned at the top
        self._parts: dict[str, np.ndarray] = {}

    def intensity(self, step: int) -> float:
        """Ramp intensity at ``step`` (0 for ``kind="none"``)."""
        return 0.0 if self.config.kind == "none" else self.config.ramp.at(step)

    def rate(self, effect: str, step: int) -> float:
        """Emission rate (particles/s) of a particle effect at ``step``; 0 when it is off."""
        if effect not in RATES or effect not in self.config.effects:
            return 0.0
        lo, hi = RATES[effect]
        i = self.intensity(step)
        return 0.0 if i <= 0 else lo + (hi - lo) * i

    def darkness(self, step: int) -> float:
        """Night depth in [0, 1] at ``step`` (night or day/night cycle)."""
        eff = self.config.effects
        i = self.intensity(step)
        if "night" in eff:
            return i
        if "daynight" in eff:
            phase = 0.5 * (1 - math.cos(2 * math.pi * step / self.config.day_period))
            return i * min(1.0, 1.6 * phase)  # dusk, a stretch of full night, dawn
        return 0.0

    def __call__(self, frame: np.ndarray, step: int) -> np.ndarray:
        if self.config.kind == "none" or self.intensity(step) <= 0:
            return frame
        img = frame.astype(np.float32)
        for effect in self.config.effects:
            if effect in ("night", "daynight"):
                img = self._night(img, self.darkness(step))
            else:
                img = getattr(self, "_" + effect)(img, self.rate(effect, step))
        return np.clip(img, 0, 255).astype(np.uint8)

    # -- effects (float32 HxWx3 in, float32 out) -------------------------------------------

    def _night(self, img: np.ndarray, d: float) -> np.ndarray:
        if d <= 0:
            return img
        light = (1 - 0.985 * d) + 0.3 * d * _HEAD
        img = img * light * np.array([0.85, 0.9, 1.1], np.float32) ** d
        noise = self.rng.normal(0, 22 * d, img.shape[:2]).astype(np.float32)[..., None]
        return img + noise

    def _fog(self, img: np.ndarray, rate: float) -> np.ndarray:
        if rate <= 0:
            return img
        dens = 1 - math.exp(-rate / 700.0)  # 100/s → 0.13, 2000/s → 0.94
        # drift the texture so that the fog moves
        tex = np.roll(self._fog_tex, int(self.rng.integers(0, 96)), axis=1)
        a = np.clip(dens * (0.85 + 0.3 * tex), 0, 0.985)
        return img * (1 - a) + 205.0 * a

    def _particles(self, img: np.ndarray, effect: str, n: int, style: _ParticleStyle) -> np.ndarray:
        """Draw the first ``n`` persistent particles of ``effect`` after moving them."""
        length, width = style.length, style.width
        if n <= 0:
            return img
        parts = self._parts.get(effect)
        if parts is None or len(parts) < n:
            extra = max(n, 64) - (0 if parts is None else len(parts))
            new = np.stack(
                [
                    self.rng.uniform(-8, 104, extra),
                    self.rng.uniform(-8, 96, extra),
                    self.rng.uniform(0.7, 1.3, extra),
                ],
                axis=1,
            )
            parts = new if parts is None else np.concatenate([parts, new])
            self._parts[effect] = parts
        vx, vy = style.velocity
        act = parts[:n]
        act[:, 0] += vx * act[:, 2] + self.rng.normal(0, 0.3, n)
        act[:, 1] += vy * act[:, 2]
        gone = (act[:, 1] > 96) | (act[:, 0] < -12) | (act[:, 0] > 108)
        if gone.any():
            k = int(gone.sum())
            act[gone, 0] = self.rng.uniform(-8, 104, k)
            act[gone, 1] = self.rng.uniform(-length - 4, 0, k)
        slope = vx / vy if vy else 0.0
        k = np.arange(length)
        y0 = np.round(act[:, 1]).astype(int)
        x0 = np.round(act[:, 0]).astype(int)
        ys = (y0[:, None] + k[None, :]).ravel()
        xs = (x0[:, None] + np.round(k * slope).astype(int)[None, :]).ravel()
        if width > 1:
            ys = np.concatenate([ys, ys, ys + 1, ys + 1])
            xs = np.concatenate([xs, xs + 1, xs, xs + 1])
        ok = (ys >= 0) & (ys < 96) & (xs >= 0) & (xs < 96)
        ys, xs = ys[ok], xs[ok]
        img[ys, xs] = img[ys, xs] * (1 - style.alpha) + style.color * style.alpha
        return img

    def _rain(self, img: np.ndarray, rate: float) -> np.ndarray:
        if rate <= 0:
            return img
        r = rate / RATES["rain"][1]
        # wet, dim scene with water on the lens: contrast loss and a grey veil
        veil = 0.85 * r
        img = img * (1 - veil) + 120.0 * veil
        img = self._droplets(img, int(round(30 * r)))
        n = int(rate * 0.05)  # particles in view during one frame
        return self._particles(img, "rain", n, _RAIN_STREAKS)

    def _droplets(self, img: np.ndarray, n: int, kind: str = "drops") -> np.ndarray:
        """Drops on the lens: slowly sliding discs that refract (mirror) the scene
        (``drops``), or flakes stuck on the lens (``flakes``, white)."""
        if n <= 0:
            return img
        drops = self._parts.get(kind)
        if drops is None or len(drops) < n:
            m = max(n, 32)
            drops = np.stack(
                [
                    self.rng.uniform(0, 96, m),
                    self.rng.uniform(0, 96, m),
                    self.rng.uniform(3.5, 8.0, m),
                ],
                axis=1,
            )
            self._parts[kind] = drops
        act = drops[:n]
        act[:, 1] += 0.15 * act[:, 2] / 4
        gone = act[:, 1] - act[:, 2] > 96
        act[gone, 1] = -act[gone, 2]
        act[gone, 0] = self.rng.uniform(0, 96, int(gone.sum()))
        mask = np.zeros((96, 96), bool)
        for x, y, r in act:  # each disc only inside its bounding box
            y0, y1 = max(int(y - r), 0), min(int(y + r) + 1, 96)
            x0, x1 = max(int(x - r), 0), min(int(x + r) + 1, 96)
            if y0 < y1 and x0 < x1:
                mask[y0:y1, x0:x1] |= (
                    (_XX[y0:y1, x0:x1] - x) ** 2 + (_YY[y0:y1, x0:x1] - y) ** 2
                ) < r * r
        if kind == "flakes":
            img[mask] = 245.0
            return img
        refracted = img[::-1, ::-1]
        img[mask] = refracted[mask] * 0.8 + 35.0
        return img

    def _snow(self, img: np.ndarray, rate: float) -> np.ndarray:
        if rate <= 0:
            return img
        r = rate / RATES["snow"][1]
        cover = 0.85 * r  # snow on the ground and in the air
        img = img * (1 - cover) + 235.0 * cover
        img = self._droplets(img, int(round(30 * r)), kind="flakes")
        n = int(rate * 1.2)
        return self._particles(img, "snow", n, _SNOW_FLAKES)

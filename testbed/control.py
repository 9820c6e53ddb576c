"""Small controllers shared by the expert and the ADS drivers.

>>> speed_command(10.0, 20.0)
(1.0, 0.0)
>>> speed_command(25.0, 20.0)[1] > 0
True
"""

from __future__ import annotations


def speed_command(
    speed: float, target: float, gain: float = 0.15, brake_gain: float = 0.06
) -> tuple[float, float]:
    """(throttle, brake) of a proportional speed controller.

    Brakes only when more than 2 m/s too fast, and gently (CarRacing locks its wheels above
    brake 0.9).
    """
    err = target - speed
    if err >= 0:
        return min(1.0, gain * err * 2.0 if err < 5 else 1.0), 0.0
    if err > -2.0:
        return 0.0, 0.0
    return 0.0, min(0.6, brake_gain * (-err))


def steer_speed_target(steer: float, v_max: float, v_min: float) -> float:
    """Target speed that slows down in proportion to the steering magnitude (ADS drivers).

    >>> steer_speed_target(0.0, 20.0, 10.0), steer_speed_target(1.0, 20.0, 10.0)
    (20.0, 10.0)
    """
    return v_max - (v_max - v_min) * min(1.0, abs(steer))

"""Prescribed wall motion: a rigid translation and a spin about the wall's own axis.

A wall moves as a rigid body whose velocity is prescribed, not computed: no force from the
particles acts back on it (LIGGGHTS' ``fix move/mesh``, LAMMPS' ``fix wall/gran`` with
``wiggle``/``shear`` are the same idea).  :class:`WallMotion` is the simplest such motion
that covers a lifted cylinder, a moving plate, a piston and a rotating drum:

* a constant translation velocity **V** (m/s) during the window start ≤ t < stop, so the wall
  is displaced by **V** · clip(t − start, 0, stop − start) and stays where it is afterwards;
* a constant angular velocity Ω (rad/s) about the wall's own axis during the same window
  (surfaces of revolution only: spinning an infinite plane about an axis it does not have is
  meaningless, so a :class:`~refdem.walls.Plane` refuses it).

The velocity of the wall's material at a point **p** is the rigid-body velocity field
(Goldstein, Poole & Safko, *Classical Mechanics*, 3rd ed., ch. 4, the kinematics of rigid
body motion)

    v_wall(p, t) = V(t) + Ω(t) â × (p − a(t)),

with â the unit axis and a(t) a point of the axis at time t.  Times are absolute simulation
times in s.  To switch a wall's motion at time t₀ (a run phase, :mod:`refdem.simulation`)
keep the wall where it is and start the new motion's clock there:

    wall = wall.at_time(t0).with_motion(new_motion.shifted(t0))
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from refdem.errors import InvalidParameterError


@dataclass(frozen=True)
class WallMotion:
    """A constant translation ``velocity`` (m/s, 3-vector) and ``angular_velocity`` (rad/s,
    right-hand rule about the wall's axis) acting while ``start`` ≤ t < ``stop`` (s)."""

    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: float = 0.0
    start: float = 0.0
    stop: float = math.inf

    def __post_init__(self):
        try:
            v = tuple(float(c) for c in np.asarray(self.velocity, dtype=float).reshape(3))
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"WallMotion.velocity must be a 3-vector in m/s, got {self.velocity!r}") from None
        if not all(math.isfinite(c) for c in v):
            raise InvalidParameterError(f"WallMotion.velocity must be finite (m/s), got {v}")
        object.__setattr__(self, "velocity", v)
        for name in ("angular_velocity", "start", "stop"):
            try:
                object.__setattr__(self, name, float(getattr(self, name)))
            except (TypeError, ValueError):
                raise InvalidParameterError(
                    f"WallMotion.{name} must be a number, got {getattr(self, name)!r}") from None
        if not math.isfinite(self.angular_velocity):
            raise InvalidParameterError(
                f"WallMotion.angular_velocity must be finite (rad/s), got {self.angular_velocity}")
        if not (math.isfinite(self.start) and self.start >= 0.0):
            raise InvalidParameterError(f"WallMotion.start must be a finite time ≥ 0 s, got {self.start}")
        if not (self.stop > self.start) or math.isnan(self.stop):
            raise InvalidParameterError(
                f"WallMotion.stop must be later than start ({self.start} s) or math.inf, got {self.stop}")

    # ---------------------------------------------------------------- the motion at time t
    def active(self, t: float) -> bool:
        """True while the wall moves (start ≤ t < stop)."""
        return self.start <= t < self.stop

    def displacement(self, t: float) -> np.ndarray:
        """(3,) displacement of the wall at time t (m): V · clip(t − start, 0, stop − start)."""
        return np.asarray(self.velocity) * min(max(t - self.start, 0.0), self.stop - self.start)

    def translation_velocity(self, t: float) -> np.ndarray:
        """(3,) translation velocity at time t (m/s): V inside the window, 0 outside."""
        return np.asarray(self.velocity) if self.active(t) else np.zeros(3)

    def spin(self, t: float) -> float:
        """Angular velocity about the wall's axis at time t (rad/s): Ω inside the window, 0 outside."""
        return self.angular_velocity if self.active(t) else 0.0

    @property
    def speed(self) -> float:
        """|V| (m/s), for the neighbour-list skin bookkeeping."""
        return float(np.linalg.norm(self.velocity))

    def shifted(self, dt: float) -> "WallMotion":
        """The same motion with its window moved later by ``dt`` s (relative → absolute times)."""
        return WallMotion(self.velocity, self.angular_velocity, self.start + dt, self.stop + dt)

    def to_dict(self) -> dict:
        """Plain JSON-able form (``stop`` = None for a motion that never ends)."""
        return {"velocity": list(self.velocity), "angular_velocity": self.angular_velocity,
                "start": self.start, "stop": None if math.isinf(self.stop) else self.stop}

    @classmethod
    def from_dict(cls, d: dict) -> "WallMotion":
        stop = d.get("stop")
        return cls(tuple(d.get("velocity", (0.0, 0.0, 0.0))), d.get("angular_velocity", 0.0),
                   d.get("start", 0.0), math.inf if stop is None else stop)

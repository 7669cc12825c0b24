"""Payload changes: a mass added to an arm's tip at a given time (docs/model.md §3)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from teleopsim._errors import ParameterError, check_finite, check_nonnegative

__all__ = ["Payload"]


@dataclass(frozen=True, kw_only=True)
class Payload:
    """A step of ``mass`` kg added to the tip mass of ``arm`` at ``time`` s.

    The paper's is ``Payload(arm="slave", mass=0.1, time=5.0)``. A negative mass removes a
    payload picked up earlier. The integrator splits its step at ``time``.
    """

    arm: str = "slave"
    mass: float = 0.1
    time: float = 5.0

    arms: ClassVar[tuple[str, ...]] = ("master", "slave")

    def __post_init__(self) -> None:
        if self.arm not in self.arms:
            raise ParameterError("arm", "must be 'master' or 'slave'", self.arm)
        object.__setattr__(self, "mass", check_finite("mass", self.mass))
        object.__setattr__(self, "time", check_nonnegative("time", self.time))

    @property
    def arm_index(self) -> int:
        """0 for the master, 1 for the slave."""
        return self.arms.index(self.arm)

    def to_dict(self) -> dict[str, object]:
        return {"arm": self.arm, "mass": self.mass, "time": self.time}

    @staticmethod
    def check_total(payloads: tuple[Payload, ...], tip_masses: tuple[float, float]) -> None:
        """Raise unless every arm's tip mass stays positive after each payload change."""
        for arm in (0, 1):
            total = tip_masses[arm]
            for k, p in sorted(enumerate(payloads), key=lambda kp: kp[1].time):
                if p.arm_index == arm:
                    total += p.mass
                    if total <= 0:
                        raise ParameterError(
                            f"payload[{k}].mass",
                            "must leave the tip mass positive (> 0 kg) after the change",
                            p.mass,
                        )

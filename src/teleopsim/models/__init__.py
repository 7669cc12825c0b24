"""Manipulator models: the interface, the paper's two-link arm and its presets."""

from teleopsim.models.base import Manipulator
from teleopsim.models.two_link import PAPER_ARM, TwoLinkPlanar

#: Model classes by their scenario name (``model.kind``).
MODELS: dict[str, type[Manipulator]] = {TwoLinkPlanar.kind: TwoLinkPlanar}

#: Named parameter sets, by scenario name (``model.preset``), with their source.
PRESETS: dict[str, tuple[Manipulator, str]] = {
    "paper": (PAPER_ARM, "Ounissi and Ben Romdhane (2020), Sec. V"),
}

__all__ = ["MODELS", "PAPER_ARM", "PRESETS", "Manipulator", "TwoLinkPlanar"]

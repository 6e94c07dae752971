"""``passive``: the conventional suspension -- spring and damper only, no strut."""

from __future__ import annotations

from .base import Controller, ParamsBase, register


@register
class Passive(Controller):
    """No strut: the conventional spring-damper suspension."""

    kind = "passive"
    open_loop = True
    needs_actuator = False

    class Params(ParamsBase):
        pass

    def __call__(self, obs) -> float:
        return 0.0

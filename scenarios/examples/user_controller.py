"""A controller of one's own: a leaky-integrator skyhook with a force limit.

Named in a scenario by its ``kind`` once the module is imported: list the file
in the scenario's ``plugins`` (a path relative to the scenario, as in
user_controller.toml), or an importable module name (``"mypkg.mymod"``), or
install a package that names the module in the entry-point group
``afc_mujoco.controllers``.
"""

import math

from pydantic import Field

from afc_mujoco.controllers import Controller, ParamsBase, register


@register
class ClippedSkyhook(Controller):
    """Skyhook on the integrated body accelerometer, the force clipped to +/- f_max."""

    kind = "clipped_skyhook"
    signal_names = ("v_body",)

    class Params(ParamsBase):
        c_sky: float = Field(3000.0, ge=0, description="skyhook damping [N s/m]")
        tau_leak: float = Field(2.0, gt=0, description="leak time constant of the velocity estimate [s]")
        f_max: float = Field(1500.0, gt=0, description="force limit [N]")

    def reset(self):
        self.v = 0.0                                   # body velocity estimate [m/s]
        self.lam = math.exp(-self.context.dt / self.params.tau_leak)

    def __call__(self, obs):
        self.v = self.lam * self.v + self.context.dt * obs["body_acc"]
        f = -self.params.c_sky * self.v                # desired strut force [N]
        return max(-self.params.f_max, min(self.params.f_max, f))

    def signals(self):
        return (self.v,)

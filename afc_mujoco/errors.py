"""The errors a user can cause, in one MuJoCo-free module.

The command line turns each into one line and an exit code (2 for bad input,
3 for a run that diverged); see ``afc_mujoco.cli``.
"""

from __future__ import annotations

__all__ = ["ScenarioError"]


class ScenarioError(ValueError):
    """A scenario or study file (or an override) is invalid.  ``messages`` holds
    one line per problem, each naming the file and the key."""

    def __init__(self, messages: list[str]):
        self.messages = list(messages)
        super().__init__("\n".join(self.messages))

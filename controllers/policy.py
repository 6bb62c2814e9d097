"""An nhpark controller as a policy of the Gymnasium environments of ``envs.gym``.

``policy = ControllerPolicy(env, "guiding-parallel")``, then ``policy.reset(obs, info)`` after
every ``env.reset`` and ``action = policy(obs, info)`` at every step: the loop of
``VehicleEnv.rollout`` written with the Gymnasium API, so that a thesis controller parks the
same way through either.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ControllerPolicy"]


class ControllerPolicy:
    """An nhpark controller as a policy of ``envs.gym.ParkingEnv``: ``action = policy(obs, info)``.

    The controller is built for the vehicle's system with the physics backend's defaults
    (``controllers.make(system, name, backend="mujoco", **params)``, a registered name or a
    user's factory). Call :meth:`reset` with the first observation of every episode; each call
    evaluates the controller's command at the tick's time ``info["t"]`` and measured state, as
    the runner's closed loop does.
    """

    def __init__(self, env: Any, controller: str, **params: Any) -> None:
        import controllers

        self.env = env.unwrapped
        self.controller = controllers.make(self.env.system, controller, backend="mujoco",
                                           **params)

    @staticmethod
    def _state(obs: Any) -> np.ndarray:
        return np.array(obs["observation"] if isinstance(obs, dict) else obs, dtype=float)

    def reset(self, obs: Any, info: dict[str, Any] | None = None) -> None:
        self.controller.reset(self._state(obs), float((info or {}).get("t", 0.0)))

    def __call__(self, obs: Any, info: dict[str, Any]) -> np.ndarray:
        x = self._state(obs)
        t = float(info["t"])
        # a fresh array: a command's input may be shared by the commands of one step
        return np.array(self.controller(t, x.copy()).input(t, x), dtype=np.float64)

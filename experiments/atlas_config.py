"""What a robustness atlas runs (``experiments.atlas``): its configuration and its criterion.

:class:`AtlasConfig` is the grid of one vehicle (controllers x perturbation families x
magnitudes, the runs per cell, the seed, the start and horizon), checked and filled in by
:meth:`AtlasConfig.resolved`, and one sweep per cell (:meth:`AtlasConfig.cell`). Success is the
pose criterion (:func:`criterion_text`); the rollout tolerance of a run is the
:func:`parking_ball` of the system.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping, Sequence

from experiments.sweep_run import SweepConfig, parking_ball
from experiments.sweep_table import SweepError

__all__ = ["AtlasConfig", "AtlasError", "DEFAULT_MAGNITUDES", "criterion_text", "parking_ball"]

DEFAULT_MAGNITUDES = (0.0, 0.25, 0.5, 1.0, 1.5, 2.0)

MANIFEST = "atlas.json"
"""The file that makes a directory an atlas: its configuration."""


class AtlasError(SweepError):
    """An atlas that cannot start or resume; the message names the valid choices."""


@dataclass(frozen=True)
class AtlasConfig:
    """What an atlas runs.

    Attributes:
        system: catalogue name of a vehicle; controllers, families, magnitudes: the grid
            (empty: every controller registered for the system on ``env``, every family
            defined there except ``none`` and with ``all``, :data:`DEFAULT_MAGNITUDES`).
        n: runs per cell; seed: the seed of every cell.
        case: the start (default ``parallel``, the same for every controller).
        env, t_final, tol, record, run_timeout: as for a sweep (``tol`` ``None``: the
            :func:`parking_ball`; ``t_final`` ``None``: the vehicle's default horizon).
    """

    system: str
    n: int
    seed: int
    controllers: tuple[str, ...] = ()
    families: tuple[str, ...] = ()
    magnitudes: tuple[float, ...] = DEFAULT_MAGNITUDES
    case: str = "parallel"
    env: str = "mujoco"
    t_final: float | None = None
    tol: float | None = None
    record: str = "none"
    run_timeout: float = 600.0

    RESUMABLE = ("record", "run_timeout")

    def resolved(self) -> "AtlasConfig":
        """The configuration with the defaults filled in and every choice checked; raises
        :class:`AtlasError` naming the valid choices."""
        import controllers as ctl
        from envs import systems
        from experiments import perturbations as P

        try:
            systems.get(self.system)
        except (KeyError, ValueError) as exc:
            raise AtlasError(str(exc).strip("'\"")) from None
        if self.env not in ("mujoco", "kinematic"):
            raise AtlasError(f"unknown env {self.env!r}; valid: mujoco, kinematic")
        if self.env == "mujoco":
            from envs.vehicles import vehicle_class

            try:
                vehicle_class(self.system)
            except ValueError as exc:
                raise AtlasError(str(exc)) from None
        if not (isinstance(self.n, int) and self.n >= 1):
            raise AtlasError(f"n must be a positive integer, got {self.n!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise AtlasError(f"seed must be a non-negative integer, got {self.seed!r}")
        valid_c = [p.name for p in ctl.pairs() if p.system == self.system
                   and self.env in p.backends]
        names = tuple(self.controllers) or tuple(valid_c)
        _check_choices("controller", names, valid_c, f" for {self.system!r} on {self.env}")
        valid_f = [f for f in P.families_for(self.env) if f != "none"]
        fams = tuple(self.families) or tuple(valid_f)
        _check_choices("family", fams, list(P.families_for(self.env)), f" on {self.env}")
        mags = tuple(self.magnitudes)
        if not mags:
            raise AtlasError("the magnitude grid is empty; give magnitudes >= 0, e.g. "
                             + ",".join(f"{m:g}" for m in DEFAULT_MAGNITUDES))
        out = []
        for m in mags:
            try:
                value = P.magnitude_of(m)
            except P.PerturbationError as exc:
                raise AtlasError(str(exc)) from None
            out.append(value)
        if sorted(set(out)) != out:
            raise AtlasError(f"magnitudes must be distinct and increasing, got "
                             f"{', '.join(f'{m:g}' for m in out)}")
        for f in fams:
            limit = P.magnitude_limit(f, self.env)
            if out[-1] > limit:
                raise AtlasError(f"magnitude {out[-1]:g} is beyond the physical limit of "
                                 f"family {f!r}: valid 0 <= magnitude <= {limit:g}")
        return AtlasConfig(self.system, self.n, self.seed, names, fams, tuple(out), self.case,
                           self.env, self.t_final,
                           self.tol if self.tol is not None else parking_ball(self.system),
                           self.record, self.run_timeout)

    def cell(self, controller: str, family: str, magnitude: float) -> SweepConfig:
        """The sweep of one cell."""
        return SweepConfig(system=self.system, controller=controller, family=family,
                           n=self.n, seed=self.seed, case=self.case, magnitude=magnitude,
                           env=self.env, t_final=self.t_final, tol=self.tol,
                           record=self.record, run_timeout=self.run_timeout)

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("controllers", "families", "magnitudes"):
            d[k] = list(d[k])
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "AtlasConfig":
        d = dict(data)
        for k in ("controllers", "families", "magnitudes"):
            d[k] = tuple(d.get(k, ()))
        return cls(**d)


def _check_choices(what: str, given: Sequence[str], valid: Sequence[str], where: str) -> None:
    if not given:
        raise AtlasError(f"the {what} list is empty; valid{where}: {', '.join(valid)}")
    unknown = [g for g in given if g not in valid]
    if unknown:
        raise AtlasError(f"unknown {what} {', '.join(map(repr, unknown))}{where}; valid: "
                         f"{', '.join(valid)}")
    if len(set(given)) != len(given):
        raise AtlasError(f"a {what} is given twice: {', '.join(given)}")


def criterion_text(cfg: AtlasConfig) -> str:
    from envs import systems

    tol = systems.get(cfg.system).parking_tolerance
    return (f"success = parked: at the end every position within {tol.position * 100:g} cm and "
            f"every angle, modulo 2π, within {tol.angle_deg:g}° of the set point (the run stops "
            f"once ||x|| <= {cfg.tol:.4g} has held for the convergence hold)")

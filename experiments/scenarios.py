"""Named parking experiments: the thesis cases, parallel parking of the four vehicles, custom
starts, and users' own scenario files in TOML.

A :class:`Scenario` is everything a run needs besides the code: the system, the controller and
its parameters, the backend and its options, the start ``x0``, the horizon and the convergence
tolerance. ``resolve`` builds one from what the CLI was given; ``load_toml`` reads a file::

    [[scenario]]
    name = "park-tight"
    system = "fwd_car"
    controller = "guiding-parallel"     # optional: the system's default controller
    backend = "mujoco"                  # optional: "kinematic" (default) or "mujoco"
    case = "parallel"                   # or:  x0 = [0.0, 0.0, 0.4, 0.0]
    t_final = 40.0
    tol = 0.01
    [scenario.params]                   # controller parameters (override its defaults)
    alpha = 10.0
    [scenario.backend_options]          # passed to envs.make (e.g. model changes)

A file may also hold a single scenario at the top level (no ``[[scenario]]`` tables).

The parking cases of the vehicles (``envs.vehicles.VEHICLES``) put the reference point of the
system (``DriftFreeSystem.reference_point``) at a lateral offset.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from envs import BACKENDS, knobs
from envs import systems as catalogue
from envs.drift_free import DomainError, DriftFreeSystem
from envs.episodes import PARKING_OFFSET, bay_start, parallel_start
from envs.trajectory import DEFAULT_TOL
from envs.vehicles import VEHICLES

__all__ = [
    "Scenario",
    "ScenarioError",
    "PARKING_OFFSET",
    "parking_cases",
    "case_names",
    "default_controller",
    "default_tol",
    "default_backend_options",
    "DEFAULT_T_FINAL",
    "thesis",
    "parking",
    "custom",
    "resolve",
    "override",
    "all_named",
    "load_toml",
]


class ScenarioError(ValueError):
    """A scenario that cannot be built; the message names the valid choices."""


DEFAULT_T_FINAL = 30.0
# The ideal model records its integrator's steps, which are long on straight pieces; a 20 ms
# grid from the dense output on top makes recordings play back smoothly and path lengths
# (chord sums) accurate, at no cost to the switching accuracy.
_DEFAULT_BACKEND_OPTIONS: Mapping[str, Mapping[str, Any]] = {"kinematic": {"sample_dt": 0.02},
                                                            "mujoco": {}}

# The main job's pairing (README.md: fwd_car parks with the simplified parallel-parking
# strategy of thesis §2.6.2); other systems use the first registered of these names.
_PREFERRED_CONTROLLER = {"fwd_car": "guiding-parallel"}
_CONTROLLER_ORDER = ("guiding", "interception")



@dataclass(frozen=True)
class Scenario:
    """One experiment: what to park, how, where from, for how long.

    Attributes:
        system: catalogue name.
        controller: registered controller name for ``system``, or a user's factory
            (``file.py:make``, ``module:make``, an installed plugin; ``controllers.plugins``).
        params: controller parameters (override the registry defaults).
        backend: ``"kinematic"`` or ``"mujoco"``.
        backend_options: keyword options for ``envs.make`` (the ideal model samples its
            dense output every 20 ms by default, ``sample_dt``).
        x0: the start, in the system's state order.
        t_final: horizon [s].
        tol: convergence tolerance on ``||x - x_set||``.
        case: the scenario's name (thesis case, ``parallel``, ``custom``, or a file's name).
        note: where the start comes from.
    """

    system: str
    controller: str
    x0: tuple[float, ...]
    params: Mapping[str, Any] = field(default_factory=dict)
    backend: str = "kinematic"
    backend_options: Mapping[str, Any] = field(default_factory=dict)
    t_final: float = DEFAULT_T_FINAL
    tol: float = DEFAULT_TOL["kinematic"]
    case: str = "custom"
    note: str = ""

    def describe(self) -> dict:
        return {
            "system": self.system,
            "controller": self.controller,
            "params": dict(self.params),
            "env": self.backend,
            "backend_options": dict(self.backend_options),
            "case": self.case,
            "x0": list(self.x0),
            "t_final": self.t_final,
            "tol": self.tol,
            "note": self.note,
        }


def default_backend_options(backend: str) -> dict[str, Any]:
    """The options ``envs.make`` gets for ``backend`` unless a scenario overrides them."""
    _check_backend(backend)
    return dict(_DEFAULT_BACKEND_OPTIONS[backend])


def default_tol(backend: str) -> float:
    """The default convergence tolerance of ``backend`` (ideal model 1e-6, physics 2 cm)."""
    _check_backend(backend)
    return DEFAULT_TOL[backend]


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ScenarioError(f"unknown env {backend!r}; valid envs: {', '.join(BACKENDS)}")


def _system(name: str) -> DriftFreeSystem:
    try:
        return catalogue.get(name)
    except catalogue.UnknownSystemError as exc:
        raise ScenarioError(str(exc)) from None


def _controller_names(system: str) -> list[str]:
    import controllers

    return [e.name for e in controllers.pairs() if e.system == system]


def default_controller(system: str, case: str | None = None) -> str:
    """The controller a run of ``system`` uses when none is named: for a Chapter-4 thesis case
    (``ch4-…``) trajectory interception, the chapter's method; otherwise ``guiding-parallel``
    for the car (thesis §2.6.2), else ``guiding``, else ``interception``, else the first
    registered one."""
    names = _controller_names(system)
    if not names:
        raise ScenarioError(f"no controller is registered for system {system!r}")
    order = [_PREFERRED_CONTROLLER.get(system), *_CONTROLLER_ORDER]
    if case is not None and case.startswith("ch4") and "interception" in names:
        order.insert(0, "interception")
    for name in order:
        if name in names:
            return name
    return names[0]


def parking_cases(system: str) -> dict[str, tuple[float, ...]]:
    """Parking starts of a vehicle, in its state order (``{}`` for non-vehicles): the
    parallel-parking starts, a lateral offset of ±``PARKING_OFFSET`` with every heading and
    steering angle zero, and the perpendicular-parking start ``bay`` in the aisle in front of
    a bay (``envs.episodes.bay_start``; the bay itself is the scene ``bay``) where the model's
    domain holds it (not the fire truck's: its model needs the cab within 90 deg of the
    x-axis)."""
    if system not in VEHICLES:
        return {}
    sys = _system(system)
    cases = {name: tuple(float(v) for v in parallel_start(sys, side))
             for name, side in (("parallel", 1.0), ("parallel-right", -1.0))}
    bay = bay_start(sys)
    if sys.in_domain(bay):
        cases["bay"] = tuple(float(v) for v in bay)
    return cases


def case_names(system: str) -> list[str]:
    """Every named start of ``system``: its thesis cases, then its parking cases."""
    sys = _system(system)
    return [*sys.cases, *parking_cases(system)]


CASE_FAMILY = {"ch2": "guiding", "ch3": "guiding", "ch4": "interception"}
"""The controller family a thesis case's parameters belong to: the strategy of its chapter
(Chapters 2-3 guiding functions, Chapter 4 trajectory interception). Several figures share a
start across chapters, and the same names mean different things there (``T`` is the sinusoid
period of a Chapter 3 strategy and the interception period of Chapter 4; ``k1``, ``k2`` are
Chapter 3 guiding gains and Chapter 4 sinusoid gains), so a case's parameters go only to
controllers of its chapter's family."""


def _params_for_case(system: str, controller: str, case: str,
                     case_params: Mapping[str, float]) -> dict:
    """The case's thesis parameters that ``controller`` takes: those of its chapter's
    strategy (:data:`CASE_FAMILY`) that the controller has; none for other families
    (baselines, or a strategy of another chapter run from the same start)."""
    import controllers

    if controllers.is_user_controller(system, controller):
        return {}  # a user's controller takes only the parameters the user gives
    try:
        spec = controllers.spec(system, controller)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if CASE_FAMILY.get(case.split("-", 1)[0]) != spec.family:
        return {}
    return {k: v for k, v in case_params.items() if k in spec.defaults}


def _check_knobs(system: str, backend: str, t_final: Any, tol: Any, params: Any,
                 backend_options: Any) -> None:
    """The scenario keys a run needs sane before anything is built: a MuJoCo vehicle for the
    mujoco backend, a positive finite horizon and tolerance, tables of options."""
    if backend == "mujoco" and system not in VEHICLES:
        raise ScenarioError(f"system {system!r} has no MuJoCo vehicle; give env kinematic "
                            f"(the ideal model), or one of the vehicles: {', '.join(VEHICLES)}")
    try:
        if t_final is not None:
            knobs.number("t_final", t_final, knobs.POSITIVE)
        if tol is not None:
            knobs.number("tol", tol, knobs.POSITIVE)
    except knobs.KnobError as exc:
        raise ScenarioError(str(exc)) from None
    for what, value in (("params", params), ("backend_options", backend_options)):
        if value is not None and not isinstance(value, Mapping):
            raise ScenarioError(f"{what} = {value!r}: must be a table of name = value")


def _finish(
    sys: DriftFreeSystem,
    x0: Sequence[float],
    case: str,
    note: str,
    case_params: Mapping[str, float],
    controller: str | None,
    params: Mapping[str, Any] | None,
    backend: str,
    backend_options: Mapping[str, Any] | None,
    t_final: float | None,
    tol: float | None,
) -> Scenario:
    _check_backend(backend)
    name = controller or default_controller(sys.name, case)
    import controllers

    valid = _controller_names(sys.name)
    if name not in valid and not controllers.is_user_controller(sys.name, name):
        raise ScenarioError(
            f"unknown controller {name!r} for system {sys.name!r}; valid: "
            f"{', '.join(valid) or 'none registered'} (or a user's factory FILE.py:make or "
            f"module:make)"
        )
    _check_knobs(sys.name, backend, t_final, tol, params, backend_options)
    _check_sensing(backend, backend_options)
    merged = {**_params_for_case(sys.name, name, case, case_params), **dict(params or {})}
    return Scenario(
        system=sys.name,
        controller=name,
        x0=tuple(float(v) for v in x0),
        params=merged,
        backend=backend,
        backend_options={**_DEFAULT_BACKEND_OPTIONS[backend], **dict(backend_options or {})},
        t_final=float(t_final if t_final is not None else DEFAULT_T_FINAL),
        tol=float(tol if tol is not None else DEFAULT_TOL[backend]),
        case=case,
        note=note,
    )


def _check_sensing(backend: str, backend_options: Mapping[str, Any] | None) -> None:
    """``sensing`` (what the controller sees, ``envs.sensing``) exists on the physics backend
    only, with the modes of :data:`envs.sensing.SENSING`."""
    from envs.sensing import SENSING

    if not backend_options or "sensing" not in backend_options:
        return
    mode = backend_options["sensing"]
    if mode not in SENSING:
        raise ScenarioError(f"unknown sensing {mode!r}; valid: {', '.join(SENSING)}")
    if backend != "mujoco" and mode != "ideal":
        raise ScenarioError(f"sensing {mode!r} needs the mujoco env (the ideal model's "
                            f"controller always sees the exact state)")


def thesis(system: str, case: str, **kwargs: Any) -> Scenario:
    """The thesis case ``case`` of ``system`` (start and the parameters the controller takes).

    ``kwargs``: ``controller``, ``params``, ``backend``, ``backend_options``, ``t_final``, ``tol``.
    """
    sys = _system(system)
    if case not in sys.cases:
        raise ScenarioError(
            f"unknown case {case!r} for system {system!r}; valid cases: "
            f"{', '.join(case_names(system))}"
        )
    c = sys.cases[case]
    note = f"{c.source}: {c.reported}" + (f" ({c.x0_note})" if c.x0_note else "")
    return _finish(sys, c.x0, case, note, c.params, **_options(kwargs))


def parking(system: str, case: str = "parallel", **kwargs: Any) -> Scenario:
    """A parallel-parking start of one of the four vehicles (``parking_cases``)."""
    cases = parking_cases(system)
    if not cases:
        raise ScenarioError(
            f"parallel parking is defined for the vehicles {', '.join(VEHICLES)}, not {system!r}"
        )
    if case not in cases:
        raise ScenarioError(
            f"unknown parking case {case!r} for {system!r}; valid: {', '.join(cases)}"
        )
    note = f"lateral offset {cases[case]} (y = ±{PARKING_OFFSET} m, zero headings)"
    return _finish(_system(system), cases[case], case, note, {}, **_options(kwargs))


def custom(system: str, x0: Sequence[float], **kwargs: Any) -> Scenario:
    """A start of the user's; its length is checked here, its domain by the runner."""
    sys = _system(system)
    if len(x0) != sys.n:
        raise ScenarioError(
            f"x0 for {system!r} needs {sys.n} values ({', '.join(sys.state_names)}), "
            f"got {len(x0)}"
        )
    return _finish(sys, x0, kwargs.pop("case", "custom"), kwargs.pop("note", "custom start"),
                   {}, **_options(kwargs))


_OPTION_KEYS = ("controller", "params", "backend", "backend_options", "t_final", "tol")


def _options(kwargs: Mapping[str, Any]) -> dict:
    unknown = set(kwargs) - set(_OPTION_KEYS)
    if unknown:
        raise TypeError(f"unknown option(s) {', '.join(sorted(unknown))}; valid: "
                        f"{', '.join(_OPTION_KEYS)}")
    return {k: kwargs.get(k) for k in _OPTION_KEYS} | {
        "backend": kwargs.get("backend") or "kinematic"
    }


def resolve(
    system: str,
    case: str | None = None,
    x0: Sequence[float] | None = None,
    **kwargs: Any,
) -> Scenario:
    """The scenario the CLI means: a named case (thesis or parking), a custom ``x0``, or, with
    neither, the first of the system's named starts (parallel parking for the vehicles)."""
    if case is not None and x0 is not None:
        raise ScenarioError("give either a case or x0, not both")
    if x0 is not None:
        return custom(system, x0, **kwargs)
    sys = _system(system)
    if case is None:
        names = list(parking_cases(system)) or list(sys.cases)
        if not names:
            raise ScenarioError(f"system {system!r} has no named case; give x0")
        case = names[0]
    if case in parking_cases(system):
        return parking(system, case, **kwargs)
    return thesis(system, case, **kwargs)


def override(scenario: Scenario, **changes: Any) -> Scenario:
    """``scenario`` with the options given in ``changes`` (``controller``, ``params``,
    ``backend``, ``backend_options``, ``t_final``, ``tol``; ``None`` leaves one as it is), as
    the command line overrides a scenario file.

    Parameters and backend options are merged into the scenario's. A new backend brings its
    default tolerance unless one is given, and its default options in place of the old
    backend's (options the scenario set itself are kept). A new controller makes a custom
    scenario from the same start (the case's parameters belong to the old controller).
    """
    unknown = set(changes) - set(_OPTION_KEYS)
    if unknown:
        raise TypeError(f"unknown option(s) {', '.join(sorted(unknown))}; valid: "
                        f"{', '.join(_OPTION_KEYS)}")
    changes = {k: v for k, v in changes.items() if v is not None}
    if "backend" in changes and changes["backend"] != scenario.backend:
        if "tol" not in changes:
            changes["tol"] = default_tol(changes["backend"])
        old_defaults = default_backend_options(scenario.backend)
        kept = {k: v for k, v in scenario.backend_options.items()
                if old_defaults.get(k, object()) != v}
        changes["backend_options"] = {**default_backend_options(changes["backend"]),
                                      **kept, **changes.get("backend_options", {})}
    elif "backend_options" in changes:
        changes["backend_options"] = {**scenario.backend_options, **changes["backend_options"]}
    if "params" in changes:
        changes["params"] = {**scenario.params, **changes["params"]}
    merged = {**scenario.describe(), **changes}
    _check_knobs(scenario.system, merged.get("backend", scenario.backend), merged["t_final"],
                 merged["tol"], merged["params"], merged["backend_options"])
    if "controller" in changes:
        return custom(scenario.system, scenario.x0, case=scenario.case, note=scenario.note,
                      **{"backend": scenario.backend, "t_final": scenario.t_final,
                         "tol": scenario.tol, "backend_options": scenario.backend_options,
                         **changes})
    return replace(scenario, **changes)


def all_named(backend: str = "kinematic") -> list[Scenario]:
    """Every named scenario with the default controller: all thesis cases of every system
    that has a registered controller, and the parking cases of the four vehicles."""
    out = []
    for sys in catalogue.all_systems():
        if not _controller_names(sys.name):
            continue
        for name in case_names(sys.name):
            out.append(resolve(sys.name, name, backend=backend))
    return out


# -- TOML --------------------------------------------------------------------------------

_TOML_KEYS = {
    "name": str,
    "system": str,
    "controller": str,
    "backend": str,
    "case": str,
    "x0": list,
    "t_final": (int, float),
    "tol": (int, float),
    "params": dict,
    "backend_options": dict,
    "sensing": str,
    "scene": str,
    "scene_options": dict,
}


def _world_options(entry: Mapping[str, Any]) -> dict | None:
    """A scenario table's ``backend_options`` with its ``sensing``, ``scene`` and
    ``scene_options`` keys among them (they are options of the physics backend)."""
    options = dict(entry.get("backend_options") or {})
    if "sensing" in entry:
        options["sensing"] = entry["sensing"]
    if "scene" in entry:
        options["scene"] = entry["scene"]
    options.update(entry.get("scene_options") or {})
    return options or None


def load_toml(path: str | Path) -> list[Scenario]:
    """The scenarios of a TOML file (format in the module docstring).

    Raises :class:`ScenarioError` naming the file, the scenario and the valid keys for a
    syntax error, an unknown key, a wrong type, or a bad system/case/controller/x0.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise ScenarioError(f"scenario file {str(path)!r} is a directory; give a .toml "
                            f"file") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"scenario file {str(path)!r} is not a text (TOML) file") from None
    except OSError as exc:
        raise ScenarioError(f"cannot read scenario file {str(path)!r}: "
                            f"{exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    if "scenario" in data:
        extra = set(data) - {"scenario"}
        if extra:
            raise ScenarioError(
                f"{path}: top-level key(s) {', '.join(sorted(extra))} next to [[scenario]] "
                "tables; put them inside a scenario"
            )
        entries = data["scenario"]
        if not isinstance(entries, list):
            raise ScenarioError(f"{path}: 'scenario' must be an array of tables ([[scenario]])")
    else:
        entries = [data]
    return [_from_table(path, k, entry) for k, entry in enumerate(entries)]


def _from_table(path: Path, index: int, entry: Mapping[str, Any]) -> Scenario:
    where = f"{path}: scenario {entry.get('name', index + 1)!r}"
    unknown = set(entry) - set(_TOML_KEYS)
    if unknown:
        raise ScenarioError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; valid keys: "
            f"{', '.join(_TOML_KEYS)}"
        )
    for key, kind in _TOML_KEYS.items():
        if key in entry and (not isinstance(entry[key], kind) or isinstance(entry[key], bool)):
            raise ScenarioError(f"{where}: {key!r} has the wrong type ({entry[key]!r})")
    if "system" not in entry:
        raise ScenarioError(f"{where}: 'system' is required; valid systems: "
                            f"{', '.join(catalogue.names())}")
    x0 = entry.get("x0")
    if x0 is not None and not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                  for v in x0):
        raise ScenarioError(f"{where}: x0 must be a list of numbers, got {x0!r}")
    try:
        scenario = resolve(
            entry["system"],
            case=entry.get("case"),
            x0=x0,
            controller=entry.get("controller"),
            params=entry.get("params"),
            backend=entry.get("backend"),
            backend_options=_world_options(entry),
            t_final=entry.get("t_final"),
            tol=entry.get("tol"),
        )
    except (ScenarioError, DomainError) as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    if "name" in entry:
        scenario = replace(scenario, case=entry["name"])
    return scenario

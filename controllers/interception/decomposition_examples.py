"""Data of the Chapter-4 decomposition examples (thesis §4.7, (4.139)-(4.166);
docs/thesis/trajectory_interception.md#decompositions-with-sinusoids-47, docs/thesis/models.md).

Each example is written in the thesis' Chapter-4 state ordering ``z`` and input ordering; an
:class:`Ordering` declares how that ordering sits inside the catalogued vehicle's state and
inputs (the controller takes and returns the vehicle's ordering). The state splits into the
subsystem ``S1`` (the leading ``s1_size`` coordinates of ``z``, whose fields do not depend on
the rest) and ``S2`` (the remaining coordinates, moved by the sinusoids). For ``S1`` the
example gives the nilpotent approximation the TIP is solved on (thesis §4.5), the extension
words on the true ``S1`` fields, the loops of the exact signed-area law
(docs/thesis/trajectory_interception.md#order-2-structures-the-signed-area-law), the
thesis' printed law, and the sinusoids for the higher bracket that reaches ``S2``.

Nothing here runs a controller; ``decomposition`` builds them from these records.
"""

from __future__ import annotations

import functools
import math

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np
import sympy as sp

from controllers.interception.laws import AreaLoop
from controllers.interception.nilpotent import Word
from controllers.interception.tip import Oscillation

APPROXIMATION_KINDS = ("fields", "declared")


@dataclass(frozen=True)
class Ordering:
    """Where the Chapter-4 ordering sits in a vehicle's ordering.

    ``z = x[state]`` (``z_k`` is the vehicle's state ``state[k]``) and
    ``u_vehicle[inputs[i]] = u_ch4[i]`` (the Chapter-4 input ``i`` is the vehicle's input
    ``inputs[i]``).

    Attributes:
        state: permutation of ``range(n)``.
        inputs: permutation of ``range(m)``.
        note: how the orderings relate (thesis equations).
    """

    state: tuple[int, ...]
    inputs: tuple[int, ...]
    note: str = ""

    def __post_init__(self) -> None:
        for what, perm in (("state", self.state), ("inputs", self.inputs)):
            if sorted(perm) != list(range(len(perm))):
                raise ValueError(f"ordering {what} {perm} is not a permutation of "
                                 f"0..{len(perm) - 1}")

    def to_chapter4(self, x: np.ndarray) -> np.ndarray:
        """``z = x[state]``."""
        return np.asarray(x, float)[list(self.state)]

    def to_vehicle_state(self, z: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_chapter4`."""
        x = np.empty(len(self.state))
        x[list(self.state)] = z
        return x

    def to_vehicle_input(self, u4: np.ndarray) -> np.ndarray:
        """Vehicle inputs from Chapter-4 inputs: ``u[inputs[i]] = u4[i]``."""
        m = len(self.inputs)
        arr = np.asarray(u4, dtype=float)
        if arr.shape != (m,):
            u = np.empty(m)
            u[list(self.inputs)] = u4  # numpy's broadcasting, or its error
            return u
        # per tick: a copy (identity ordering) or the permutation on plain floats, the same
        # numbers as the indexed assignment into an empty array
        if self._inputs_in_order:
            return arr.copy()
        values = arr.tolist()
        out = [0.0] * m
        for i, j in enumerate(self.inputs):
            out[j] = values[i]
        return np.array(out)

    @functools.cached_property
    def _inputs_in_order(self) -> bool:
        return self.inputs == tuple(range(len(self.inputs)))

    def chapter4_fields(self, fields: Sequence[sp.Matrix],
                        symbols: Sequence[sp.Symbol]) -> tuple[tuple[sp.Matrix, ...],
                                                                 tuple[sp.Symbol, ...]]:
        """The vehicle's fields and symbols in the Chapter-4 ordering: field ``i`` is the
        vehicle's field ``inputs[i]`` with its rows permuted by ``state``."""
        if len(fields) != len(self.inputs) or len(symbols) != len(self.state):
            raise ValueError(f"ordering of sizes (n={len(self.state)}, m={len(self.inputs)}) "
                             f"does not fit a system with n={len(symbols)}, m={len(fields)}")
        out = tuple(sp.Matrix([fields[j][k] for k in self.state]) for j in self.inputs)
        return out, tuple(symbols[k] for k in self.state)



@dataclass(frozen=True)
class SinusoidPattern:
    """The open-loop sinusoids of one step that move along a higher bracket towards ``S2``.

    Attributes:
        step: the thesis' step label (``"b"``, ``"d"``).
        terms: the input terms.
        scaled: the gain whose amplitude the ``scaled`` variant adapts: the displacement of
            the target coordinate is (nearly) linear and odd in it (measured in the tests).
        target: the Chapter-4 coordinate the step must bring to zero (the thesis' ``S2``
            condition, simplified as the thesis does once ``S1`` is reached).
        bracket: the bracket direction it moves along (thesis notation, Chapter-4 labels).
        source: thesis equation.
    """

    step: str
    terms: tuple[Oscillation, ...]
    scaled: str
    target: int
    bracket: str
    source: str

    def __post_init__(self) -> None:
        if self.scaled not in {t.gain for t in self.terms}:
            raise ValueError(f"scaled gain {self.scaled!r} is not one of the terms' gains")

    @property
    def gains(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(t.gain for t in self.terms))

    def inputs(self, gains: dict[str, float], m: int, T: float) -> Callable[[float], np.ndarray]:
        """``u(tau)`` over one period ``[0, T]`` (Chapter-4 input order)."""
        om = 2.0 * np.pi / T
        terms = [(t.input, math.sin if t.kind == "sin" else math.cos, t.harmonic * om,
                  float(gains[t.gain])) for t in self.terms]

        def u(tau: float) -> np.ndarray:
            # plain floats per tick (the same sums, in the same order, as into np.zeros(m))
            out = [0.0] * m
            for i, fn, w, g in terms:
                out[i] += g * fn(w * tau)
            return np.array(out)
        return u


@dataclass(frozen=True)
class S1Approximation:
    """A nilpotent approximation of ``S1`` (thesis Definition 2, §4.5).

    Attributes:
        name: ``"ch4"``, ``"printed"``, ``"corrected"``.
        fields: ``fields(symbols)`` -> the approximate fields over the ``S1`` symbols.
        kind: ``"fields"`` (structure constants computed from the fields) or ``"declared"``
            (the thesis' stated multiplication table, for an approximation whose own fields do
            not generate it, fire truck (4.152)).
        declared: for ``"declared"``: ``{(p, q): {s: c}}`` (0-based basis indices) with
            ``[X_p, X_q] = sum c X_s``, and the stated basis fields.
        source, note: thesis equation; what was checked or corrected.
    """

    name: str
    fields: Callable[[Sequence[sp.Symbol]], tuple[sp.Matrix, ...]]
    source: str
    kind: str = "fields"
    declared: dict[tuple[int, int], dict[int, int]] = field(default_factory=dict)
    declared_fields: Callable[[Sequence[sp.Symbol]], tuple[sp.Matrix, ...]] | None = None
    note: str = ""

    def __post_init__(self) -> None:
        if self.kind not in APPROXIMATION_KINDS:
            raise ValueError(f"unknown approximation kind {self.kind!r}; valid: "
                             f"{', '.join(APPROXIMATION_KINDS)}")


@dataclass(frozen=True)
class DecompositionExample:
    """One decomposition example of §4.7.

    Attributes:
        key: short name (``"wmr_1_1"``, ``"fire_truck"``, ...).
        system: the catalogue system the fields come from.
        section: thesis section and equations.
        ordering: the Chapter-4 ordering inside ``system``.
        s1_size: ``S1`` = the first ``s1_size`` Chapter-4 coordinates.
        basis: model basis words (generators, then brackets).
        extension: extension words on the true ``S1`` fields (same brackets as ``basis``).
        loops: the exact signed-area law's loops (0-based).
        approximations: the ``S1`` approximations by name; the first is the default.
        printed_approximation: the one the thesis prints (for ``interception-thesis``).
        thesis_law: ``"heisenberg"`` (4.145)/(4.164) or ``"shared_sine"`` (4.154).
        steps: the strategy: ``"interception"`` or a :class:`SinusoidPattern`, in order; after
            the last, ``eps`` is divided (the thesis' "Step c/e: eps := ...").
        defaults: default parameters (thesis values where stated).
    """

    key: str
    system: str
    section: str
    ordering: Ordering
    s1_size: int
    basis: tuple[Word, ...]
    extension: tuple[Word, ...]
    loops: tuple[AreaLoop, ...]
    approximations: tuple[S1Approximation, ...]
    printed_approximation: str
    thesis_law: str
    steps: tuple[Any, ...]
    defaults: dict[str, Any]

    def approximation(self, name: str) -> S1Approximation:
        for a in self.approximations:
            if a.name == name:
                return a
        raise ValueError(f"unknown S1 approximation {name!r} for {self.key}; valid: "
                         f"{', '.join(a.name for a in self.approximations)}")

    @property
    def patterns(self) -> tuple[SinusoidPattern, ...]:
        return tuple(s for s in self.steps if isinstance(s, SinusoidPattern))


def _col(*entries) -> sp.Matrix:
    return sp.Matrix([sp.sympify(e) for e in entries])


HEISENBERG: tuple[Word, ...] = (1, 2, (1, 2))
FIVE_STATE: tuple[Word, ...] = (1, 2, 3, (1, 2), (1, 3))

# -- WMR (1,1), §4.7.1 (4.139)-(4.146) ---------------------------------------------------

_WMR_SINUSOID = SinusoidPattern(
    step="b",
    # Drive (u2) carries the base frequency, steering (u1) twice it: the reading of (4.146)
    # that moves along [g2, [g1, g2]] (correction T14); the literal label order turns the
    # platform instead.
    terms=(Oscillation(0, 2, "cos", "k2"), Oscillation(1, 1, "sin", "k1")),
    scaled="k2", target=3, bracket="[g2,[g1,g2]]", source="(4.146)")

WMR_1_1 = DecompositionExample(
    key="wmr_1_1", system="wmr_1_1", section="§4.7.1 (4.139)-(4.146)",
    ordering=Ordering((3, 1, 2, 0), (1, 0),
                      "z = (beta, y, theta, x) = (x4, x2, x3, x1); (u1, u2) = (zeta, eta) = "
                      "(catalogue u2, catalogue u1)"),
    s1_size=3, basis=HEISENBERG, extension=HEISENBERG,
    loops=(AreaLoop(2, sine_input=0, cosine_input=1),),
    approximations=(S1Approximation(
        "ch4", lambda z: (_col(1, 0, 0), _col(0, z[0], 1)), "(4.143)",
        note="f1^ = d_1, f2^ = z1 d_2 + d_3, [f1^, f2^] = d_2 (Heisenberg)"),),
    printed_approximation="ch4", thesis_law="heisenberg",
    steps=("interception", _WMR_SINUSOID),
    defaults={"T": 1.0, "k": 1.0, "k1": 2.0, "k2": -3.5})

# fwd_car through the WMR (1,1) structure (thesis §4.7.1; docs/thesis/models.md#fwd_car). In
# z = (phi, theta, x, y) with inputs (steering rate, speed) the car has g1 = d_1, g2(0) = d_3,
# [g1, g2](0) = d_2, [g2, [g1, g2]](0) = -d_4 -- the WMR (1,1) table at its set point --
# S1 = (phi, theta, x) is autonomous (its fields do not depend on y), its first-order
# approximation is exactly (4.143) (theta' ~ phi v, x' ~ v), and S2 is y' = sin(theta) v.
FWD_CAR = DecompositionExample(
    key="fwd_car", system="fwd_car", section="§4.7.1 (4.139)-(4.146), via the WMR (1,1) structure",
    ordering=Ordering((0, 3, 1, 2), (0, 1),
                      "z = (phi, theta, x, y) = (x1, x4, x2, x3) plays the WMR (1,1) z = "
                      "(beta, y, theta, x); inputs (v1 steering rate, v2 speed) = WMR (u1, u2)"),
    s1_size=3, basis=HEISENBERG, extension=HEISENBERG,
    loops=(AreaLoop(2, sine_input=0, cosine_input=1),),
    approximations=(S1Approximation(
        "ch4", lambda z: (_col(1, 0, 0), _col(0, z[0], 1)), "(4.143) applied to the car",
        note="first-order Taylor of the car's S1 = (phi, theta, x): f1^ = d_1, "
             "f2^ = phi d_2 + d_3"),),
    printed_approximation="ch4", thesis_law="heisenberg",
    steps=("interception", _WMR_SINUSOID),
    defaults={"T": 1.0, "k": 1.0, "k1": 2.0, "k2": -3.5})

# -- fire truck, §4.7.2 (4.147)-(4.154) --------------------------------------------------

_TRUCK_DECLARED = {(0, 1): {3: 1}, (0, 2): {4: 1}}

FIRE_TRUCK_CH4 = DecompositionExample(
    key="fire_truck_ch4", system="fire_truck_ch4", section="§4.7.2 (4.147)-(4.154)",
    ordering=Ordering((0, 1, 2, 3, 4, 5), (0, 1, 2), "the catalogue's fire_truck_ch4 is (4.147)"),
    s1_size=5, basis=FIVE_STATE, extension=FIVE_STATE,
    loops=(AreaLoop(3, sine_input=1, cosine_input=0, harmonic=1),
           AreaLoop(4, sine_input=2, cosine_input=0, harmonic=2)),
    approximations=(
        S1Approximation(
            "corrected", lambda z: (_col(1, 0, 0, z[1], -z[2]), _col(0, 1, 0, 0, 0),
                                    _col(0, 0, 1, 0, 0)),
            "(4.152) corrected (ours)",
            note="f1^ = d_1 + z2 d_4 - z3 d_5: the five_state_ch4 structure the printed log "
                 "ODEs assume; satisfies Definition 2 for k = 2"),
        S1Approximation(
            "printed", lambda z: (_col(1, 0, 0, z[1], -(z[2] - z[3] + z[4])),
                                  _col(0, 1, 0, 0, 0), _col(0, 0, 1, 0, 0)),
            "(4.152) as printed", kind="declared", declared=_TRUCK_DECLARED,
            declared_fields=lambda z: (_col(0, 0, 0, -1, 0), _col(0, 0, 0, 0, 1)),
            note="f1^ = d_1 + z2 d_4 - (z3 - z4 + z5) d_5 is not nilpotent ([f1^, f4^] = d_5, "
                 "[f1^, f5^] = d_5); the TIP uses the table the thesis declares, "
                 "[f1^, f2^] = f4^ = -d_4, [f1^, f3^] = f5^ = d_5, all others zero")),
    printed_approximation="printed", thesis_law="shared_sine",
    steps=("interception", SinusoidPattern(
        step="b", terms=(Oscillation(0, 1, "sin", "k1"), Oscillation(1, 2, "cos", "k2")),
        scaled="k2", target=5, bracket="[g1,[g1,g2]]", source="§4.7.2 Step b")),
    # k = 3 is the thesis' gain; T is not stated: held C2 needs k T < 2 (correction T15), so
    # T = 0.5. The printed unit sinusoid moves y little per period; the longer sinusoid
    # period T_sinusoid = 2 is ours.
    defaults={"T": 0.5, "k": 3.0, "k1": 1.0, "k2": 1.0, "T_sinusoid": 2.0})

FIRE_TRUCK = replace(
    FIRE_TRUCK_CH4, key="fire_truck", system="fire_truck",
    section="§4.7.2 (4.147)-(4.154), Chapter-3 vehicle ordering",
    ordering=Ordering((2, 1, 0, 4, 5, 3), (2, 1, 0),
                      "fire_truck x = (phi1, phi0, x, y, theta0, theta1), v = (w3, w2, w1); "
                      "z = (x, phi0, phi1, theta0, theta1, y) = x[[2, 1, 0, 4, 5, 3]], "
                      "u_ch4 = (w1, w2, w3) = v reversed (the permutation of "
                      "tests/envs/test_systems.py::test_fire_truck_orderings_describe_"
                      "the_same_vehicle)"))

# -- underwater vehicle, model 2, §4.7.3 (4.155)-(4.157) -----------------------------------

UNDERWATER_M2 = DecompositionExample(
    key="underwater_m2", system="underwater_m2", section="§4.7.3 (4.155)-(4.157)",
    ordering=Ordering((4, 3, 0, 5, 2, 1), (2, 1, 0),
                      "z = (theta, phi, x, psi, z, y) = (x5, x4, x1, x6, x3, x2); "
                      "(u1, u2, u3) = (wy, wx, v)"),
    s1_size=5, basis=FIVE_STATE, extension=FIVE_STATE,
    loops=(AreaLoop(3, sine_input=1, cosine_input=0, harmonic=1),
           AreaLoop(4, sine_input=2, cosine_input=0, harmonic=2)),
    approximations=(S1Approximation(
        "ch4", lambda z: (_col(1, 0, 0, z[1], 0), _col(0, 1, 0, 0, 0), _col(0, 0, 1, 0, -z[0])),
        "ours (the thesis gives none)",
        note="f1^ = d_1 + z2 d_4, f2^ = d_2, f3^ = d_3 - z1 d_5: [f1^, f2^] = -d_4, "
             "[f1^, f3^] = -d_5 (correction T16), the five_state_ch4 structure"),),
    printed_approximation="ch4", thesis_law="shared_sine",
    steps=("interception", SinusoidPattern(
        step="b", terms=(Oscillation(0, 1, "sin", "k1"), Oscillation(1, 1, "sin", "k2"),
                         Oscillation(2, 2, "cos", "k3")),
        scaled="k3", target=5, bracket="[g2,[g1,g3]]", source="(4.157)")),
    defaults={"T": 1.6, "k": 1.0, "k1": 1.0, "k2": -3.0, "k3": 4.0})

# -- car with one trailer, §4.7.4 (4.158)-(4.166) ------------------------------------------

TRAILER_ROBOT = DecompositionExample(
    key="trailer_robot", system="trailer_robot", section="§4.7.4 (4.158)-(4.166)",
    ordering=Ordering((0, 3, 2, 1, 4), (0, 1),
                      "z = (x1, x4, x3, x2, x5): position x, car heading, steering angle, "
                      "position y, trailer heading; inputs (drive, steering rate) unchanged"),
    s1_size=3, basis=HEISENBERG, extension=HEISENBERG,
    loops=(AreaLoop(2, sine_input=0, cosine_input=1),),
    approximations=(S1Approximation(
        "ch4", lambda z: (_col(1, z[2], 0), _col(0, 0, 1)), "(4.162)",
        note="f1^ = d_1 + z3 d_2, f2^ = d_3, [f1^, f2^] = -d_2 (Heisenberg)"),),
    printed_approximation="ch4", thesis_law="heisenberg",
    steps=("interception",
           SinusoidPattern(step="b", terms=(Oscillation(0, 1, "sin", "k1"),
                                            Oscillation(1, 2, "cos", "k2")),
                           scaled="k2", target=3, bracket="[g1,[g1,g2]]", source="(4.165)"),
           "interception",
           SinusoidPattern(step="d", terms=(Oscillation(0, 1, "sin", "k3"),
                                            Oscillation(1, 3, "cos", "k4")),
                           scaled="k4", target=4, bracket="[g1,[g1,[g1,g2]]]",
                           source="(4.166)")),
    defaults={"T": 1.2, "k": 1.0, "k1": -2.0, "k2": -3.0, "k3": -2.8, "k4": 5.0})

SAMPLED_DEFAULTS: dict[str, dict[str, Any]] = {
    # Overrides of ``defaults`` for the sampled MuJoCo loop (10 ms tick, torque-limited drives;
    # docs/interception_decomposition.md "Physics backend"). Measured open loop, one sinusoid
    # period from the set point at rho = 1 on envs.make(system, "mujoco").
    "fwd_car": {
        # The printed k1 = 2 m/s speed at T = 1 s needs 2 pi k1 / T = 12.6 m/s^2; the 47 kg
        # car's 10 N m drive gives about 5.7, so one period moved x by 40 cm and y by +0.15 cm
        # instead of -4.5 cm. At k1 = 0.7 m/s, T_sinusoid = 2 s (2.2 m/s^2) the period lands
        # y within 1.5 mm of the ideal -4.7 cm, under 1 cm in the others; k2 = -3.5 keeps
        # the steering excursion k2 T / (4 pi) = 0.56 rad inside the 1 rad limit.
        # The interception periods of step a: at T = 1 s an S1 error of a few decimetres in x
        # asks for the drive's full speed, reversed every half period, far beyond the
        # acceleration the torque-limited drive has left on a grade, so the travel lost at the
        # limit walks the car downhill period after period and step a never ends
        # (docs/robustness/mechanisms.md, section 4). T = 2, k = 0.5 keeps the held map of
        # the default (k T = 1) at half the speeds and a quarter of the accelerations.
        "k1": 0.7, "T_sinusoid": 2.0, "T": 2.0, "k": 0.5},
    "trailer_robot": {
        # k1 = -2 m/s at T = 1.2 s (10.5 m/s^2) moved x1 by 44 cm per period, and the T = 1.2
        # interception periods missed their prediction by 26 cm. At T_sinusoid = 3.6 s the
        # drive amplitudes |k1| = |k3| = 1.2 m/s need 2.1 m/s^2; k2 = -2, k4 = 3.5 keep the
        # steering excursions k2 T / (4 pi) = 0.57 rad and k4 T / (6 pi) = 0.67 rad below the
        # jackknife angle atan(l / d) = 0.785 rad. T = 2.4, k = 0.5 keeps the ideal held map
        # (k T = 1.2, the default's) at half the interception speeds: errors 2-5 mm.
        "T": 2.4, "k": 0.5, "T_sinusoid": 3.6, "k1": -1.2, "k2": -2.0, "k3": -1.2,
        "k4": 3.5},
    "fire_truck": {
        # At T = 0.5, k = 3 the interception loops ask for |w1| ~ 9 m/s; clipped to 2 m/s and
        # reversed every 0.1 s, they missed the prediction by 41 cm and theta1 stalled at
        # -0.27 rad ("step a did not reach eps" after 100 periods). T = 4, k = 0.25 (k T = 1,
        # a stable held map) asks for 0.56 m/s. The T_sinusoid = 2 s unit sinusoids are
        # followed (y within 1 mm of the ideal 2.55 cm per period) and stay.
        "T": 4.0, "k": 0.25},
}
"""Overrides of an example's ``defaults`` for a sampled (physics) loop, by catalogue system."""

EXAMPLES: dict[str, DecompositionExample] = {
    ex.key: ex for ex in (WMR_1_1, FWD_CAR, FIRE_TRUCK_CH4, FIRE_TRUCK, UNDERWATER_M2,
                          TRAILER_ROBOT)}

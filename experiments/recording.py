"""One Rerun recording per run, written to an ``.rrd`` file, with a default blueprint.

A :class:`Recorder` owns one ``rr.RecordingStream`` (fresh recording id, no viewer, saved to
a file). The runner calls ``begin`` before the rollout (the file is opened with the blueprint,
the static geometry and the scenario), hands it to the rollout as its monitor (or as the sink
of ``experiments.run_monitor``), which calls it for every sample and ``attach``-es its sample
store to it, then calls ``log_run`` with the result and ``close``
in every case (``finally``), so a run that fails, raises or is interrupted still leaves a
finalised, readable file.

Streaming: every series of the run (states, inputs, the reference point, diagnostics, slip,
body poses, the estimate and the push, the phase log, the path so far) is sent as columns
and flushed to the file at least every :data:`FLUSH_EVERY` seconds of wall time, and the rest
at the end. The recorder reads the samples from the rollout itself (the rollout's
``samples_after``, handed over through ``attach``: ``envs.trajectory.attach_source``), so a
tick costs it a counter and nothing is copied twice. A run killed by any signal leaves a
readable ``.rrd`` (without its footer) holding every series up to its last flush; it has no
``/summary`` entity and no end event, which only a finished run writes (:func:`is_complete`).
The path is logged static: at every flush the path so far (at most :data:`PATH_POINTS`
points, evenly thinned), at the end the whole path of the trajectory.

Layout (timelines ``sim_time`` and ``step``; ``step`` is the sample index of the trajectory,
one per control tick on MuJoCo, one per recorded sample on the ideal model; past the sample
budget, ``envs.trajectory.SAMPLE_BUDGET``, the index among the samples recorded):

- ``/world`` — 3D scene, z up: ``/world/vehicle/<body>`` poses per step with their shapes as
  static children (from the MJCF geoms of a physics run, simple shapes on the ideal model),
  ``/world/path`` (static: the path so far at every flush, the whole path at the end),
  ``/world/target`` (the set point).
- ``/top`` — the same path seen from above in 2D, with the reference point and heading per step.
- ``/states``, ``/inputs``: one row per sample holding the whole vector, one named series per
  component; ``/guiding`` (the diagnostics named ``V…``: guiding functions or the Lyapunov
  function), ``/diagnostics`` (the others), ``/slip`` (slip speed per wheel, physics). One
  entity per vector rather than per component: each row costs a row id and an index entry,
  and the file (and the time to write it) shrinks several-fold.
- ``/phase`` — a text log entry at the first sample and at every phase change;
  ``/events`` — how the run ended; ``/summary`` — the run's summary as a document.

All series go through columnar ``send_columns`` (a few µs per step instead of hundreds for
row-by-row ``rr.log``), in chunks of ``chunk_rows`` rows for long runs. Rerun quaternions are
``xyzw``; MuJoCo's are ``wxyz`` and are reordered here.
"""


from __future__ import annotations

import json
import math
import time
import uuid
from pathlib import Path
from typing import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from envs import Env
from envs.drift_free import DriftFreeSystem
from envs.trajectory import CONVERGED, SampleSource, Trajectory
from experiments.run_monitor import CHECK_EVERY
from experiments.scenarios import Scenario
from experiments.shapes import Body, Shape, kinematic_bodies, mjcf_bodies, rotate

__all__ = ["APPLICATION_ID", "FLUSH_EVERY", "Recorder", "blueprint", "is_complete"]

APPLICATION_ID = "nhpark"
FLUSH_EVERY = 2.0
"""Seconds of wall time between two flushes of the streamed series to the file."""
PATH_POINTS = 4000
"""Points of the path so far that a flush logs at most (the finished run logs all)."""
_CHUNK_ROWS = 10_000
_PLANE = "/top/plane"


# -- blueprint ----------------------------------------------------------------------------


def _extent(x0: Sequence[float], system: DriftFreeSystem) -> tuple[float, float, float, float]:
    """A window of the plane around the start and the set point, padded for the vehicle and
    for the manoeuvres that swing out (parking goes sideways by about the offset)."""
    ref = system.reference_point
    pts = np.zeros((2, 2))
    for k, i in enumerate(ref.position[:2]):
        pts[0, k] = x0[i] if i < len(x0) and math.isfinite(x0[i]) else 0.0
    span = float(np.max(np.abs(pts[0]))) if len(ref.position) else 0.0
    pad = max(1.5, 0.8 * span)
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def blueprint(physics: bool, extent: tuple[float, float, float, float] = (-2, 2, -2, 2)
              ) -> rrb.Blueprint:
    """The default layout: the vehicle in 3D and the path from above on the left; states,
    inputs, guiding functions (and slip on MuJoCo) over time and the phase log on the right.

    ``extent`` = (x_min, x_max, y_min, y_max) of the plane to frame in both spatial views."""
    x_min, x_max, y_min, y_max = extent
    cx, cy = (x_min + x_max) / 2, (y_min + y_max) / 2
    reach = max(x_max - x_min, y_max - y_min)
    series = [
        rrb.TimeSeriesView(origin="/states", name="states"),
        rrb.TimeSeriesView(origin="/inputs", name="inputs"),
        rrb.TimeSeriesView(origin="/", contents=["/guiding", "/diagnostics"],
                           name="guiding functions / diagnostics"),
    ]
    if physics:
        series.append(rrb.TimeSeriesView(origin="/slip", name="wheel slip [m/s]"))
    logs = rrb.Tabs(
        rrb.TextLogView(origin="/", contents=["/phase", "/events"], name="phase log"),
        rrb.TextDocumentView(origin="/summary", name="summary"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    origin="/world", name="vehicle (3D)",
                    eye_controls=rrb.EyeControls3D(
                        kind=rrb.Eye3DKind.Orbital,
                        position=[cx - 0.3 * reach, cy - 0.6 * reach, 0.45 * reach],
                        look_target=[cx, cy, 0.0], eye_up=[0.0, 0.0, 1.0]),
                ),
                rrb.Spatial2DView(
                    origin="/top", name="path (top view, y up)",
                    # the plane is drawn with y flipped (see Recorder.begin)
                    visual_bounds=rrb.VisualBounds2D(x_range=[x_min, x_max],
                                                     y_range=[-y_max, -y_min]),
                ),
            ),
            rrb.Vertical(*series, logs, row_shares=[2] * len(series) + [1]),
            column_shares=[1, 1],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="sim_time", state="collapsed"),
    )


# -- the recorder -------------------------------------------------------------------------


def _rgba(colors: Sequence[tuple[int, int, int, int]]) -> np.ndarray:
    return np.array(colors, dtype=np.uint8)


class Recorder:
    """Writes one run to ``path`` (``.rrd``). Use through ``runner.run(..., recorder=...)``.

    Args:
        path: the file to write (parent directories are created).
        chunk_rows: rows per ``send_columns`` call for long runs.
    """

    def __init__(self, path: str | Path, chunk_rows: int = _CHUNK_ROWS) -> None:
        self.path = Path(path)
        self.chunk_rows = int(chunk_rows)
        self.recording_id = str(uuid.uuid4())
        self._rec: rr.RecordingStream | None = None
        self._bodies: list[Body] = []
        self._system: DriftFreeSystem | None = None
        self._logged = False
        self._closed = False
        self._env: Env | None = None
        self._scenario: Scenario | None = None
        self.failed: str | None = None
        """Why streaming stopped (a write that failed), else ``None``."""
        self._streaming = False
        self._source: SampleSource | None = None
        self._count = 0
        # without a source (a rollout that does not attach one): the samples as given
        self._bt: list[float] = []
        self._bx: list = []
        self._bu: list = []
        self._bp: list[str] = []
        self._last_phase: str | None = None
        self._sent = 0  # samples sent
        self._streamed_until = -math.inf  # time of the last sample sent
        self._names: dict[str, list[str]] = {}  # series names logged, by entity
        self._path: list[np.ndarray] = []  # reference-point positions sent
        self._last_flush = 0.0

    # -- lifecycle ----------------------------------------------------------------------
    def begin(self, env: Env, scenario: Scenario) -> None:
        """Take the run's env and scenario and open the file (blueprint, static geometry,
        scenario); the rollout streams into it from then on (:meth:`stream`, :meth:`attach`)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._env, self._scenario = env, scenario
        self._open()
        self._streaming = True
        self._last_flush = time.perf_counter()

    # -- streaming ------------------------------------------------------------------------
    def attach(self, source: SampleSource) -> None:
        """Take the rollout's ``samples_after`` (``envs.trajectory.SampleSource``): the
        flushes read every channel of the samples from it."""
        self._source = source

    def stream(self, t: float, x, u, phase: str) -> None:
        """One sample of the running rollout (the rollout's monitor). With a source
        (:meth:`attach`) only counted; else ``t, x, u, phase`` are kept by reference (fresh per
        sample). Every :data:`CHECK_EVERY` samples, a flush if :data:`FLUSH_EVERY` seconds have
        passed."""
        if not self._streaming:
            return
        if self._source is None:
            self._bt.append(t)
            self._bx.append(x)
            self._bu.append(u)
            self._bp.append(phase)
        self._count += 1
        if not self._count % CHECK_EVERY:
            now = time.perf_counter()
            if now - self._last_flush >= FLUSH_EVERY:
                self._last_flush = now
                self._stream_new(flush=True)

    __call__ = stream

    def _new_samples(self) -> Trajectory:
        """The samples after the last one sent: from the source, else from what ``stream``
        kept (states, inputs and phases only). They are numbered on from those sent (the
        source's own index moves back when the rollout thins its samples)."""
        if self._source is not None:
            return self._source(self._streamed_until)[1]
        system, n = self._system, len(self._bt)
        traj = Trajectory(
            system=system.name, backend=self._env.backend, t=np.array(self._bt, dtype=float),
            x=np.array(self._bx, dtype=float).reshape(n, system.n),
            u=np.array(self._bu, dtype=float).reshape(n, system.m), phase=list(self._bp),
            diagnostics={}, channels={}, status="running", reason="the run goes on")
        self._bt, self._bx, self._bu, self._bp = [], [], [], []
        return traj

    def _stream_new(self, flush: bool) -> None:
        """Send the new samples, and the path so far; a failed write stops streaming
        (``failed``)."""
        try:
            traj = self._new_samples()
            if len(traj):
                self._send(traj, self._sent)
                self._log_path_so_far(traj)
            if flush:
                self._rec.flush()
        except Exception as exc:  # noqa: BLE001 - a full disk, a closed sink: stop streaming
            self._streaming = False
            text = (getattr(exc, "strerror", None) or str(exc)).strip()
            self.failed = f"{type(exc).__name__}: {text.splitlines()[0] if text else ''}"

    def _send(self, traj: Trajectory, k0: int) -> None:
        """Every series of the samples of ``traj`` (sample j is step ``k0 + j``), in chunks of
        ``chunk_rows``, with their phase log entries."""
        n = len(traj)
        if not n:
            return
        for group, names in _diagnostic_groups(traj).items():
            self._series_names(f"/{group}", names)
        if "slip" in traj.channels:
            wheels = traj.meta.get("wheels") or [f"wheel{k}" for k in
                                                 range(np.shape(traj.channels["slip"])[1])]
            self._series_names("/slip", list(wheels))
        for lo in range(0, n, self.chunk_rows):
            self._log_chunk(traj, lo, min(n, lo + self.chunk_rows), k0)
        self._log_phases(traj, k0)
        self._sent = k0 + n
        self._streamed_until = float(traj.t[-1])

    def _series_names(self, entity: str, names: list[str]) -> None:
        """The names of a series' components, logged (static) when they are new."""
        if names and self._names.get(entity) != names:
            self._rec.log(entity, rr.SeriesLines(names=names), static=True)
            self._names[entity] = names

    def _open(self) -> None:
        """Open the file; log the blueprint, the static geometry and the scenario."""
        if self._rec is not None:
            return
        env, scenario = self._env, self._scenario
        self._system = env.system
        physics = env.backend == "mujoco"
        # No batching thread at work while the simulation runs: the series are sent as
        # columns and flushed at the recorder's own cadence (FLUSH_EVERY, and at the end).
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=self.recording_id,
                                 batcher_config=rr.ChunkBatcherConfig.NEVER())
        rec.save(self.path, default_blueprint=blueprint(physics, _extent(scenario.x0, env.system)))
        self._rec = rec
        rec.send_recording_name(f"{scenario.system} / {scenario.controller} / "
                                f"{scenario.backend} / {scenario.case}")
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # The 2D view draws y downwards; flipping y under /top/plane shows the plane as seen
        # from above with y up (the data keep their true coordinates).
        rec.log(_PLANE, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        rec.log("/world/target", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.04,
                                             colors=[(40, 200, 90)], labels=["set point"]),
                static=True)
        rec.log(f"{_PLANE}/target", rr.Points2D([[0.0, 0.0]], radii=0.03, colors=[(40, 200, 90)]),
                static=True)
        rec.log("/scenario", rr.TextDocument(json.dumps(scenario.describe(), indent=2)),
                static=True)
        self._bodies = self._make_bodies(env)
        for body in self._bodies:
            self._log_shapes(body)
        system = env.system
        rec.log("/states", rr.SeriesLines(names=list(system.state_names)), static=True)
        rec.log("/inputs", rr.SeriesLines(names=list(system.input_names)), static=True)

    def _make_bodies(self, env: Env) -> list[Body]:
        """The MJCF geometry of a physics env's vehicle (``envs.vehicle_env.VehicleEnv``), else
        (or if none of its geoms is visible) the simple shapes of the system's drawing."""
        if env.backend == "mujoco":
            bodies = mjcf_bodies(env.physics.model.ptr, env.vehicle.pose_bodies)
            if bodies:
                return bodies
        return kinematic_bodies(env.system)

    def _log_shapes(self, body: Body) -> None:
        """A body's shapes, static, one entity per kind of primitive (``boxes``,
        ``cylinders``, ...) under the body, each primitive labelled with its geom name."""
        by_kind: dict[str, list[Shape]] = {}
        for shape in body.shapes:
            kind = "ellipsoid" if shape.kind == "sphere" else shape.kind
            by_kind.setdefault(kind, []).append(shape)
        for kind, shapes in by_kind.items():
            centres = [s.translation for s in shapes]
            quats = [s.quaternion for s in shapes]
            common = dict(quaternions=quats, colors=_rgba([s.color for s in shapes]),
                          labels=[s.name for s in shapes], show_labels=False)
            if kind == "box":
                arch = rr.Boxes3D(half_sizes=[s.size[:3] for s in shapes], centers=centres,
                                  fill_mode="solid", **common)
            elif kind == "ellipsoid":
                arch = rr.Ellipsoids3D(
                    half_sizes=[s.size[:3] if s.kind == "ellipsoid" else (s.size[0],) * 3
                                for s in shapes], centers=centres, fill_mode="solid", **common)
            elif kind == "cylinder":
                arch = rr.Cylinders3D(lengths=[2 * s.size[1] for s in shapes],
                                      radii=[s.size[0] for s in shapes], centers=centres,
                                      fill_mode="solid", **common)
            else:  # capsule: Rerun's starts at its translation, MuJoCo's is centred
                starts = [np.asarray(s.translation) - rotate(s.quaternion, (0, 0, s.size[1]))
                          for s in shapes]
                arch = rr.Capsules3D(lengths=[2 * s.size[1] for s in shapes],
                                     radii=[s.size[0] for s in shapes], translations=starts,
                                     **common)
            plural = {"box": "boxes", "ellipsoid": "ellipsoids", "cylinder": "cylinders",
                      "capsule": "capsules"}[kind]
            self._rec.log(f"/world/vehicle/{body.name}/{plural}", arch, static=True)

    def note(self, text: str) -> None:
        """A warning in the event log (e.g. an interruption), at no particular time."""
        if self._env is not None and not self._closed:
            self._open()
            self._rec.log("/events", rr.TextLog(text, level=rr.TextLogLevel.WARN), static=True)

    def close(self, trajectory: Trajectory | None = None) -> None:
        """Flush and finalise the file (idempotent). Called by the runner in every case."""
        if self._closed or self._env is None:
            self._closed = True
            return
        self._closed = True
        self._open()
        rec = self._rec
        try:
            if self._streaming:  # the run raised before log_run: what the rollout kept
                self._stream_new(flush=False)
            self._streaming = False
            if not self._logged:
                status = trajectory.status if trajectory is not None else "error"
                reason = (trajectory.reason if trajectory is not None
                          else "the run raised before it produced a result")
                rec.log("/events", rr.TextLog(f"end: {status}: {reason}",
                                              level=rr.TextLogLevel.ERROR), static=True)
            rec.flush()
        finally:
            rec.disconnect()

    # -- the run ------------------------------------------------------------------------
    def log_run(self, trajectory: Trajectory, summary: dict) -> None:
        """Log the samples not streamed yet, the whole path, the end and the summary (the
        run's JSON summary, ``runner.Result.summary()``)."""
        assert self._env is not None, "begin() first"
        self._open()
        self._streaming = False
        if self.failed:
            raise OSError(f"streaming the recording failed: {self.failed}")
        rec, system, traj = self._rec, self._system, trajectory
        self._logged = True
        n = len(traj)
        # the samples streamed while the run went (all of them but the last ones, usually)
        k0 = int(np.searchsorted(traj.t, self._streamed_until, side="right")) if n else 0
        if k0 < n:
            self._send(_slice(traj, k0, n), self._sent)
        if n:
            self._log_path(traj.x, traj.channels.get("estimate"))
        level = rr.TextLogLevel.INFO if traj.status == CONVERGED else rr.TextLogLevel.WARN
        end_time = [float(traj.t[-1])] if n else [0.0]
        rec.send_columns(
            "/events",
            indexes=[rr.TimeColumn("sim_time", duration=end_time),
                     rr.TimeColumn("step", sequence=[max(n - 1, 0)])],
            columns=rr.TextLog.columns(text=[f"end: {traj.status}: {traj.reason}"],
                                       level=[level]),
        )
        rec.log("/summary", rr.TextDocument(_summary_markdown(summary),
                                            media_type=rr.MediaType.MARKDOWN), static=True)

    def _times(self, traj: Trajectory, lo: int, hi: int, k0: int = 0) -> list[rr.TimeColumn]:
        return [rr.TimeColumn("sim_time", duration=traj.t[lo:hi]),
                rr.TimeColumn("step", sequence=np.arange(k0 + lo, k0 + hi))]

    def _scalars(self, path: str, values: np.ndarray, times: list[rr.TimeColumn]) -> None:
        """Rows of ``values`` (N, k): one row per sample, k series."""
        self._rec.send_columns(path, indexes=times,
                               columns=rr.Scalars.columns(scalars=np.asarray(values, float)))

    def _log_chunk(self, traj: Trajectory, lo: int, hi: int, k0: int) -> None:
        """Rows ``lo:hi`` of ``traj`` (steps ``k0 + lo`` on) of every series."""
        rec = self._rec
        times = self._times(traj, lo, hi, k0)
        self._scalars("/states", traj.x[lo:hi], times)
        self._scalars("/inputs", traj.u[lo:hi], times)
        self._log_reference(traj.x[lo:hi], traj.t[lo:hi], np.arange(k0 + lo, k0 + hi))
        for group, names in _diagnostic_groups(traj).items():
            if names:
                values = np.column_stack([traj.diagnostics[n][lo:hi] for n in names])
                self._scalars(f"/{group}", values, times)
        slip = traj.slip_speeds()
        if slip is not None and slip.shape[1]:
            self._scalars("/slip", slip[lo:hi], times)
        if "push_force" in traj.channels:  # a disturbance, shown as such
            self._scalars("/push", traj.channels["push_force"][lo:hi], times)
        position = list(self._system.reference_point.position[:2])
        if len(position) == 2:
            self._log_estimate(traj, lo, hi, k0, position)
        sub = _slice(traj, lo, hi)
        for body in self._bodies:
            pos, quat = body.pose(sub)
            ok = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(quat), axis=1)
            if not ok.all():  # a NaN pose would poison the view; the state series keeps it
                pos, quat = pos[ok], quat[ok]
                times_ok = [rr.TimeColumn("sim_time", duration=traj.t[lo:hi][ok]),
                            rr.TimeColumn("step", sequence=np.arange(k0 + lo, k0 + hi)[ok])]
            else:
                times_ok = times
            rec.send_columns(f"/world/vehicle/{body.name}", indexes=times_ok,
                             columns=rr.Transform3D.columns(translation=pos, quaternion=quat))

    def _log_reference(self, x: np.ndarray, t: np.ndarray, steps: np.ndarray) -> None:
        """The reference point and its heading in the top view, for rows ``x`` at ``t``."""
        rec, system = self._rec, self._system
        ref = system.reference_point
        if len(ref.position) >= 2:
            p = x[:, list(ref.position[:2])]
            ok = np.all(np.isfinite(p), axis=1)
            t_ok = [rr.TimeColumn("sim_time", duration=t[ok]),
                    rr.TimeColumn("step", sequence=steps[ok])]
            rec.send_columns(f"{_PLANE}/reference_point", indexes=t_ok,
                             columns=rr.Points2D.columns(positions=p[ok]))
            if ref.heading is not None:
                th = x[:, ref.heading][ok]
                rec.send_columns(
                    f"{_PLANE}/heading", indexes=t_ok,
                    columns=rr.Arrows2D.columns(origins=p[ok],
                                                vectors=0.3 * np.column_stack([np.cos(th),
                                                                               np.sin(th)])))

    def _log_estimate(self, traj: Trajectory, lo: int, hi: int, k0: int,
                      position: list[int]) -> None:
        """The estimated reference point the controller saw (``envs.sensing``) next to the
        true one, and the 2-sigma ellipse of its position covariance every 0.1 s."""
        if "estimate" not in traj.channels:
            return
        rec = self._rec
        q = traj.channels["estimate"][lo:hi][:, position]
        rec.send_columns(f"{_PLANE}/estimate", indexes=self._times(traj, lo, hi, k0),
                         columns=rr.Points2D.columns(positions=q))
        every = max(1, int(round(0.1 / max(float(traj.meta.get("control_timestep", 0.01)),
                                            1e-9))))
        ks = np.arange(lo + (-(k0 + lo)) % every, hi, every)
        if not len(ks):
            return
        cov = traj.channels["estimate_covariance"][ks][:, :2, :2]
        strips = ellipses(traj.channels["estimate"][ks][:, position], cov)
        rec.send_columns(
            f"{_PLANE}/estimate_ellipse",
            indexes=[rr.TimeColumn("sim_time", duration=traj.t[ks]),
                     rr.TimeColumn("step", sequence=ks + k0)],
            # the (N, points, 2) array as it is: rerun takes it as N strips without a
            # conversion per strip
            columns=rr.LineStrips2D.columns(strips=strips,
                                            colors=[(60, 200, 230)] * len(ks),
                                            radii=[0.003] * len(ks)))

    def _log_path_so_far(self, traj: Trajectory) -> None:
        """The path up to the last sample of ``traj`` (the samples after those sent before),
        at most :data:`PATH_POINTS` points."""
        ref = self._system.reference_point
        if not ref.position:
            return
        estimate = traj.channels.get("estimate")
        self._path.append(traj.x if estimate is None else np.hstack([traj.x, estimate]))
        rows = np.concatenate(self._path) if len(self._path) > 1 else self._path[0]
        if len(rows) > PATH_POINTS:  # evenly thinned, the last row kept: bounded memory
            rows = rows[np.unique(np.linspace(0, len(rows) - 1, PATH_POINTS).astype(int))]
        self._path = [rows]
        n = self._system.n
        self._log_path(rows[:, :n], None if estimate is None else rows[:, n:])

    def _log_path(self, x: np.ndarray, estimate: np.ndarray | None) -> None:
        """The path of the reference point through the states ``x`` (static), the estimated
        path (rows of ``estimate``) and the start."""
        ref = self._system.reference_point
        if not ref.position:
            return
        p = x[:, list(ref.position[:3])]
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) < 2:
            return
        p3 = np.zeros((len(p), 3))
        p3[:, : p.shape[1]] = p
        self._rec.log("/world/path", rr.LineStrips3D([p3], colors=[(250, 200, 40)],
                                                     radii=0.01), static=True)
        if p.shape[1] >= 2:
            self._rec.log(f"{_PLANE}/path", rr.LineStrips2D([p[:, :2]], colors=[(250, 200, 40)],
                                                       radii=0.008), static=True)
            if estimate is not None:
                q = estimate[:, list(ref.position[:2])]
                self._rec.log(f"{_PLANE}/estimate_path",
                              rr.LineStrips2D([q], colors=[(60, 200, 230)], radii=0.005),
                              static=True)
            self._rec.log(f"{_PLANE}/start", rr.Points2D([p[0, :2]], radii=0.03,
                                                    colors=[(220, 60, 60)]), static=True)

    def _log_phases(self, traj: Trajectory, k0: int) -> None:
        """A phase log entry at the first sample of the run and at every change of phase
        among the samples of ``traj`` (sample j is step ``k0 + j``)."""
        phase, last = traj.phase, self._last_phase
        ks = [k for k in range(len(phase)) if phase[k] != (phase[k - 1] if k else last)
              or (k == 0 and last is None)]
        if not ks:
            return
        texts = [f"phase {phase[k]!s}" if k == 0 and last is None else
                 f"phase {phase[k - 1] if k else last} -> {phase[k]}" for k in ks]
        self._last_phase = phase[-1]
        self._rec.send_columns(
            "/phase",
            indexes=[rr.TimeColumn("sim_time", duration=traj.t[ks]),
                     rr.TimeColumn("step", sequence=np.array(ks) + k0)],
            columns=rr.TextLog.columns(text=texts, level=["INFO"] * len(ks)),
        )


def ellipses(centers: np.ndarray, covs: np.ndarray, n_sigma: float = 2.0,
             points: int = 33) -> np.ndarray:
    """(N, points, 2): the ``n_sigma`` contours of N 2D Gaussians of covariances ``covs``
    (N, 2, 2) around ``centers`` (N, 2), each closed (its last point is its first)."""
    w, V = np.linalg.eigh(0.5 * (covs + np.swapaxes(covs, 1, 2)))
    a = np.linspace(0.0, 2.0 * np.pi, points)
    circle = np.column_stack([np.cos(a), np.sin(a)])
    axes = n_sigma * np.sqrt(np.maximum(w, 0.0))  # (N, 2)
    return centers[:, None, :] + (circle[None] * axes[:, None, :]) @ np.swapaxes(V, 1, 2)


def is_complete(path: str | Path) -> bool:
    """Whether the recording at ``path`` is of a finished run (it holds the ``/summary`` that
    ``log_run`` writes last); a run killed before its end leaves a readable file without."""
    from rerun.chunk import RrdReader

    return any(c.entity_path == "/summary" for c in RrdReader(str(path)).stream())


def _diagnostic_groups(traj: Trajectory) -> dict[str, list[str]]:
    """Diagnostics named ``V…`` (guiding functions, Lyapunov function) and the others."""
    return traj.diagnostic_groups()


def _slice(traj: Trajectory, lo: int, hi: int) -> Trajectory:
    return Trajectory(
        system=traj.system, backend=traj.backend, t=traj.t[lo:hi], x=traj.x[lo:hi],
        u=traj.u[lo:hi], phase=traj.phase[lo:hi],
        diagnostics={k: v[lo:hi] for k, v in traj.diagnostics.items()},
        channels={k: v[lo:hi] for k, v in traj.channels.items()},
        status=traj.status, reason=traj.reason,
    )


def _summary_markdown(s: dict) -> str:
    lines = [f"# {s['system']} / {s['controller']} on {s['env']} ({s['case']})", "",
             f"**{s['status']}** — {s['reason']}", "", "| metric | value |", "|---|---|"]
    for key in ("final_error", "t_converged", "n_switches", "cusps", "path_length", "effort",
                "max_slip", "slip_rms", "interception_error_max", "sim_time", "wall_time"):
        lines.append(f"| {key} | {s[key]} |")
    lines += ["", f"x0 = {s['x0']}", "", f"final state = {s['final_state']}"]
    return "\n".join(lines)

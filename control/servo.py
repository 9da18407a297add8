"""3D pose visual servoing of a CDPR with sagging cables (Dallej et al. §IV-V), simulated.

One sample of the loop (period ``T``), in the base frame ``b`` (= the paper's ``F_f``; the
pattern frame ``m`` is taken at the platform frame ``e``, so ``^m T_e = I``):

1. the plant (:class:`control.plant.CatenaryPlant`) is at a quasi-static equilibrium; the
   "cameras" measure its pose and the tangents at the ``A_i``, the force sensors the winch-end
   tensions, with the paper's noise (:class:`Noise`, a new draw at every sample);
2. ``s = (s_t, theta u)`` from the measured pose (:func:`control.poses.pose_error`);
3. ``^m tau_m = -lambda L_s^+ s`` (eq 36, ``L_s`` of eq 35), ``^b tau_e = D_t ^m tau_m`` with
   ``D_t = diag(R, R)``;
4. ``q' = (1 / r_c) D_a ^b tau_e`` (eqs 10, 37); ``D_a`` from the measured pose, tangents and
   tensions (:func:`control.kinematics.instantaneous_ik`; the ``"straight"`` controller uses the
   chord rows ``D_L`` of the massless model instead); held over the period (zero-order hold);
5. the winches turn by ``T q'``: the unstrained lengths change by ``r_c T q'``, and the plant
   settles (Newton from the previous equilibrium).

Settings are data (:class:`ServoSettings`, :class:`Noise`); randomness comes only from the
``numpy.random.Generator`` passed in.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from certify.wfw import WFWClassifier, rotation_enclosure, wrench_box_vertices
from intervalcdpr import interval as ia
from intervalcdpr.paver import PavingVerdict
from intervalcdpr.errors import InputError
from intervalcdpr.robot import Robot

from .kinematics import LOAD_MODELS, CableRobotData, horizontal_forces_from_tangents, instantaneous_ik
from .plant import CatenaryPlant, PlantState
from .poses import interaction_matrix, pose_error, rotation_exp, rotation_log, rotation_zyx, zyx_angles

__all__ = ["CONTROLLER_MODELS", "Noise", "ServoSettings", "ServoRun", "simulate_servo", "final_error_statistics",
           "TrajectoryBox", "trajectory_feasibility", "load_wrench_vertices", "PAPER_TABLE_III",
           "PAPER_START", "PAPER_DESIRED", "NO_NOISE"]

#: the controller's cable model: Dallej's parabolic D_a, or massless cables (chords)
CONTROLLER_MODELS = ("parabolic", "straight")
#: the paper's initial and desired poses (§V), ``(position m, angles deg)`` in the robot file's frame: the
#: paper's base frame is at the platform's home pose, which is (0, 0, 2) m in cogiro.toml
PAPER_START = ((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))
PAPER_DESIRED = ((2.0, 1.0, 3.0), (0.0, 10.0, 20.0))
#: Dallej et al. Table III (final errors over noisy runs): mean, standard deviation
PAPER_TABLE_III = {"translation_mm": (8.2, 6.5), "orientation_deg": (0.051, 0.032)}


@dataclass(frozen=True)
class Noise:
    """Measurement noise, one draw per sample (Dallej §V). ``translation`` (m): each coordinate of the
    measured position is off by a uniform amount in ``[-translation, translation]``;
    ``rotation`` (degrees): each measured angle ``rx, ry, rz`` likewise; ``tangent`` (degrees):
    each measured tangent is turned about a uniformly random axis by a uniform angle in
    ``[0, tangent]``. Tensions are exact (the paper adds no noise to them)."""

    translation: float = 0.05
    rotation: float = 2.0
    tangent: float = 0.2

    def __post_init__(self):
        for name in ("translation", "rotation", "tangent"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise InputError(f"noise {name}: must be a number >= 0, got {v!r}")

    def measure(self, state: PlantState, rng: np.random.Generator):
        """``(position, R, tangents)`` as measured."""
        p = state.position + rng.uniform(-self.translation, self.translation, 3)
        ang = zyx_angles(state.R) + rng.uniform(-self.rotation, self.rotation, 3)
        R = rotation_zyx(ang)
        m = len(state.tangent_a)
        axes = rng.normal(size=(m, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        turns = np.radians(rng.uniform(0.0, self.tangent, m))
        t = np.array([rotation_exp(turns[i] * axes[i]) @ state.tangent_a[i] for i in range(m)])
        return p, R, t


NO_NOISE = Noise(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ServoSettings:
    """``gain`` lambda (1/s), ``period`` T (s), ``duration`` (s), ``drum_radius`` r_c (m; it scales the
    winch angles only), ``controller``: one of :data:`CONTROLLER_MODELS`, ``translation``: the
    pose error's translation part (``"current"``: the paper's ``^m t_m*``; ``"fixed"``: in the
    fixed frame), ``load``: the statics of ``D_a`` (:data:`control.kinematics.LOAD_MODELS`)."""

    gain: float = 0.6
    period: float = 0.1
    duration: float = 15.0
    drum_radius: float = 0.1
    controller: str = "parabolic"
    translation: str = "current"
    load: str = "paper"

    def __post_init__(self):
        for name in ("gain", "period", "duration", "drum_radius"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name}: must be a positive number, got {v!r}")
        if self.controller not in CONTROLLER_MODELS:
            raise InputError(f"controller: expected one of {', '.join(CONTROLLER_MODELS)}, got {self.controller!r}")
        if self.translation not in ("current", "fixed"):
            raise InputError(f"translation: expected 'current' or 'fixed', got {self.translation!r}")
        if self.load not in LOAD_MODELS:
            raise InputError(f"load: expected one of {', '.join(LOAD_MODELS)}, got {self.load!r}")
        if self.gain * self.period >= 1:
            raise InputError(f"gain x period: must be below 1 (the sampled loop overshoots), "
                             f"got {self.gain * self.period:g}")

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.period))


@dataclass
class ServoRun:
    """One simulated run. Arrays over the samples ``k = 0..K``: ``time`` (s); ``position`` (K+1, 3) m
    and ``angles`` (K+1, 3) degrees of the *true* platform pose; ``error`` (K+1, 6): the true pose
    error ``s`` (m, rad); ``lengths`` (K+1, m) unstrained; ``tension_a`` (K+1, m) N;
    ``final_translation`` (m) and ``final_rotation`` (degrees): ``|t - t*|`` and the angle of
    ``R^T R*`` at the last sample; ``completed``: the plant settled at every sample (otherwise the
    run stopped at the sample where it did not, and ``failure`` says why)."""

    time: np.ndarray
    position: np.ndarray
    angles: np.ndarray
    error: np.ndarray
    lengths: np.ndarray
    tension_a: np.ndarray
    final_translation: float
    final_rotation: float
    completed: bool
    failure: str | None = None
    settings: dict = field(default_factory=dict)


def simulate_servo(plant: CatenaryPlant, start: tuple, desired: tuple, settings: ServoSettings, noise: Noise,
                   rng: np.random.Generator) -> ServoRun:
    """Run the loop of the module docstring from the equilibrium near ``start`` toward ``desired``.

    ``start``, ``desired``: ``(position (3,) m, angles (3,) degrees)`` in the base frame.
    The controller's model is the plant's robot data (weights, anchors, load): only the cable
    model (parabolic or straight against the plant's elastic catenary) and the measurements differ.
    """
    data: CableRobotData = plant.data
    p_star = np.asarray(desired[0], float)
    R_star = rotation_zyx(desired[1])
    state = plant.start(np.asarray(start[0], float), rotation_zyx(start[1]))
    K = settings.steps
    rec = {k: [] for k in ("position", "angles", "error", "lengths", "tension_a")}

    def record(st):
        rec["position"].append(st.position)
        rec["angles"].append(zyx_angles(st.R))
        rec["error"].append(pose_error(st.position, st.R, p_star, R_star, settings.translation))
        rec["lengths"].append(st.lengths)
        rec["tension_a"].append(st.tension_a)

    record(state)
    q = state.lengths / settings.drum_radius
    failure = None
    for _ in range(K):
        p_m, R_m, t_m = noise.measure(state, rng)
        s = pose_error(p_m, R_m, p_star, R_star, settings.translation)
        tau_m = -settings.gain * np.linalg.pinv(interaction_matrix(s, R_m, settings.translation)) @ s
        tau_e = np.concatenate([R_m @ tau_m[:3], R_m @ tau_m[3:]])
        H = horizontal_forces_from_tangents(data, p_m, R_m, t_m, state.tension_a)
        model = instantaneous_ik(data, p_m, R_m, H, t_m, settings.load)
        D = model.D_a if settings.controller == "parabolic" else model.D_L
        q = q + settings.period * (D @ tau_e) / settings.drum_radius
        try:
            state = plant.settle(q * settings.drum_radius, state.position, state.R, state.Fx, state.Fz)
        except RuntimeError as exc:
            failure = str(exc)
            break
        record(state)
    arr = {k: np.array(v) for k, v in rec.items()}
    last_R = rotation_zyx(arr["angles"][-1])
    return ServoRun(settings.period * np.arange(len(arr["position"])), arr["position"], arr["angles"], arr["error"],
                    arr["lengths"], arr["tension_a"],
                    float(np.linalg.norm(arr["position"][-1] - p_star)),
                    float(np.degrees(np.linalg.norm(rotation_log(last_R.T @ R_star)))),
                    failure is None, failure, asdict(settings))


def final_error_statistics(runs: list[ServoRun]) -> dict:
    """Table III: mean and standard deviation (ddof 1) of the final translation error (mm) and
    orientation error (degrees) over the completed runs; ``runs`` and ``completed`` counts."""
    done = [r for r in runs if r.completed]
    t = np.array([1000.0 * r.final_translation for r in done])
    o = np.array([r.final_rotation for r in done])
    def stat(v):
        if not len(v):
            return (None, None)
        return (float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0)
    return {"translation_mm": stat(t), "orientation_deg": stat(o), "runs": len(runs), "completed": len(done)}


# ----------------------------------------------------------------------------
# certified tension feasibility along a trajectory
# ----------------------------------------------------------------------------

@dataclass(frozen=True)
class TrajectoryBox:
    """A pose box covering samples ``first..last`` of a trajectory: positions ``[lo, hi]`` (m),
    angles ``[angles_lo, angles_hi]`` (degrees), and the certified verdict of the parabolic WFW:
    ``"feasible"`` (every pose of the box admits tensions within the limits balancing the load),
    ``"infeasible"`` (none does) or ``"undecided"``."""

    first: int
    last: int
    lo: np.ndarray
    hi: np.ndarray
    angles_lo: np.ndarray
    angles_hi: np.ndarray
    verdict: str

    @property
    def volume(self) -> float:
        return float(np.prod(self.hi - self.lo))


def load_wrench_vertices(robot: Robot, angles_lo, angles_hi) -> np.ndarray:
    """Vertices of a box that contains the load's wrench about the platform point ``E`` for every
    rotation of the angle box: force ``f`` (the file's) and moment ``(R c) x f``, enclosed with
    the interval kernels (``R c`` over :func:`certify.wfw.rotation_enclosure`)."""
    f = np.array([float(v) for v in robot.force])
    c = np.array([float(v) for v in robot.point])
    Rlo, Rhi = rotation_enclosure(6, np.column_stack([angles_lo, angles_hi]))
    rc = [(0.0, 0.0)] * 3
    for i in range(3):
        lo, hi = np.zeros(1), np.zeros(1)
        for j in range(3):
            plo, phi = ia.mul(Rlo[i, j:j + 1], Rhi[i, j:j + 1], np.array([c[j]]), np.array([c[j]]))
            lo, hi = ia.add(lo, hi, plo, phi)
        rc[i] = (lo, hi)
    mom = []
    for i, j in ((1, 2), (2, 0), (0, 1)):            # (rc x f)_k = rc_i f_j - rc_j f_i
        a = ia.mul(*rc[i], np.array([f[j]]), np.array([f[j]]))
        b = ia.mul(*rc[j], np.array([f[i]]), np.array([f[i]]))
        mom.append(ia.sub(*a, *b))
    lo = np.concatenate([f, [m[0][0] for m in mom]])
    hi = np.concatenate([f, [m[1][0] for m in mom]])
    return wrench_box_vertices(lo, hi)


def trajectory_feasibility(robot: Robot, run: ServoRun, max_extent: float = 0.05, max_turn: float = 0.05,
                           margin: float = 0.001, angle_margin: float = 0.001, splits: int = 4) -> list[TrajectoryBox]:
    """Cover the trajectory's true poses with pose boxes and classify each with the certified
    parabolic WFW (:class:`certify.wfw.WFWClassifier`, ``cable_model="parabolic"``, the robot
    file's tension limits at the winch ends, an interval rotation) for the load's wrench box
    (:func:`load_wrench_vertices`).

    Each box is the hull of consecutive samples ``first..last``, grown while its position extent
    stays below ``max_extent`` m and its angle extent below ``max_turn`` degrees, then widened by
    ``margin`` m and ``angle_margin`` degrees: every sampled pose is in a box (the motion between
    two samples that do not share a box is not covered: at the start of the servo a sample
    period turns the platform by up to 2 degrees, and the classifier, whose mean-value form is
    in the position only, needs orientation boxes of a few hundredths of a degree on CoGiRo).
    An undecided box is bisected
    in position or orientation (:func:`_classify_split`, up to ``splits`` times) and reported as
    ``"feasible"`` if every piece is, ``"infeasible"`` if one piece is, ``"undecided"`` otherwise.
    """
    tmin = [float(c.tension[0]) for c in robot.cables]
    tmax = [float(c.tension[1]) for c in robot.cables]
    P, A = run.position, run.angles
    K = len(P)
    radius = float(np.max(np.linalg.norm(robot.platform_points(), axis=1)))

    def make_classifier(alo, ahi):
        return WFWClassifier(robot, tmin, tmax, load_wrench_vertices(robot, alo, ahi),
                             rotation=np.column_stack([alo, ahi]), cable_model="parabolic")
    out = []
    first = 0
    while first < K:
        last = first
        while (last + 1 < K and np.all(np.ptp(P[first:last + 2], 0) <= max_extent)
               and np.all(np.ptp(A[first:last + 2], 0) <= max_turn)):
            last += 1
        lo, hi = P[first:last + 1].min(0) - margin, P[first:last + 1].max(0) + margin
        alo, ahi = A[first:last + 1].min(0) - angle_margin, A[first:last + 1].max(0) + angle_margin
        out.append(TrajectoryBox(first, last, lo, hi, alo, ahi,
                                 _classify_split(make_classifier, lo, hi, alo, ahi, splits, radius)))
        first = last + 1
    return out


def _classify_split(make_classifier, lo, hi, alo, ahi, splits: int, radius: float) -> str:
    """The verdict of the pose box ``[lo, hi] x [alo, ahi]`` from pieces bisected up to ``splits``
    times: in position (widest axis) or in orientation (widest angle), whichever moves the cable
    anchors more (``radius`` m times the angle in radians against the position width).
    ``make_classifier(alo, ahi)``: the classifier of an orientation piece."""
    pieces = [(lo, hi, alo, ahi)]
    for level in range(splits + 1):
        nxt = []
        for plo, phi, qlo, qhi in pieces:
            v = int(make_classifier(qlo, qhi).classify(plo[None], phi[None])[0])
            if v == int(PavingVerdict.OUTER):
                return "infeasible"
            if v == int(PavingVerdict.INNER):
                continue
            if level == splits:
                return "undecided"
            wp, wa = phi - plo, radius * np.radians(qhi - qlo)
            if wp.max() >= wa.max():
                k = int(np.argmax(wp))
                mid = 0.5 * (plo[k] + phi[k])
                a, b = phi.copy(), plo.copy()
                a[k], b[k] = mid, mid
                nxt += [(plo, a, qlo, qhi), (b, phi, qlo, qhi)]
            else:
                k = int(np.argmax(wa))
                mid = 0.5 * (qlo[k] + qhi[k])
                a, b = qhi.copy(), qlo.copy()
                a[k], b[k] = mid, mid
                nxt += [(plo, phi, qlo, a), (plo, phi, b, qhi)]
        if not nxt:
            return "feasible"
        pieces = nxt
    return "undecided"

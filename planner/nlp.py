"""The optimal planner's NLP, written once: its shape, its named layouts, and its terms.

Each flat output is a Bezier curve of degree n in normalised time :math:`\\tau = t / T_f`:
:math:`z(t) = Z(t / T_f) = \\sum_k P_k B_{k,n}(\\tau)`. The NLP is

.. math::
    \\min_{x} \\; \\frac{1}{T_f} \\int_0^1 \\left(|Z'|^2 + w_\\omega \\Omega^2\\right) d\\tau
        + w_T T_f
    \\quad \\text{s.t. } |Z(\\tau_j) - c_i|^2 \\ge (R_i + m_i)^2, \\text{ limits, safeguards,}

which is :math:`\\int_0^{T_f} (v^2 + w_\\omega \\omega^2) dt + w_T T_f` after the change of
variable, with :math:`v = |Z'| / T_f` and :math:`\\omega = \\Omega / T_f`.

This module holds what every encoding of that NLP shares: the :class:`SolverShape` that
decides its structure, the :class:`DecisionLayout` of x and the :class:`ParameterLayout` of
the parameter vector p (everything about a problem that is a number), the control points as
an affine map of x (:func:`control_points`), the matrices of its terms, and the types that
a solve takes and returns (:class:`Nlp`, :class:`Multipliers`, :class:`SolveResult`). The
CasADi build that Ipopt solves is in :mod:`planner.optimal`; the numpy fast paths are
:mod:`planner.newton` and :mod:`planner.interior`. The tests check the numpy encoding
against the CasADi one term by term (value, gradient, Hessian) on random points.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from math import comb
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from planner import bezier

if TYPE_CHECKING:
    from planner.newton import BoundObjective
    from planner.optimal import CompiledSolver

FloatArray = NDArray[np.float64]

#: Normalised times next to each end where the robot must still move along the end heading.
EDGE_TIMES = np.array([1e-3, 1e-2, 3e-2])
#: Padded obstacle slot counts; a problem with k discs uses the smallest slot count >= k.
SLOT_SIZES: tuple[int, ...] = (0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
#: Gauss points per quadrature interval of the turn integral.
GAUSS_ORDER = 4


def slots_for(count: int) -> int:
    """Padded slot count for ``count`` discs."""
    for size in SLOT_SIZES:
        if size >= count:
            return size
    raise ValueError(f"at most {SLOT_SIZES[-1]} discs")


@dataclass(frozen=True)
class SolverShape:
    """Everything that decides the structure of the NLP; one compiled solver per shape.

    Attributes
    ----------
    degree : int
        Bezier degree n.
    slots : int
        Padded number of disc slots.
    constraint_samples : int
        Evenly spaced interior instants where the speed floor and limits are imposed.
    disc_samples : int
        Instants per disc slot where its clearance is imposed. Their normalised times are
        parameters: the planner places them where the curve comes near that disc.
    quadrature_intervals : int
        Gauss intervals of the cost.
    rest_start, rest_end : bool
        Whether the start or goal speed is zero.
    limits : tuple of bool
        Which of (v, omega, dv/dt, wheel speed) are bounded.
    warm : bool
        Whether Ipopt starts from given multipliers (warm_start_init_point).
    speed_floor : bool
        Whether the safeguards are imposed: the speed floor, and motion along the end headings
        next to each end. The planner solves without them first and adds them only if the
        solver's objective disagrees with the accurate cost of the curve, or the curve
        reverses.
    quadrature_grading : float
        Grading of the Gauss intervals towards the ends (:func:`planner.quadrature.gauss_rule`).
    pieces : int
        Bezier pieces of the flat outputs, joined C2 (:class:`PieceLayout`). With more than
        one, ``degree``, ``slots``, ``constraint_samples`` and ``quadrature_intervals`` are
        per piece.
    """

    degree: int
    slots: int
    constraint_samples: int
    disc_samples: int
    quadrature_intervals: int
    rest_start: bool
    rest_end: bool
    limits: tuple[bool, bool, bool, bool]
    warm: bool = False
    speed_floor: bool = True
    quadrature_grading: float = 0.9
    pieces: int = 1

    @property
    def decision(self) -> DecisionLayout:
        return DecisionLayout(self.degree, self.rest_start, self.rest_end)

    @property
    def piecewise(self) -> PieceLayout:
        return PieceLayout(self.degree, self.pieces, self.rest_start, self.rest_end)

    @property
    def parameters(self) -> ParameterLayout:
        """Slots of every piece, piece after piece (piece k owns slots k S .. k S + S - 1)."""
        return ParameterLayout(self.slots * self.pieces, self.disc_samples)


def has_fast_path(shape: SolverShape) -> bool:
    """Whether the numpy fast paths (:mod:`planner.newton`, :mod:`planner.interior`) solve
    this shape's NLPs first: one curve without safeguards, so that the only constraints are
    discs, limits and bounds (Newton takes those without discs or limits). Otherwise Ipopt
    solves every one."""
    return not shape.speed_floor and shape.pieces == 1


# --- layouts -------------------------------------------------------------------------------


@dataclass(frozen=True)
class DecisionLayout:
    """The decision vector x = [T_f, mu_0?, mu_f?, free control points...].

    T_f is the final time (s). :math:`\\mu_0` (m) is present when the start is at rest and
    sets :math:`P_2 = p_0 + \\mu_0 e_0`; likewise :math:`\\mu_f` at a goal at rest. The free
    control points :math:`P_i`, :math:`i \\in` :attr:`free_points`, follow as (x, y) pairs.
    """

    degree: int
    rest_start: bool
    rest_end: bool

    final_time: int = 0

    @property
    def mu_start(self) -> int | None:
        """Index of mu_0, or None when the start moves."""
        return 1 if self.rest_start else None

    @property
    def mu_goal(self) -> int | None:
        """Index of mu_f, or None when the goal moves."""
        return 1 + self.rest_start if self.rest_end else None

    @property
    def mu(self) -> range:
        """Indices of the rest-end parameters mu (bounded below by the speed floor)."""
        return range(1, 1 + self.rest_start + self.rest_end)

    @property
    def free_points(self) -> range:
        """Indices of the control points that are free decision variables."""
        return range(2 + self.rest_start, self.degree - 1 - self.rest_end)

    def point(self, index: int) -> slice:
        """Where free control point ``index`` (an element of :attr:`free_points`) sits in x."""
        first = 1 + self.rest_start + self.rest_end + 2 * (index - self.free_points.start)
        return slice(first, first + 2)

    @property
    def size(self) -> int:
        return 1 + self.rest_start + self.rest_end + 2 * len(self.free_points)


@dataclass(frozen=True)
class PieceLayout:
    """The decision vector of a plan of K Bezier pieces joined C2.

    x = [T_0..T_{K-1}, mu_0?, mu_f?, joins..., free points...]: the pieces' durations (s),
    the rest-end parameters as in :class:`DecisionLayout`, then at each of the K - 1 joins
    the flat output's position J (m), velocity V (m/s) and acceleration A (m/s^2), then
    each piece's free control points as (x, y) pairs. The three control points next to a
    join follow from its state and the piece's duration T, so every join is C2 by
    construction:

    .. math:: P_0 = J,\\; P_1 = J + T V / n,\\; P_2 = J + 2 T V / n + T^2 A / (n (n - 1)),

    and mirrored at a piece's end (:math:`P_n = J`, :math:`P_{n-1} = J - T V / n`, ...).
    """

    degree: int
    pieces: int
    rest_start: bool
    rest_end: bool

    @property
    def durations(self) -> range:
        return range(self.pieces)

    @property
    def mu_start(self) -> int | None:
        return self.pieces if self.rest_start else None

    @property
    def mu_goal(self) -> int | None:
        return self.pieces + self.rest_start if self.rest_end else None

    @property
    def mu(self) -> range:
        return range(self.pieces, self.pieces + self.rest_start + self.rest_end)

    def join(self, index: int) -> tuple[slice, slice, slice]:
        """Where join ``index`` (0 .. K - 2) keeps J, V and A in x."""
        first = self.pieces + self.rest_start + self.rest_end + 6 * index
        return slice(first, first + 2), slice(first + 2, first + 4), slice(first + 4, first + 6)

    def free_points(self, piece: int) -> range:
        """Indices of piece ``piece``'s control points that are free decision variables: all
        but the three at each end (two at a moving end of the plan, whose P_2 is free)."""
        first = 2 if piece == 0 and not self.rest_start else 3
        last = self.degree - (2 if piece == self.pieces - 1 and not self.rest_end else 3)
        return range(first, last + 1)

    def point(self, piece: int, index: int) -> slice:
        """Where free control point ``index`` of piece ``piece`` sits in x."""
        first = self.pieces + self.rest_start + self.rest_end + 6 * (self.pieces - 1)
        for k in range(piece):
            first += 2 * len(self.free_points(k))
        first += 2 * (index - self.free_points(piece).start)
        return slice(first, first + 2)

    @property
    def size(self) -> int:
        last = self.pieces - 1
        return self.point(last, self.free_points(last).stop).start


#: The problem-wide parameters in the order they sit in p, with their lengths:
#: start and goal positions (m), end headings as unit vectors, end speeds (m/s), the weights
#: w_omega and w_T, the speed floor's scale w_min (m), the limits (1.0 where inactive),
#: half the track width (m), and the shifts of the speed rows at the two ends (tau).
PROBLEM_PARAMETERS: tuple[tuple[str, int], ...] = (
    ("start", 2),
    ("goal", 2),
    ("e_start", 2),
    ("e_goal", 2),
    ("v_start", 1),
    ("v_goal", 1),
    ("w_omega", 1),
    ("w_time", 1),
    ("w_min", 1),
    ("v_max", 1),
    ("omega_max", 1),
    ("a_max", 1),
    ("wheel_speed_max", 1),
    ("half_track", 1),
    # How far inside the curve (tau) the speed row stands at the start and at the goal
    # (planner.limit_rows.shift_speed_rows): 0 but for a moving end at the bound.
    ("speed_shift_start", 1),
    ("speed_shift_goal", 1),
)
_OFFSETS: dict[str, tuple[int, int]] = {}
_at = 0
for _name, _length in PROBLEM_PARAMETERS:
    _OFFSETS[_name] = (_at, _length)
    _at += _length
#: Parameters before the disc slots.
PROBLEM_PARAMETER_SIZE = _at
#: Per disc slot: centre (2, m), radius with robot radius and margin (m), a 0/1 flag that
#: switches the slot on, then the slot's ``disc_samples`` normalised sample times.
_SLOT_HEAD = 4


@dataclass(frozen=True)
class ParameterLayout:
    """The parameter vector p by name: :data:`PROBLEM_PARAMETERS`, then the disc slots.

    Works on numpy arrays and on CasADi symbols alike: a field of length 1 reads as a scalar.
    """

    slots: int
    disc_samples: int

    @property
    def slot_size(self) -> int:
        """Parameters per disc slot: centre, radius with margin, 0/1 flag, sample times."""
        return _SLOT_HEAD + self.disc_samples

    @property
    def size(self) -> int:
        return PROBLEM_PARAMETER_SIZE + self.slot_size * self.slots

    @staticmethod
    def index(name: str) -> int | slice:
        """Where field ``name`` of :data:`PROBLEM_PARAMETERS` sits: an index if it is one
        number, a slice otherwise."""
        first, length = _OFFSETS[name]
        return first if length == 1 else slice(first, first + length)

    def get(self, p: Any, name: str) -> Any:
        """Field ``name`` of :data:`PROBLEM_PARAMETERS` in ``p``."""
        return p[self.index(name)]

    def slot(self, p: Any, index: int) -> tuple[Any, Any, Any, Any, Any]:
        """Slot ``index`` of ``p``: centre x, centre y, radius, active flag, sample times."""
        first = PROBLEM_PARAMETER_SIZE + self.slot_size * index
        cx, cy, radius, active = (p[first + k] for k in range(_SLOT_HEAD))
        return cx, cy, radius, active, p[first + _SLOT_HEAD : first + self.slot_size]

    def slot_table(self, p: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """All disc slots of a numeric parameter vector.

        Returns
        -------
        centres : ndarray, shape (slots, 2)
            Disc centres, m.
        radii : ndarray, shape (slots,)
            Radii with robot radius and margin, m.
        active : ndarray of bool, shape (slots,)
            Whether each slot holds a disc.
        times : ndarray, shape (slots, disc_samples)
            Normalised instants where each slot's clearance is imposed.
        """
        table = np.asarray(p[PROBLEM_PARAMETER_SIZE:], dtype=float)
        table = table.reshape(self.slots, self.slot_size)
        return table[:, 0:2], table[:, 2], table[:, 3] > 0.5, table[:, _SLOT_HEAD:]

    def pack(
        self, problem: FloatArray, centres: FloatArray, radii: FloatArray, times: FloatArray
    ) -> FloatArray:
        """p from the problem-wide part (:func:`problem_parameters`) and the discs:
        ``centres`` (M, 2) in m, ``radii`` (M,) with robot radius and margins in m, and
        sample ``times`` (M, disc_samples). Slots past the M discs are switched off."""
        p = np.empty(self.size)
        p[:PROBLEM_PARAMETER_SIZE] = problem
        table = p[PROBLEM_PARAMETER_SIZE:].reshape(self.slots, self.slot_size)
        count = len(radii)
        table[:count, 0:2] = centres
        table[:count, 2] = radii
        table[:count, 3] = 1.0
        table[:count, _SLOT_HEAD:] = times
        table[count:, 0:_SLOT_HEAD] = 0.0
        table[count:, _SLOT_HEAD:] = np.linspace(0.0, 1.0, self.disc_samples)
        return p


def problem_parameters(values: Mapping[str, Any]) -> FloatArray:
    """The problem-wide part of p from every name of :data:`PROBLEM_PARAMETERS`."""
    p = np.empty(PROBLEM_PARAMETER_SIZE)
    for name, (first, length) in _OFFSETS.items():
        p[first : first + length] = values[name]
    return p


# --- terms ---------------------------------------------------------------------------------


def decision_size(shape: SolverShape) -> int:
    """Length of the decision vector (:class:`DecisionLayout`)."""
    return shape.decision.size


def control_points(shape: SolverShape, decision: Any, p: Any) -> list[Any]:
    """Control points P_0..P_n (each a 2-vector) from the decision vector and parameters.

    Works on numpy arrays and on CasADi symbols alike; only the problem-wide part of ``p``
    is read (:func:`problem_parameters` suffices). A numpy ``decision`` may also hold one
    decision vector per column; each point is then a (2, columns) array. The end conditions
    are built in:

    .. math:: P_0 = p_0,\\; P_1 = p_0 + T_f v_0 e_0 / n,\\; P_n = p_f,\\;
              P_{n-1} = p_f - T_f v_f e_f / n,

    and at a rest end :math:`P_2 = p_0 + \\mu_0 e_0` (:math:`P_{n-2} = p_f - \\mu_f e_f`).
    """
    layout, params = shape.decision, shape.parameters
    start, goal = params.get(p, "start"), params.get(p, "goal")
    e_start, e_goal = params.get(p, "e_start"), params.get(p, "e_goal")
    if isinstance(decision, np.ndarray) and decision.ndim == 2:  # one x per column
        start, goal, e_start, e_goal = (v[:, None] for v in (start, goal, e_start, e_goal))
    n = shape.degree
    final_time = decision[layout.final_time]
    pts: list[Any] = [None] * (n + 1)
    pts[0] = start
    pts[1] = start + final_time * params.get(p, "v_start") * e_start / n
    pts[n] = goal
    pts[n - 1] = goal - final_time * params.get(p, "v_goal") * e_goal / n
    if layout.mu_start is not None:
        pts[2] = start + decision[layout.mu_start] * e_start
    if layout.mu_goal is not None:
        pts[n - 2] = goal - decision[layout.mu_goal] * e_goal
    for i in layout.free_points:
        pts[i] = decision[layout.point(i)]
    return pts


def piece_points(shape: SolverShape, decision: Any, p: Any) -> list[list[Any]]:
    """Control points of every piece (:class:`PieceLayout`): K lists of n + 1 2-vectors.

    Works on numpy arrays and on CasADi symbols alike; a numpy ``decision`` may also hold one
    decision vector per column, as in :func:`control_points`. The plan's ends are built in
    as in :func:`control_points`, each in its end piece's own duration.
    """
    layout, params = shape.piecewise, shape.parameters
    n = shape.degree
    start, goal = params.get(p, "start"), params.get(p, "goal")
    e_start, e_goal = params.get(p, "e_start"), params.get(p, "e_goal")
    if isinstance(decision, np.ndarray) and decision.ndim == 2:  # one x per column
        start, goal, e_start, e_goal = (v[:, None] for v in (start, goal, e_start, e_goal))
    pieces: list[list[Any]] = []
    for k in layout.durations:
        duration = decision[k]
        pts: list[Any] = [None] * (n + 1)
        if k == 0:
            pts[0] = start
            pts[1] = start + duration * params.get(p, "v_start") * e_start / n
            if layout.mu_start is not None:
                pts[2] = start + decision[layout.mu_start] * e_start
        else:
            pts[0], pts[1], pts[2] = _join_points(decision, layout.join(k - 1), duration, n, 1)
        if k == layout.pieces - 1:
            pts[n] = goal
            pts[n - 1] = goal - duration * params.get(p, "v_goal") * e_goal / n
            if layout.mu_goal is not None:
                pts[n - 2] = goal - decision[layout.mu_goal] * e_goal
        else:
            pts[n], pts[n - 1], pts[n - 2] = _join_points(decision, layout.join(k), duration, n, -1)
        for i in layout.free_points(k):
            pts[i] = decision[layout.point(k, i)]
        pieces.append(pts)
    return pieces


def _join_points(
    decision: Any, where: tuple[slice, slice, slice], duration: Any, n: int, side: int
) -> tuple[Any, Any, Any]:
    """The three control points next to a join, from its state (J, V, A) and the piece's
    duration: ``side`` 1 where the piece begins there, -1 where it ends."""
    position, velocity, accel = (decision[s] for s in where)
    step = side * duration * velocity / n
    bend = duration**2 * accel / (n * (n - 1))
    return position, position + step, position + 2 * step + bend


def reduced_hodograph_matrix(shape: SolverShape) -> FloatArray:
    """Map from control points P (n + 1) to those of W, where Z' = s W.

    .. math:: W_j = Q_{j + r_0} \\binom{m}{j + r_0} / \\binom{m - r_0 - r_1}{j},
              \\quad Q = D P, \\; m = n - 1,

    which follows from :math:`B_{k,m} = \\binom{m}{k} / \\binom{m - r_0 - r_1}{k - r_0}\\,
    s\\, B_{k - r_0, m - r_0 - r_1}`.
    """
    return hodograph_matrix(shape.degree, shape.rest_start, shape.rest_end)


def hodograph_matrix(n: int, rest_start: bool, rest_end: bool) -> FloatArray:
    """:func:`reduced_hodograph_matrix` of a degree-n curve with the given rest ends."""
    m = n - 1
    r0, r1 = int(rest_start), int(rest_end)
    q = bezier.derivative_matrix(n)
    rows = []
    for j in range(m - r0 - r1 + 1):
        rows.append(q[j + r0] * comb(m, j + r0) / comb(m - r0 - r1, j))
    return np.array(rows)


def hodograph_bases(shape: SolverShape, tau: FloatArray) -> tuple[FloatArray, FloatArray]:
    """W and W' (Z' = s W, :func:`reduced_hodograph_matrix`) at normalised times ``tau``
    from the control points P: two matrices of shape (len(tau), n + 1)."""
    reduced = reduced_hodograph_matrix(shape)  # W control points = reduced @ P
    w_deg = reduced.shape[0] - 1
    w_basis = bezier.basis_matrix(w_deg, tau) @ reduced
    if w_deg > 0:
        dw_basis = bezier.basis_matrix(w_deg - 1, tau) @ bezier.derivative_matrix(w_deg) @ reduced
    else:
        dw_basis = np.zeros_like(w_basis)
    return w_basis, dw_basis


def sample_times(shape: SolverShape) -> FloatArray:
    """Interior constraint instants tau_j = j / (N + 1), j = 1..N."""
    count = shape.constraint_samples
    return np.arange(1, count + 1) / (count + 1)


def piece_alone(shape: SolverShape, piece: int) -> SolverShape:
    """The shape of one piece of a plan of pieces as one curve: at rest at an end only where
    that end is the plan's own (a join never rests)."""
    return replace(
        shape,
        rest_start=piece == 0 and shape.rest_start,
        rest_end=piece == shape.pieces - 1 and shape.rest_end,
    )


def floor_times(shape: SolverShape, piece: int) -> FloatArray:
    """The normalised times of a plan of pieces' speed floor on ``piece``: the samples, then
    each end of the piece that is a join, where a stop would be a cusp (the plan's own ends
    keep their given speeds)."""
    joins = ((0.0, piece > 0), (1.0, piece < shape.pieces - 1))
    return np.concatenate([sample_times(shape), [t for t, join in joins if join]])


# --- one problem's NLP and its solution ----------------------------------------------------


@dataclass(eq=False)
class Nlp:
    """The NLP of one problem: its shape's compiled encodings, parameters and bounds.

    Attributes
    ----------
    compiled : CompiledSolver
        The CasADi/Ipopt build of the shape, with the numpy model of its objective where
        the shape has fast paths (:func:`has_fast_path`).
    params : ndarray, shape (ParameterLayout.size,)
    lbx, ubx : ndarray, shape (DecisionLayout.size,)
        Bounds on x (T_f in s, mu in m; infinite where unbounded).
    lbg, ubg : ndarray, shape (rows,), optional
        Bounds on the constraint rows where they are not g(x) >= 0 (a plan of pieces bounds
        its final time, the sum of the durations, in its last row).
    """

    compiled: CompiledSolver
    params: FloatArray
    lbx: FloatArray
    ubx: FloatArray
    lbg: FloatArray | None = None
    ubg: FloatArray | None = None

    @property
    def shape(self) -> SolverShape:
        return self.compiled.shape

    @property
    def constraint_count(self) -> int:
        """Rows of the constraint vector g(x) >= 0."""
        return self.compiled.constraint_count

    @cached_property
    def objective(self) -> BoundObjective:
        """f with its exact gradient and Hessian in numpy (fast-path shapes only)."""
        if self.compiled.newton is None:
            raise ValueError("this shape has no numpy model: it has limits or safeguards")
        return self.compiled.newton.bind(self.params)


@dataclass(frozen=True)
class Multipliers:
    """Lagrange multipliers in CasADi's sign convention (negative at an active lower bound).

    Attributes
    ----------
    bounds : ndarray, shape (DecisionLayout.size,)
        Of the bounds on x (``lam_x``).
    constraints : ndarray, shape (rows,)
        Of the constraint rows g(x) >= 0 (``lam_g``).
    """

    bounds: FloatArray
    constraints: FloatArray


@dataclass(frozen=True)
class SolveResult:
    """What every solver returns (:mod:`planner.newton`, :mod:`planner.interior`, Ipopt).

    Attributes
    ----------
    x : ndarray
        Last iterate: the solution if ``converged``, the start if the solver broke down.
    f : float
        Objective at ``x``; NaN where the solver gave none.
    multipliers : Multipliers
        At ``x``, for a later warm start.
    iterations : int
        Iterations of this solve.
    status : str
        The solver's word: Ipopt's ``return_status``, :data:`planner.result.NEWTON_CONVERGED`
        or :data:`planner.result.INTERIOR_CONVERGED` on convergence, otherwise the fast
        path's reason for stopping (``iterations``, ``bound``, ``line_search``, ...).
    converged : bool
        Whether the solver reports success.
    """

    x: FloatArray
    f: float
    multipliers: Multipliers
    iterations: int
    status: str
    converged: bool

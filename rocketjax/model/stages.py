"""A staged vehicle's thrust, mass and drag as pieces in time, and the events between them.

The stack (``rocketjax.model.stack.Stack``: stages bottom first, then the payload) flies a
schedule: stage i ignites at ign_i = (the previous stage's separation, 0 for stage 1) +
ignition_delay_s, burns out at bo_i = ign_i + its burn time, separates at sep_i = bo_i +
separation_delay_s (the last stage only when it separates). Between those times, and between the
points of a thrust curve, every quantity of the vehicle is a polynomial in time, so the flight
is a sequence of pieces whose constants are computed once per flight (``stack_pieces``):

* thrust F(t) = a0 + a1 (t - t_j), linear: (a) k mdot s c, constant; (b)/(c) a curve's k s F(s
  tau), tau = t - ign (``thrust_scale`` s, ``isp_scale`` k), linear between its points;
* mass m(t) = b0 + b1 (t - t_j) + b2 (t - t_j)^2: (a) the constant mass flow mdot s; (b)/(c) the
  mass flow s F(s tau) m_prop / I (I the curve's impulse), so the flown propellant burns
  exactly; at a separation the mass drops by the stage's dry mass (no propellant is left);
* drag: the lowest remaining stage's cd (x its cd(Mach) table) x its cd_scale x the global
  cd_scale and its reference area; after the last separation the payload's;
* the pressure term (p_ref - p) A_e of the burning stage (``nozzle_exit_area_m2`` A_e > 0):
  the thrust delivered is max(F + (p_ref - p) A_e, 0), p = rho R T of the active atmosphere.

The events (``rocketjax.model.events``) are TIME events: the schedule's times (a jump of the
acceleration) and the thrust curves' interior points (a kink). Static: the number of stages,
their thrust forms, the curves' point counts.
"""

import contextlib
from typing import NamedTuple

import jax.numpy as jnp

from rocketjax.model.stack import Stack


class StackPieces(NamedTuple):
    """The vehicle's pieces in time (P pieces, P - 1 breaks). Piece j holds for breaks[j - 1]
    <= t < breaks[j] (piece 0 before the first break, the last after the last)."""

    breaks: jnp.ndarray  # (P - 1,) nondecreasing [s]
    schedule: jnp.ndarray  # (B,) the schedule's breaks (ignitions, burnouts, separations) [s]
    curve: jnp.ndarray  # (C,) the curves' interior points [s] (C may be 0)
    consts: jnp.ndarray  # (len(CONSTS), P) the pieces' constants, a row per name of CONSTS
    burning: tuple  # (P,) static bools: thrust on in the piece
    stage: tuple  # (P,) static ints: the lowest stage's index (S: the payload alone)
    last_burnout_s: jnp.ndarray  # () the last stage's burnout [s]
    burnout_s: jnp.ndarray = None  # (S,) each stage's burnout [s]
    separation_s: jnp.ndarray = None  # (B,) each separating stage's separation, bottom first [s]


# The constants of a piece (``StackPieces.consts`` rows): its time origin t0 [s]; thrust
# a0 + a1 (t - t0) [N, N/s]; mass b0 + b1 (t - t0) + b2 (t - t0)^2 [kg, kg/s, kg/s^2]; A_e and
# p_ref A_e while burning, else 0 [m^2, N]; 0.5 cd A x the scales (0.5 A x the scales with a
# table) [m^2]; the burning stage's ignition and burn time (the powered grid; 0 outside a burn)
# [s]; the lowest stage's index (S: the payload alone).
CONSTS = ("t0", "a0", "a1", "b0", "b1", "b2", "ae", "pa", "half", "bs", "bt", "stage", "next_s",
          "next_c", "after")
# (next_s, next_c: the next schedule time and the next curve point after the piece's start, +inf
# where there is none: the TIME events' levels, one gather per step with the rest; the earlier
# of the two is the piece's end. after: the piece at its end, the number of breaks at or before
# it, so that coincident breaks (a delay of 0, a curve's repeated points) are passed at once)


def _trapezoid(u, f):
    return 0.5 * jnp.sum((u[1:] - u[:-1]) * (f[1:] + f[:-1]))


def stack_pieces(st, model, cd_scale):
    """``StackPieces`` of a ``Stack`` ``st`` under the static ``ModelConfig`` ``model`` and the
    global ``cd_scale``."""
    n = st.dry_mass_kg.shape[-1]
    forms = tuple(model.stage_thrust) or ("constant",) * n
    seps = tuple(i < n - 1 or model.last_stage_separates for i in range(n))
    dtype = jnp.result_type(st.dry_mass_kg, float)
    zero = jnp.zeros((), dtype)
    # the stack's mass with stages i.. (and the payload)
    above = [st.payload_mass_kg + zero]
    for i in range(n - 1, -1, -1):
        above.insert(0, above[0] + st.dry_mass_kg[i] + st.propellant_mass_kg[i])
    half = [0.5 * st.cd[i] * st.cd_scale[i] * cd_scale * st.reference_area_m2[i]
            for i in range(n)]
    half.append(0.5 * st.payload_cd * cd_scale * st.payload_reference_area_m2 + zero)

    breaks, kinds = [], []
    p = {k: [] for k in CONSTS}
    burning, stage = [], []

    def piece(t0, i, burn, a0=zero, a1=zero, b0=None, b1=zero, b2=zero, bs=zero, bt=zero,
              ae=zero, pa=zero):
        for k, v in (("t0", t0), ("a0", a0), ("a1", a1), ("b0", b0), ("b1", b1), ("b2", b2),
                     ("ae", ae), ("pa", pa), ("bs", bs), ("bt", bt)):
            p[k].append(v + zero)
        burning.append(burn)
        stage.append(i)

    piece(zero, 0, False, b0=above[0])  # before the first ignition
    t_sep = zero
    bo = zero
    burnouts, separations = [], []
    for i in range(n):
        ign = t_sep + st.ignition_delay_s[i]
        breaks.append(ign)
        kinds.append("schedule")
        s, k = st.thrust_scale[i], st.isp_scale[i]
        ae = st.nozzle_exit_area_m2[i] if model.pressure_thrust else zero
        pa = st.reference_pressure_pa[i] * ae if model.pressure_thrust else zero
        if forms[i] == "curve":
            u, f = st.thrust_time_s[i], st.thrust_n[i]
            impulse = _trapezoid(u, f)
            per = st.propellant_mass_kg[i] / impulse  # kg per N s
            burn = u[-1] / s
            cum = zero
            for j in range(u.shape[-1] - 1):
                w = u[j + 1] - u[j]
                slope = jnp.where(w > 0, (f[j + 1] - f[j]) / jnp.where(w > 0, w, 1.0), 0.0)
                tj = ign + u[j] / s
                if j > 0:
                    breaks.append(tj)
                    kinds.append("curve")
                piece(tj, i, True, a0=k * s * f[j], a1=k * s * s * slope,
                      b0=above[i] - per * cum, b1=-per * f[j] * s, b2=-0.5 * per * slope * s * s,
                      bs=ign, bt=burn, ae=ae, pa=pa)
                cum = cum + 0.5 * w * (f[j] + f[j + 1])
        else:
            mdot = st.mass_flow_kgps[i] * s
            burn = st.propellant_mass_kg[i] / mdot
            piece(ign, i, True, a0=k * mdot * st.exhaust_velocity_mps[i], b0=above[i], b1=-mdot,
                  bs=ign, bt=burn, ae=ae, pa=pa)
        bo = ign + burn
        burnouts.append(bo)
        breaks.append(bo)
        kinds.append("schedule")
        piece(bo, i, False, b0=above[i] - st.propellant_mass_kg[i])
        if seps[i]:
            t_sep = bo + st.separation_delay_s[i]
            separations.append(t_sep)
            breaks.append(t_sep)
            kinds.append("schedule")
            piece(t_sep, i + 1, False, b0=above[i + 1])
    p["half"] = [half[i] for i in stage]
    p["stage"] = [zero + i for i in stage]
    # the breaks are nondecreasing: the piece at break j's time is the one after the last break
    # at that time (the last two pieces: the last)
    nb = len(breaks)
    after = [zero + nb] * min(nb + 1, 2)
    for j in range(nb - 2, -1, -1):
        after.insert(0, jnp.where(breaks[j + 1] > breaks[j], zero + j + 1, after[0]))
    p["after"] = after
    # piece j starts at break j - 1 and ends at break j: its next break of each kind is the first
    # of that kind at index >= j
    inf = zero + jnp.inf
    for key, kind in (("next_s", "schedule"), ("next_c", "curve")):
        nxt, col = inf, []
        for j in range(len(breaks), -1, -1):
            if j < len(breaks) and kinds[j] == kind:
                nxt = breaks[j]
            col.insert(0, nxt)
        p[key] = col
    # a row per constant: a batch's table per flight is then (flights, constant, piece), and
    # each constant gathered at the flights' pieces is one contiguous vector (the rows of a
    # (flights, piece, constant) table were read with a stride in every use)
    consts = jnp.stack([jnp.stack(p[k]) for k in CONSTS])

    def stack(times):
        return jnp.stack(times) if times else jnp.zeros((0,), dtype)

    sched = stack([b for b, kd in zip(breaks, kinds) if kd == "schedule"])
    curve = stack([b for b, kd in zip(breaks, kinds) if kd == "curve"])
    return StackPieces(stack(breaks), sched, curve, consts, tuple(burning), tuple(stage), bo,
                       stack(burnouts), stack(separations))


# At most this many pieces are selected row by row (``constants_at``); more are gathered. A batch
# whose stage inputs are drawn has its own table per flight: the row-by-row select of a
# two-stage vehicle's 7 pieces then cost it twice the step time of the gather (XLA's fusions
# evaluate the select chain in each of its uses), while a shared table of a single stage's 3
# pieces selects faster than it gathers. A batch that draws stage inputs gathers every table
# (``gathered_pieces``): a single stage's step, its thrust scale drawn, 157 -> 143 ns (179 -> 143
# off a rail), where a shared table's select is 100 against the gather's 121.
UNROLL_PIECES = 4
_GATHERED = [False]


@contextlib.contextmanager
def gathered_pieces(on=True):
    """Within it, ``constants_at`` gathers every table's row (a trace-time choice: for a batch
    whose flights each have their own table, ``per_flight_tables``). The values are the same
    either way."""
    before = _GATHERED[0]
    _GATHERED[0] = bool(on)
    try:
        yield
    finally:
        _GATHERED[0] = before


# The parameter leaves that the pieces' constants are computed from: a batch that draws one of
# them has a table per flight.
TABLE_LEAVES = frozenset(
    ["stage_" + f for f in Stack._fields[:17]]  # the ``[[stage]]`` leaves (``stack_from_params``)
    + ["payload_mass_kg", "payload_cd", "payload_reference_area_m2", "cd_scale",
       "initial_mass_kg", "fuel_mass_kg", "cd", "reference_area_m2", "mass_flow_kgps",
       "exhaust_velocity_mps"])


def per_flight_tables(names):
    """Whether a batch that draws the leaves ``names`` has a piece table per flight."""
    return any(n in TABLE_LEAVES for n in names)


def piece_at(t, sp):
    """The piece index at time ``t`` (int32): the number of breaks <= t."""
    return jnp.sum(jnp.asarray(t >= sp.breaks, jnp.int32), dtype=jnp.int32)


def next_piece(j, t, sp):
    """The piece at time ``t`` from the piece ``j`` at an earlier time, where no more than one
    break time lies between the two (a step ends on the next break: the TIME events): the piece
    at the end of ``j`` once ``t`` has reached it, else ``j``."""
    c = constants_at(None, sp, j)
    end = jnp.minimum(c["next_s"], c["next_c"])
    return jnp.where(t >= end, c["after"].astype(jnp.int32), j)


def next_after(t, times):
    """The first of ``times`` after ``t`` (+inf after the last), and the last at or before it."""
    if times.shape[-1] == 0:
        return -jnp.inf, jnp.inf
    return (jnp.max(jnp.where(times <= t, times, -jnp.inf)),
            jnp.min(jnp.where(times > t, times, jnp.inf)))


def constants_at(t, sp, j=None):
    """The constants of the piece at time ``t`` (or of the piece ``j``, int32, where given):
    name -> value (``CONSTS``), one row gathered."""
    j = piece_at(t, sp) if j is None else j
    k = sp.consts
    n = k.shape[1]
    if n <= UNROLL_PIECES and not _GATHERED[0]:
        row = k[:, 0]
        for r in range(1, n):
            row = jnp.where(j == r, k[:, r], row)
        return dict(zip(CONSTS, (row[i] for i in range(len(CONSTS)))))
    jj = jnp.clip(j, 0, n - 1)
    return {name: k[i][jj] for i, name in enumerate(CONSTS)}


def aero_rows(st, model):
    """The stack's cd(Mach) tables as ramps, one row per stage and a last row of ones for the
    payload: (nodes, cd, slope, width), each (S + 1, M) ((S + 1, M - 1) for slope and width),
    or None without tables."""
    mach, cd = st.aero_mach, st.aero_cd
    if mach.shape[-1] == 0:
        return None
    ones_row = jnp.concatenate([jnp.zeros((1, 1), mach.dtype),
                                jnp.full((1, mach.shape[-1] - 1), jnp.inf, mach.dtype)], axis=1)
    mach = jnp.concatenate([mach, ones_row], axis=0)
    cd = jnp.concatenate([cd, jnp.ones((1, cd.shape[-1]), cd.dtype)], axis=0)
    width = mach[:, 1:] - mach[:, :-1]
    slope = (cd[:, 1:] - cd[:, :-1]) / jnp.where(width > 0, width, 1.0)
    slope = jnp.where(jnp.isfinite(width), slope, 0.0)
    return mach, cd, slope, jnp.where(jnp.isfinite(width), width, 0.0)

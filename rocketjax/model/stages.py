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
    <= t < breaks[j] (piece 0 before the first break, the last after the last).

    A piece's constants (``CONSTS``, ``constants_at``) are those of its group (before the first
    ignition, a stage's burn, its coast after burnout, the stack after its separation: the
    schedule's intervals, ``groups``) combined with the piece's own point of its thrust curve
    (``shape``): the curves' points are a batch's shared values, while the groups hold
    everything that a dispersion draws (thrust scales, delays, masses, drag scales). A batch's
    table per flight is then (flights, len(GROUP), groups), a few hundred bytes per flight (a
    table of every piece's constants per flight was 7.5 kB for a two-stage dart, gathered from
    every step)."""

    breaks: jnp.ndarray  # (P - 1,) nondecreasing [s]
    schedule: jnp.ndarray  # (B,) the schedule's breaks (ignitions, burnouts, separations) [s]
    curve: jnp.ndarray  # (C,) the curves' interior points [s] (C may be 0)
    shape: jnp.ndarray  # (len(SHAPE), P) each piece's point of its curve, a row per name
    groups: jnp.ndarray  # (len(GROUP), G) each group's constants, a row per name
    after: jnp.ndarray  # (P,) the piece at each piece's end (see CONSTS)
    group: tuple  # (P,) static ints: each piece's group
    burning: tuple  # (P,) static bools: thrust on in the piece
    stage: tuple  # (P,) static ints: the lowest stage's index (S: the payload alone)
    last_burnout_s: jnp.ndarray  # () the last stage's burnout [s]
    burnout_s: jnp.ndarray = None  # (S,) each stage's burnout [s]
    separation_s: jnp.ndarray = None  # (B,) each separating stage's separation, bottom first [s]


# The constants of a piece (``constants_at``): its time origin t0 [s]; thrust a0 + a1 (t - t0)
# [N, N/s]; mass b0 + b1 (t - t0) + b2 (t - t0)^2 [kg, kg/s, kg/s^2]; A_e and p_ref A_e while
# burning, else 0 [m^2, N]; 0.5 cd A x the scales (0.5 A x the scales with a table) [m^2]; the
# burning stage's ignition and burn time (the powered grid; 0 outside a burn) [s]; the lowest
# stage's index (S: the payload alone).
CONSTS = ("t0", "a0", "a1", "b0", "b1", "b2", "ae", "pa", "half", "bs", "bt", "stage", "next_s",
          "next_c", "after")
# (next_s, next_c: the next schedule time and the next curve point after the piece's start, +inf
# where there is none (next_c also where the next one lies beyond next_s: another stage's): the
# TIME events' levels; the earlier of the two is the piece's end. after: the piece at its end,
# the number of breaks at or before it, so that coincident breaks (a delay of 0, a curve's
# repeated points) are passed at once)

# A piece's point of its curve: the curve's time u from ignition, thrust f and slope there, the
# impulse before u, the next interior point's u (+inf after the last); (0, 1, 0, 0, inf) in a
# constant-thrust burn, (0, 0, 0, 0, inf) outside a burn.
SHAPE = ("u", "f", "slope", "cum", "u_next")
# A group's constants: its time origin T (the ignition in a burn) and time scale s (the thrust
# scale in a curve's burn, else 1), so that a piece's t0 = T + u / s; thrust a0 = A0 f, a1 = A1
# slope; mass b0 = B0 - PER cum, b1 = NPER f s, b2 = M2 slope s s; the rest as CONSTS; next_s
# the group's end.
GROUP = ("T", "s", "A0", "A1", "B0", "PER", "NPER", "M2", "ae", "pa", "half", "bs", "bt",
         "stage", "next_s")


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
    one, inf = zero + 1.0, zero + jnp.inf
    # the stack's mass with stages i.. (and the payload)
    above = [st.payload_mass_kg + zero]
    for i in range(n - 1, -1, -1):
        above.insert(0, above[0] + st.dry_mass_kg[i] + st.propellant_mass_kg[i])
    half = [0.5 * st.cd[i] * st.cd_scale[i] * cd_scale * st.reference_area_m2[i]
            for i in range(n)]
    half.append(0.5 * st.payload_cd * cd_scale * st.payload_reference_area_m2 + zero)

    breaks, kinds = [], []
    sh = {k: [] for k in SHAPE}
    gr = {k: [] for k in GROUP}
    burning, stage, group = [], [], []

    def start_group(T, i, s=one, A0=zero, A1=zero, B0=None, PER=zero, NPER=zero, M2=zero,
                    ae=zero, pa=zero, bs=zero, bt=zero):
        for k, v in (("T", T), ("s", s), ("A0", A0), ("A1", A1), ("B0", B0), ("PER", PER),
                     ("NPER", NPER), ("M2", M2), ("ae", ae), ("pa", pa), ("half", half[i]),
                     ("bs", bs), ("bt", bt), ("stage", zero + i)):
            gr[k].append(v + zero)

    def piece(i, burn, u=zero, f=zero, slope=zero, cum=zero, u_next=inf):
        for k, v in (("u", u), ("f", f), ("slope", slope), ("cum", cum), ("u_next", u_next)):
            sh[k].append(v + zero)
        burning.append(burn)
        stage.append(i)
        group.append(len(gr["T"]) - 1)

    start_group(zero, 0, B0=above[0])  # before the first ignition
    piece(0, False)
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
            start_group(ign, i, s=s, A0=k * s, A1=k * s * s, B0=above[i], PER=per, NPER=-per,
                        M2=-0.5 * per, ae=ae, pa=pa, bs=ign, bt=burn)
            cum = zero
            m = u.shape[-1]
            for j in range(m - 1):
                w = u[j + 1] - u[j]
                slope = jnp.where(w > 0, (f[j + 1] - f[j]) / jnp.where(w > 0, w, 1.0), 0.0)
                if j > 0:
                    breaks.append(ign + u[j] / s)
                    kinds.append("curve")
                piece(i, True, u=u[j], f=f[j], slope=slope, cum=cum,
                      u_next=u[j + 1] if j + 1 < m - 1 else inf)
                cum = cum + 0.5 * w * (f[j] + f[j + 1])
        else:
            mdot = st.mass_flow_kgps[i] * s
            burn = st.propellant_mass_kg[i] / mdot
            start_group(ign, i, A0=k * mdot * st.exhaust_velocity_mps[i], B0=above[i],
                        NPER=-mdot, ae=ae, pa=pa, bs=ign, bt=burn)
            piece(i, True, f=one)
        bo = ign + burn
        burnouts.append(bo)
        breaks.append(bo)
        kinds.append("schedule")
        start_group(bo, i, B0=above[i] - st.propellant_mass_kg[i])
        piece(i, False)
        if seps[i]:
            t_sep = bo + st.separation_delay_s[i]
            separations.append(t_sep)
            breaks.append(t_sep)
            kinds.append("schedule")
            start_group(t_sep, i + 1, B0=above[i + 1])
            piece(i + 1, False)
    # each group ends where the next one starts (the last one never)
    gr["next_s"] = gr["T"][1:] + [inf]
    # the breaks are nondecreasing: the piece at break j's time is the one after the last break
    # at that time (the last two pieces: the last)
    nb = len(breaks)
    after = [zero + nb] * min(nb + 1, 2)
    for j in range(nb - 2, -1, -1):
        after.insert(0, jnp.where(breaks[j + 1] > breaks[j], zero + j + 1, after[0]))

    def stack(times):
        return jnp.stack(times) if times else jnp.zeros((0,), dtype)

    sched = stack([b for b, kd in zip(breaks, kinds) if kd == "schedule"])
    curve = stack([b for b, kd in zip(breaks, kinds) if kd == "curve"])
    return StackPieces(stack(breaks), sched, curve,
                       jnp.stack([jnp.stack(sh[k]) for k in SHAPE]),
                       jnp.stack([jnp.stack(gr[k]) for k in GROUP]), jnp.stack(after),
                       tuple(group), tuple(burning), tuple(stage), bo, stack(burnouts),
                       stack(separations))


def one_piece(dtype, t0, mass, half, stage):
    """``StackPieces`` of a single unpowered piece from ``t0`` on: the mass ``mass``, drag
    ``half`` (0.5 cd A), the lowest stage ``stage``, no later break."""
    zero = jnp.zeros((), dtype)
    g = {k: zero for k in GROUP}
    g.update(T=t0 + zero, s=zero + 1.0, B0=mass + zero, half=half + zero, stage=stage + zero,
             next_s=zero + jnp.inf)
    sh = {k: zero for k in SHAPE}
    sh["u_next"] = zero + jnp.inf
    empty = jnp.zeros((0,), dtype)
    return StackPieces(empty, empty, empty, jnp.stack([sh[k] for k in SHAPE])[:, None],
                       jnp.stack([g[k] for k in GROUP])[:, None], zero[None], (0,), (False,),
                       (0,), zero, empty, empty)


# At most this many pieces are selected row by row (``constants_at``); more are gathered. A batch
# whose stage inputs are drawn has its own groups' table per flight: the row-by-row select of a
# two-stage vehicle's 7 pieces then cost it twice the step time of the gather (XLA's fusions
# evaluate the select chain in each of its uses), while a shared table of a single stage's 3
# pieces selects faster than it gathers. A batch that draws stage inputs gathers every table
# (``gathered_pieces``): a single stage's step, its thrust scale drawn, 157 -> 143 ns (179 -> 143
# off a rail), where a shared table's select is 100 against the gather's 121 (measured with a
# table of every piece's constants per flight, before the groups).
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
# them has a groups' table per flight.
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


def _combine(sh, g, after):
    """A piece's constants (``CONSTS``) from its point of the curve ``sh`` (SHAPE name ->
    value), its group's constants ``g`` (GROUP name -> value) and ``after``."""
    return {"t0": g["T"] + sh["u"] / g["s"], "a0": g["A0"] * sh["f"],
            "a1": g["A1"] * sh["slope"], "b0": g["B0"] - g["PER"] * sh["cum"],
            "b1": g["NPER"] * sh["f"] * g["s"], "b2": g["M2"] * sh["slope"] * g["s"] * g["s"],
            "ae": g["ae"], "pa": g["pa"], "half": g["half"], "bs": g["bs"], "bt": g["bt"],
            "stage": g["stage"], "next_s": g["next_s"],
            "next_c": g["T"] + sh["u_next"] / g["s"], "after": after}


def piece_constants(sp, j):
    """The constants of the piece ``j`` (a Python int): name -> value (``CONSTS``)."""
    g = sp.group[j]
    return _combine({k: sp.shape[i, j] for i, k in enumerate(SHAPE)},
                    {k: sp.groups[i, g] for i, k in enumerate(GROUP)}, sp.after[j])


def constants_at(t, sp, j=None):
    """The constants of the piece at time ``t`` (or of the piece ``j``, int32, where given):
    name -> value (``CONSTS``): selected row by row among a few pieces, else the piece's point
    and its group's constants gathered and combined."""
    n = len(sp.group)
    if n == 1:  # a body without thrust, or a cut's coast: its one piece, nothing to find
        return piece_constants(sp, 0)
    j = piece_at(t, sp) if j is None else j
    if n <= UNROLL_PIECES and not _GATHERED[0]:
        rows = [piece_constants(sp, r) for r in range(n)]
        out = dict(rows[0])
        for r in range(1, n):
            out = {k: jnp.where(j == r, rows[r][k], v) for k, v in out.items()}
        return out
    jj = jnp.clip(j, 0, n - 1)
    gg = jnp.asarray(sp.group, jnp.int32)[jj]
    return _combine({k: sp.shape[i][jj] for i, k in enumerate(SHAPE)},
                    {k: sp.groups[i][gg] for i, k in enumerate(GROUP)}, sp.after[jj])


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

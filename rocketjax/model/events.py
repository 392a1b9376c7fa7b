"""Events of a flight: how a piece of the model declares where it changes, and what happens there.

Every piece of the model whose formula changes somewhere (the atmosphere's layers or rows, the
wind's nodes, the cd(Mach) table's nodes, the motor's burnout, the ground) declares its events as
``Event`` values, and the integrator (``rocketjax.solver``) predicts, cuts and applies all of them
the same way, by the quantity they watch:

* ``TIME``: a time (a burnout, an ignition, a thrust-curve or guidance point; the horizon). Known
  exactly: the step's scheduled end is moved onto it, so the step ends on it to the bit.
* ``HEIGHT``: a height (a layer bound, a wind node, the ground), predicted from h, h', h'' and
  h''' (a cubic), known again from the new state at the step's end.
* ``MACH``: a Mach number (a cd(Mach) node), predicted from M, M' and M'' (a quadratic), known
  again from the derivatives at the next step's start.
* ``CLIMB``: a sign change of the height rate h' (apogee), predicted from h', h'' and h''';
* ``THRUST``: a quantity the model evaluates itself, with its rate (``FlightModel.start_values``,
  ``start_derivatives``): the thrust before its clamp at 0, whose sign change is located.

An event declares the levels of its quantity around the present piece (``levels``: the nearest
level below and above, -inf or +inf where there is none), how a value finds its piece
(``piece_of``, for a piece the integrator carries because the right-hand side needs it decided
before the step: the atmosphere's layer, the wind's interval), what is discontinuous there
(``jump``: the integrator does not carry its estimates of the higher derivatives across it), and
what happens (``end``: the flight ends there with a status; otherwise the piece changes, a mode
switch of the right-hand side). A step never straddles an event: it is cut to end on the
nearest one predicted inside it.
"""

from collections.abc import Callable
from typing import NamedTuple

# The quantities an event may watch.
TIME = "time"
HEIGHT = "height"
MACH = "mach"
CLIMB = "climb"
THRUST = "thrust"  # the thrust before its clamp at 0 (F + (p_ref - p) A_e) [N]
QUANTITIES = (TIME, HEIGHT, MACH, CLIMB, THRUST)

# What is discontinuous at an event, strongest first (``Event.jump``):
JUMP_ACCELERATION = 0  # the acceleration jumps (a density jump, thrust on or off, a separation)
JUMP_AIR_RATE = 1  # the air-relative acceleration jumps, not the inertial one (a wind's shear)
KINK = 2  # only the acceleration's rate jumps (a cd(Mach) node, a thrust-curve point)
SMOOTH = 3  # nothing (an end of flight, a record)


class Event(NamedTuple):
    """One piece of the model's events: the levels of one quantity at which it changes.

    Attributes:
      name: a name for the piece ("atmosphere", "wind", "ground", ...).
      on: the quantity watched (``TIME``, ``HEIGHT``, ``MACH``, ``CLIMB``).
      jump: what is discontinuous at its levels (``JUMP_ACCELERATION`` ... ``SMOOTH``).
      levels: piece -> (lower, upper) levels around the piece [the quantity's unit]. For an
        event without a carried piece (``piece_of`` None) the argument is the quantity's value
        at the step start (or None for fixed levels, such as the ground).
      piece_of: value -> int32 piece, for an event whose piece the integrator carries (the
        right-hand side's mode); None for an event whose levels follow from the value.
      end: None, or the flight's end there: a function of the step start's time t and the new
        state y giving the status code (the ground: ``impact_powered`` before burnout, else
        ``landed``), or FLYING where the flight goes on after all (an orbit check at burnout).
    """

    name: str
    on: str
    jump: int
    levels: Callable
    piece_of: Callable | None = None
    end: Callable | None = None


def fixed_levels(lo=-float("inf"), hi=float("inf")):
    """``levels`` of an event whose levels never move (the ground: ``fixed_levels(0.0)``)."""
    return lambda _piece: (lo, hi)

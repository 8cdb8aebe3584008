"""The Sphero BOLT's command mapping (docs/architecture.md, "Sphero commands"), without ROS or
Bluetooth.

An action (u_forward, u_turn) becomes a roll command (speed, heading, reverse):

* u_forward in [-1, 1] is a fraction of full speed: ``speed = round(255·|u_forward|)``, with the
  reverse flag when u_forward < 0;
* u_turn in [-pi/4, pi/4] rad is a steering command *relative to the measured heading* (the
  paper's "steering angle"): ``heading = (measured heading - degrees(u_turn)) mod 360``
  (degrees, clockwise, the BOLT's own convention), kept as a float and rounded when sent; a
  positive u_turn turns counter-clockwise (REP-103). The mapping keeps no memory: the gap
  between the commanded and the measured heading is -u_turn, at most 45° by construction,
  so it cannot wind up unseen (an integrated heading did: the gap grew to 150° and more under
  MPPI and the wrap flipped the turn), and what the firmware tracks is a function of the state
  and the action the model sees. Before the first measurement (no odometry yet) the command
  is relative to the last commanded heading.

"round" is Python's ``round`` (halves to even, as ``robots/sphero.py``'s ``sphero_command``
for the simulated stand-in rounds), and a heading that rounds to 360 is sent as 0. The reverse
flag follows the sign of u_forward even when the speed rounds to 0. Out-of-range values are
clipped and a non-finite action stops the robot (speed 0, heading held); both say so in
:attr:`RollCommand.note`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: The BOLT's full-speed byte (speed is 0..255).
FULL_SPEED = 255
#: Bounds of u_forward (fraction of full speed) and u_turn (rad).
U_FORWARD_MAX = 1.0
U_TURN_MAX = math.pi / 4
DEGREES_PER_TURN = 360.0


@dataclass(frozen=True)
class RollCommand:
    """One roll command for the BOLT and the action it applies.

    ``speed`` 0..255, ``heading`` 0..359 degrees clockwise, ``reverse`` the drive-backwards
    flag; ``applied`` = (u_forward, u_turn) actually applied (speed quantised to 1/255, clipped
    turn); ``note`` says what was clipped or why the command is a stop (empty when nothing)."""

    speed: int
    heading: int
    reverse: bool
    applied: tuple[float, float]
    note: str = ""

    @property
    def is_stop(self) -> bool:
        """True when the command stops the robot (speed 0)."""
        return self.speed == 0


class SpheroCommandMapper:
    """Turns actions into roll commands relative to the measured heading (module doc)."""

    def __init__(self, initial_heading_deg: float = 0.0) -> None:
        if not math.isfinite(initial_heading_deg):
            raise ValueError(f"initial heading must be finite, got {initial_heading_deg}")
        #: The last commanded heading as a float, degrees clockwise in [0, 360).
        self.heading_deg = initial_heading_deg % DEGREES_PER_TURN

    @property
    def heading_sent(self) -> int:
        """The integer heading a command sends now, degrees in 0..359."""
        return round(self.heading_deg) % round(DEGREES_PER_TURN)

    def command(self, u_forward: float, u_turn: float,
                measured_heading_deg: float | None = None) -> RollCommand:
        """The roll command of action (u_forward [-1, 1], u_turn [-pi/4, pi/4] rad) at the
        robot's ``measured_heading_deg`` (degrees clockwise, the BOLT's frame; None before any
        measurement: the last commanded heading). A non-finite action, or a non-finite
        measured heading, gives a stop (the heading held)."""
        if not (math.isfinite(u_forward) and math.isfinite(u_turn)):
            return self.stop(f"non-finite action ({u_forward}, {u_turn}): stop")
        if measured_heading_deg is not None and not math.isfinite(measured_heading_deg):
            return self.stop(f"non-finite measured heading {measured_heading_deg}: stop")
        notes = []
        forward = min(max(u_forward, -U_FORWARD_MAX), U_FORWARD_MAX)
        turn = min(max(u_turn, -U_TURN_MAX), U_TURN_MAX)
        if forward != u_forward:
            notes.append(f"u_forward {u_forward:g} clipped to {forward:g}")
        if turn != u_turn:
            notes.append(f"u_turn {u_turn:g} clipped to {turn:g}")
        base = self.heading_deg if measured_heading_deg is None else measured_heading_deg
        self.heading_deg = (base - math.degrees(turn)) % DEGREES_PER_TURN
        speed = round(FULL_SPEED * abs(forward))
        reverse = forward < 0
        applied_forward = (-speed if reverse else speed) / FULL_SPEED
        return RollCommand(speed, self.heading_sent, reverse, (applied_forward, turn),
                           "; ".join(notes))

    def stop(self, note: str = "") -> RollCommand:
        """Speed 0 at the current heading (the heading is not changed)."""
        return RollCommand(0, self.heading_sent, False, (0.0, 0.0), note)

"""The feature map between a robot's raw state and what the networks see.

Angles (``spec.angle_indices``) enter the networks as (sin, cos); a quaternion
(``spec.quaternion_slice``, [w, x, y, z]) enters as is; components the dynamics do not depend
on (``spec.invariant_indices``: absolute position) are left out. The history encoders of a
planar robot (``spec.planar_velocity``) read each past state in the robot frame: forward and
lateral speed and the remaining plain components, without heading or position; every history
encoder also reads each feature's change since the previous pair. State differences wrap angles to
[-π, π); a predicted state is made canonical by wrapping its angles and renormalising its
quaternion. A heading carried as a unit vector (``spec.heading_vector``: the Sphero's cos θ,
sin θ) enters the networks as two plain components and is renormalised in a predicted state; the
planar history frame then leaves both out and reads the heading change since the previous pair
(rad) in their place, so turning is seen without where the robot points.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from adnode_ros.robots.spec import RobotSpec


class StateLayout(nn.Module):
    """Index bookkeeping for one robot's state vector [.., nx] (buffers follow ``.to(device)``).

    ``feature_dim`` = the plain (non-angle, non-invariant) components, then sin, then cos of
    each angle. ``history_dim`` = the width of :meth:`history_features`.
    """

    def __init__(self, spec: RobotSpec) -> None:
        super().__init__()
        self.nx = spec.nx
        angles = list(spec.angle_indices)
        plain = [i for i in range(spec.nx) if i not in angles and i not in spec.invariant_indices]
        self.feature_dim = len(plain) + 2 * len(angles)
        self.quaternion_slice = spec.quaternion_slice
        self.planar_velocity = spec.planar_velocity
        self.heading_vector = spec.heading_vector
        if spec.planar_velocity is not None:
            vx, vy, _ = spec.planar_velocity
            vector = spec.heading_vector or ()
            others = [i for i in plain if i not in (vx, vy, *vector)]
            self.history_dim = 2 * (2 + len(others) + (1 if vector else 0))
        else:
            others = []
            self.history_dim = 2 * self.feature_dim
        self.register_buffer("history_other_idx", torch.tensor(others, dtype=torch.long),
                             persistent=False)
        mask = torch.zeros(spec.nx, dtype=torch.bool)
        mask[angles] = True
        self.register_buffer("angle_mask", mask, persistent=False)
        self.register_buffer("angle_idx", torch.tensor(angles, dtype=torch.long),
                             persistent=False)
        self.register_buffer("plain_idx", torch.tensor(plain, dtype=torch.long),
                             persistent=False)

    @property
    def has_angles(self) -> bool:
        return self.angle_idx.numel() > 0

    def features(self, state: torch.Tensor) -> torch.Tensor:
        """[..., nx] raw state -> [..., feature_dim] (plain, sin(angles), cos(angles))."""
        plain = state.index_select(-1, self.plain_idx)
        if not self.has_angles:
            return plain
        ang = state.index_select(-1, self.angle_idx)
        return torch.cat([plain, torch.sin(ang), torch.cos(ang)], dim=-1)

    def history_features(self, state: torch.Tensor) -> torch.Tensor:
        """[..., M, nx] past states -> [..., M, history_dim]: the per-state features (for a
        planar robot: robot-frame (forward, lateral) velocity and the other plain components;
        else :meth:`features`), then their change since the previous pair (zero for the
        first), so the small accelerations that reveal friction, wind or mass are inputs
        rather than the difference of two large numbers."""
        if self.planar_velocity is None:
            frame = self.features(state)
        else:
            vx, vy, heading = self.planar_velocity
            if self.heading_vector is None:
                c, s = torch.cos(state[..., heading]), torch.sin(state[..., heading])
            else:
                c, s = self._unit_heading(state)
            forward = c * state[..., vx] + s * state[..., vy]
            lateral = -s * state[..., vx] + c * state[..., vy]
            parts = [forward[..., None], lateral[..., None],
                     state.index_select(-1, self.history_other_idx)]
            if self.heading_vector is not None:  # heading change since the previous pair
                turn = torch.atan2(c[..., :-1] * s[..., 1:] - s[..., :-1] * c[..., 1:],
                                   c[..., :-1] * c[..., 1:] + s[..., :-1] * s[..., 1:])
                parts.append(torch.cat([torch.zeros_like(turn[..., :1]), turn], dim=-1)[..., None])
            frame = torch.cat(parts, dim=-1)
        change = torch.cat([torch.zeros_like(frame[..., :1, :]),
                            frame[..., 1:, :] - frame[..., :-1, :]], dim=-2)
        return torch.cat([frame, change], dim=-1)

    def difference(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """a − b [..., nx], with angle components wrapped to [-π, π)."""
        d = a - b
        if not self.has_angles:
            return d
        return torch.where(self.angle_mask, wrap_angle(d), d)

    def canonical(self, state: torch.Tensor) -> torch.Tensor:
        """Wrap angles to [-π, π) and renormalise the quaternion of a state [..., nx]."""
        if self.has_angles:
            state = torch.where(self.angle_mask, wrap_angle(state), state)
        if self.quaternion_slice is not None:
            s, e = self.quaternion_slice
            q = state[..., s:e]
            q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-8)
            state = torch.cat([state[..., :s], q, state[..., e:]], dim=-1)
        if self.heading_vector is not None:
            ic, is_ = self.heading_vector
            c, s = self._unit_heading(state)
            state = state.clone()
            state[..., ic], state[..., is_] = c, s
        return state

    def _unit_heading(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(cos θ, sin θ) [...] of the heading vector of states [..., nx], renormalised."""
        ic, is_ = self.heading_vector
        c, s = state[..., ic], state[..., is_]
        norm = torch.sqrt(c * c + s * s).clamp_min(1e-8)
        return c / norm, s / norm


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Wrap angles (rad) to [-π, π)."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi

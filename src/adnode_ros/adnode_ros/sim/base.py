"""The interface every simulator implements, and the factory that builds one by robot name."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from adnode_ros.robots import RobotSpec


@runtime_checkable
class Simulator(Protocol):
    """A deterministic simulator of one platform.

    ``reset(seed, initial_state=None) -> state [nx]`` starts an episode (same seed -> same
    trajectory for the same actions); ``step(action [nu]) -> state [nx]`` advances one control
    period ``dt`` (the action is clipped to the robot's bounds; NaN/Inf raises ValueError);
    ``env_factors() -> [ne]`` is the privileged information at the current state (Phase 1);
    ``state`` is the current state [nx]; ``time`` the sim time in s since the last reset.
    """

    spec: RobotSpec
    dt: float

    @property
    def state(self) -> np.ndarray: ...

    @property
    def time(self) -> float: ...

    def reset(self, seed: int, initial_state: np.ndarray | None = None) -> np.ndarray: ...

    def step(self, action: np.ndarray) -> np.ndarray: ...

    def env_factors(self) -> np.ndarray: ...


def make_simulator(robot: str, **options) -> Simulator:
    """Build the simulator for ``robot`` (``diffdrive``, ``quadrotor``, ``msd``, ``sphero``).

    ``options`` go to the simulator's constructor (e.g. ``field="radial"`` for the diff-drive,
    ``wind="sinusoidal"`` for the quadrotor, ``regime="extreme"`` for the mass-spring-damper,
    ``layout="layout1"`` for the Sphero stand-in).
    """
    if robot == "diffdrive":
        from adnode_ros.sim.diffdrive import DiffDriveSim
        return DiffDriveSim(**options)
    if robot == "quadrotor":
        from adnode_ros.sim.quadrotor import QuadrotorSim
        return QuadrotorSim(**options)
    if robot == "msd":
        from adnode_ros.sim.msd import MassSpringDamperSim
        return MassSpringDamperSim(**options)
    if robot == "sphero":
        from adnode_ros.sim.sphero import SpheroSim
        return SpheroSim(**options)
    raise ValueError(f"unknown robot {robot!r}; choose one of diffdrive, quadrotor, msd, sphero")

"""Types of the compiled core (``cpp/module.cpp``): arrays are float64 NumPy arrays."""

from typing import Any

import numpy as np

Array = np.ndarray[Any, np.dtype[np.float64]]

pinocchio_version: str

class Landmarks:
    def __init__(self, model_text: str, frames: list[int]) -> None: ...
    def at(self, q: Array) -> Array: ...

class CoulombStepper:
    def __init__(
        self,
        model_text: str,
        joints: list[int],
        local_points: Array,
        friction_coefficient: float,
        tolerance_Ns: float,
        max_iterations: int,
        damping: float,
        slip_speed_mps: float,
        loaded_tolerances: float,
    ) -> None: ...
    def step(self, q: Array, v: Array, tau: Array, dt_s: float) -> tuple[Array, Array]: ...
    def step_and_report(
        self, q: Array, v: Array, tau: Array, dt_s: float
    ) -> tuple[Array, Array, Array, np.ndarray, Array, Array, Array]: ...
    def report(
        self, foot_of_point: Array, sole_of_group: Array, landmark_frames: list[int]
    ) -> None: ...
    impulses: Array
    @property
    def point_forces(self) -> Array: ...
    @property
    def point_status(self) -> np.ndarray: ...
    @property
    def heights(self) -> Array: ...
    @property
    def point_velocities(self) -> Array: ...
    @property
    def free_velocity(self) -> Array: ...
    @property
    def group_moments(self) -> Array: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    steps: int
    unconverged_steps: int
    worst_residual: float

class IdealStepper:
    def __init__(
        self,
        model_text: str,
        absolute_accuracy: float,
        relative_accuracy: float,
        mu: float,
        max_iterations: int,
    ) -> None: ...
    def hold(
        self,
        flat: list[bool],
        joints: list[int],
        placements: list[Array],
        anchors: list[Array],
        kp_per_s2: float,
        kd_per_s: float,
        force_map: Array,
        moment_map: Array,
    ) -> None: ...
    def step(self, q: Array, v: Array, tau: Array, dt_s: float) -> tuple[Array, Array]: ...
    @property
    def point_forces(self) -> Array: ...
    @property
    def foot_moments(self) -> Array: ...

class RootedModel:
    def __init__(
        self, model_text: str, to_rooted: Array, rooted_offset: Array, swing_foot_frame: int
    ) -> None: ...
    def evaluate(self, theta: Array, dtheta: Array) -> tuple[Array, Array, Array, Array, Array]: ...
    def center_of_mass(self, theta: Array, dtheta: Array) -> tuple[Array, Array, Array]: ...

class StanceMaps:
    def __init__(
        self,
        B: Array,
        ssp_torque_map: Array,
        ssp_swing_column: Array,
        stance_ankle: int,
        swing_ankle: int,
        dsp_kkt: Array,
        dsp_torque_map: Array,
        moving_mass_kg: float,
        rooted: RootedModel,
    ) -> None: ...

class ActuationCore:
    def __init__(
        self,
        stances: list[StanceMaps],
        ankle_actuated: bool,
        has_servo: bool,
        servo_pitch_rows: Array,
        servo_kp: Array,
        servo_kd: Array,
        servo_weight: Array,
        servo_ankles: list[int],
        has_limits: bool,
        limits: Array,
        has_layer: bool,
        effort_weight: float,
        total_weight_N: float,
        feasible_slack: float,
        infeasible_slack_N: float,
        rank_tolerance: float,
        ankle_tolerance: float,
        row_rank_tolerance: float,
    ) -> None: ...
    def add_plan(
        self,
        ssp: bool,
        stance: int,
        free: list[int],
        coefficients: Array,
        constants: Array,
        moment_rows: Array,
        moment_offsets: Array,
        upper: Array,
        bounds_C: Array,
        bounds_b: Array,
    ) -> int: ...
    def actuate(
        self,
        ssp: bool,
        stance: int,
        plan_id: int,
        D: Array,
        h: Array,
        J: Array,
        drift: Array,
        theta: Array,
        dtheta: Array,
        T_theta: Array,
        q: Array,
        v: Array,
    ) -> tuple[Array | None, Array | None, int, int, float]: ...

def write_row(rows: Array, n: int, parts: list[np.ndarray]) -> None: ...
def solve_qp(G: Array, a: Array, C: Array, b: Array) -> tuple[str, Array, Array]: ...
def terminal_sliding_torque(
    theta: Array,
    theta_d: Array,
    dtheta: Array,
    dtheta_d: Array,
    ddtheta_d: Array,
    D: Array,
    bias: Array,
    alpha: float,
    beta: float,
    w1: float,
    w2: float,
    rate_floor: float,
    error_floor: float,
    reaching_gain: Array,
    switching_gain: Array,
    boundary_layer: float,
) -> tuple[Array, Array, Array, Array, Array, int]: ...

class VirtualConstraints:
    def __init__(
        self,
        output_matrix: Array,
        phase_weights: Array,
        theta_plus_rad: float,
        phase_span_rad: float,
        alpha: Array,
    ) -> None: ...
    def torque(
        self,
        actuated: Array,
        theta: Array,
        dtheta: Array,
        D: Array,
        h: Array,
        kp_per_s2: float,
        kd_per_s: float,
    ) -> tuple[Array, Array, Array, float, float]: ...

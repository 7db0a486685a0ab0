"""Type stubs of the ultrapose package (units in each docstring of the module)."""

from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]
TransferTuple = Tuple[list, list, Optional[float]]

class UltraposeError(ValueError): ...

class Robot:
    """A manipulator (PUMA 600 closed form or DH chain); m and rad."""
    @staticmethod
    def puma600(errors: Optional[ArrayLike] = ...) -> "Robot": ...
    @staticmethod
    def from_toml(text: str, source_name: str = ...) -> Tuple["Robot", "Robot"]: ...
    @property
    def joint_count(self) -> int: ...
    @property
    def limits(self) -> Tuple[F64, F64]: ...
    def forward(self, q: ArrayLike) -> F64:
        """Positions (n, 3), m, of joint vectors (n, k), rad."""
    def jacobian(self, q: ArrayLike) -> F64:
        """Position Jacobians (n, 3, k), m/rad."""
    def inverse(
        self,
        positions: ArrayLike,
        configuration: Optional[str] = ...,
        near: Optional[ArrayLike] = ...,
    ) -> F64:
        """Joint vectors (n, k), rad, of positions (n, 3), m."""

def kinematic_errors(name: str) -> F64: ...
def sound_speed(temperature_c: float) -> float: ...
def tof(
    senders: ArrayLike,
    microphones: ArrayLike,
    sound_speed_m_per_s: float,
    hardware_delay_s: float = ...,
) -> F64: ...
def locate(
    microphones: ArrayLike,
    tofs: ArrayLike,
    sound_speed_m_per_s: float,
    tof_std_s: Union[float, ArrayLike],
    hardware_delay_s: float = ...,
    prior: Optional[ArrayLike] = ...,
    skip_failed: bool = ...,
) -> dict[str, Any]:
    """Keys: rows, position_m (k, 3) m, covariance_m2 (k, 3, 3), chi_square, failed."""

def place_microphones(
    count: int, common_mode: bool = ..., starts: int = ...
) -> Tuple[float, F64]: ...

def calibrate_mics(
    path: Optional[str] = ...,
    *,
    text: Optional[str] = ...,
    sound_speed_m_per_s: Optional[float] = ...,
    temperature_c: Optional[float] = ...,
    hardware_delay_s: Optional[float] = ...,
    tof_std_s: float = ...,
    reading_tof_std_s: Optional[float] = ...,
    readings_per_average: Optional[int] = ...,
    exclude_lines: Sequence[int] = ...,
    estimate_gradient: bool = ...,
    gradient_reference_m: Optional[Sequence[float]] = ...,
) -> Tuple[dict[str, Any], str]:
    """(report as calibrate-mics --json, MICS.toml text); positions m, TOFs s."""

def calibration_plan(
    poses: int = ...,
    dwell_s: float = ...,
    *,
    robot: Optional[str] = ...,
    centre_m: Optional[Sequence[float]] = ...,
    noise: str = ...,
    atmosphere: str = ...,
    settle_s: float = ...,
    move_s: float = ...,
    half_extent_m: float = ...,
) -> dict[str, Any]:
    """A robot calibration plan as calibrate-robot plan --json (predicted_std, or parameters for a robot file), plus poses_rad (n, joints) and plan_toml (the plan file of plan --out); s, m, rad."""

def simulate_calibration(
    plan: Union[str, dict[str, Any], None] = ...,
    errors: Union[str, Sequence[float], None] = ...,
    *,
    seed: int = ...,
    robot: Optional[str] = ...,
    centre_m: Optional[Sequence[float]] = ...,
    noise: Optional[str] = ...,
    atmosphere: Optional[str] = ...,
    fix_unidentifiable: bool = ...,
) -> dict[str, Any]:
    """A simulated calibration: joints_rad, position_m (n, 3), covariance_m2 (n, 3, 3), true_position_m, rows_csv, report (calibrate-robot simulate --json)."""

def solve_calibration(
    path: str,
    *,
    robot: str = ...,
    model: Optional[str] = ...,
    sensor_frame: bool = ...,
    fix_unidentifiable: bool = ...,
    scale_by_chi_square: bool = ...,
) -> dict[str, Any]:
    """The fit of a ROWS.csv as calibrate-robot solve --json (estimates and sd in m, rad)."""

class Tracker:
    @property
    def n_channels(self) -> int: ...
    @property
    def n_references(self) -> int: ...
    @property
    def hardware_delay_s(self) -> float: ...
    def push_reference(self, reference: int, time_s: float, tofs_s: ArrayLike) -> None:
        """A reference sender's TOFs (m,), s, without the hardware delay."""
    def step(
        self,
        time_s: float,
        tofs_s: ArrayLike,
        nominal_m: Optional[ArrayLike] = ...,
        reference_tofs_s: Optional[ArrayLike] = ...,
    ) -> dict[str, Any]: ...

class TrackStream:
    """Iterator of the samples of a recording (the CLI's JSON lines as dicts); usable from
    any thread (made in one, read in another)."""
    def __iter__(self) -> "TrackStream": ...
    def __next__(self) -> dict[str, Any]: ...
    @property
    def summary(self) -> dict[str, Any]: ...
    def take_warnings(self) -> list[str]: ...

class Installation:
    @staticmethod
    def from_files(
        mics: str, references: Optional[str] = ..., noise_model: Optional[str] = ...
    ) -> "Installation": ...
    @staticmethod
    def from_toml(
        mics: str, references: Optional[str] = ..., noise_model: Optional[str] = ...
    ) -> "Installation": ...
    @property
    def microphone_names(self) -> list[str]: ...
    @property
    def microphone_positions(self) -> F64: ...
    @property
    def tof_std_s(self) -> F64: ...
    @property
    def hardware_delay_s(self) -> float: ...
    @property
    def reference_names(self) -> list[str]: ...
    def locate(
        self,
        tofs: ArrayLike,
        tof_std_s: Optional[Union[float, ArrayLike]] = ...,
        prior: Optional[ArrayLike] = ...,
        skip_failed: bool = ...,
    ) -> dict[str, Any]: ...
    def track(
        self,
        path: Optional[str] = ...,
        *,
        text: Optional[str] = ...,
        format: Optional[str] = ...,
        joints: Optional[str] = ...,
        sample_period_s: float = ...,
        qa_m2_per_s3: float = ...,
        gate_sigma: float = ...,
        sender: Optional[str] = ...,
        initial_guess_m: Optional[ArrayLike] = ...,
        compensate: bool = ...,
        skip_invalid: bool = ...,
        ignore_temperature: bool = ...,
    ) -> dict[str, Any]: ...
    def calibration_rows(
        self,
        path: str,
        joints: str,
        *,
        plan: Optional[str] = ...,
        robot: Optional[str] = ...,
        settle_s: float = ...,
        min_dwell_s: float = ...,
        joint_tolerance_deg: float = ...,
        noise: str = ...,
        atmosphere: str = ...,
        nominal_tolerance_m: float = ...,
        sender: Optional[str] = ...,
        sample_period_s: float = ...,
    ) -> dict[str, Any]:
        """Robot calibration rows: joints_rad (k, joints), position_m (k, 3), covariance_m2 (k, 3, 3), rows_csv."""
    def track_stream(
        self,
        path: Optional[str] = ...,
        *,
        text: Optional[str] = ...,
        format: Optional[str] = ...,
        joints: Optional[str] = ...,
        sample_period_s: float = ...,
        qa_m2_per_s3: float = ...,
        gate_sigma: float = ...,
        sender: Optional[str] = ...,
        initial_guess_m: Optional[ArrayLike] = ...,
        compensate: bool = ...,
        skip_invalid: bool = ...,
        ignore_temperature: bool = ...,
    ) -> TrackStream: ...
    def tracker(
        self,
        *,
        sample_period_s: float = ...,
        qa_m2_per_s3: float = ...,
        gate_sigma: float = ...,
        initial_guess_m: Optional[ArrayLike] = ...,
        compensate: bool = ...,
    ) -> Tracker: ...

def presets() -> list[Tuple[str, str]]: ...
def simulate(
    preset: Optional[str] = ...,
    *,
    toml: Optional[Union[str, dict[str, Any]]] = ...,
    path: Optional[str] = ...,
    seed: Optional[int] = ...,
    duration_s: Optional[float] = ...,
    compensated: bool = ...,
    record: bool = ...,
) -> Union[
    Tuple[dict[str, Any], dict[str, F64]],
    Tuple[dict[str, Any], dict[str, F64], dict[str, Any]],
]:
    """(summary, series); with record=True also the recording: time_s (n,) s, sender (list
    of str), tof_s (n, m) s (NaN: no reading), microphones, microphones_m (m, 3) and
    references_m (k, 3) m, sample_period_s s, and files (the texts `simulate --record`
    writes, without its README)."""
def montecarlo(
    preset: Optional[str] = ...,
    *,
    toml: Optional[Union[str, dict[str, Any]]] = ...,
    path: Optional[str] = ...,
    runs: int = ...,
    seed: Optional[int] = ...,
    threads: Optional[int] = ...,
) -> dict[str, Any]: ...
def run_seed(base_seed: int, run: int) -> int: ...
def ray_covariance(
    senders: ArrayLike,
    microphones: ArrayLike,
    *,
    std_at_1m_s: Optional[float] = ...,
    correlation_distance_m: Optional[float] = ...,
    kernel: str = ...,
) -> F64: ...
def realize_noise(
    senders: ArrayLike,
    microphones: ArrayLike,
    n_steps: int,
    *,
    seed: int = ...,
    noise_set: str = ...,
    noise_model: Optional[str] = ...,
    coarse_period_s: Optional[float] = ...,
) -> F64:
    """(n_steps, n) turbulence TOF noise, s, of static rays."""
def read_noise_model(path: Optional[str] = ..., *, text: Optional[str] = ...) -> dict[str, Any]: ...
def noise_fit(
    path: str,
    geometry: str,
    *,
    order: int = ...,
    detrend: bool = ...,
    outliers: str = ...,
    carrier_period_s: float = ...,
    channel_average: bool = ...,
) -> dict[str, Any]: ...
def rst_design(
    *,
    sample_rate_hz: float = ...,
    bandwidth_hz: float = ...,
    inner_observer_rad_s: float = ...,
    outer_observer_rad_s: float = ...,
) -> dict[str, Any]: ...
def margins(
    *,
    g_n0: float = ...,
    f: float = ...,
    g: float = ...,
    peak_db: float = ...,
    peak_hz: float = ...,
    freqs_hz: Optional[ArrayLike] = ...,
    sample_rate_hz: float = ...,
    bandwidth_hz: float = ...,
    inner_observer_rad_s: float = ...,
    outer_observer_rad_s: float = ...,
) -> dict[str, Any]: ...
def to_control_tf(tf: TransferTuple) -> Any:
    """A (num, den, dt) tuple as a python-control TransferFunction (needs `control`)."""
def from_control_tf(tf: Any) -> TransferTuple:
    """A python-control SISO TransferFunction as (num, den, dt); dt in s, None continuous."""

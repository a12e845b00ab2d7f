"""The result of a lap simulation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from lapsim.io.atomic import atomic_path
from lapsim.io.csv_table import write_csv
from lapsim.simulate.codes import LIMIT_LABELS

if TYPE_CHECKING:
    import os

    import pandas as pd

    from lapsim.vehicle.suspension import Travel

#: Names of the limit codes of :attr:`LapResult.limit`, by code.
LIMIT_NAMES = tuple(LIMIT_LABELS[code] for code in sorted(LIMIT_LABELS))

_RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True, slots=True, eq=False)
class LapResult:
    """A simulated lap (or open run); every array is sampled at :attr:`distance`.

    Arrays are SI; :meth:`to_dataframe` and :meth:`to_csv` add unit suffixes and show the
    engine speed in rpm.
    """

    distance: np.ndarray  # [m] from the start line
    time: np.ndarray  # [s] since the start line
    x: np.ndarray  # [m]
    y: np.ndarray  # [m]
    curvature: np.ndarray  # [1/m], > 0 turning left
    speed: np.ndarray  # [m/s]
    speed_bound: np.ndarray  # [m/s] vehicle-dynamics bound (steady cornering, capped at top speed)
    accel_long: np.ndarray  # [m/s^2]
    gear: np.ndarray  # [-] 1 = first gear
    engine_speed: np.ndarray  # [rad/s]
    throttle: np.ndarray  # [-] 0..1, share of the full-load torque at this engine speed
    brake: np.ndarray  # [-] 0..1, share of the maximum brake force
    limit: np.ndarray  # [-] code into LIMIT_NAMES
    shift: np.ndarray  # [-] +1 up-shift in progress, -1 down-shift, 0 none
    shift_elapsed: np.ndarray  # [s] time since the shift in progress began
    engine_torque: np.ndarray  # [N m] delivered engine torque
    lap_time: float  # [s]
    sector_times: tuple[float, ...]  # [s]
    length: float  # [m]
    closed: bool
    wheelbase: float  # [m], for the kinematic steering angle
    track: str = ""
    vehicle: str = ""
    passes: int = 1  # forward passes needed for the flying lap to repeat
    suspension: Travel | None = None  # body roll and wheel travel, for a car with a suspension

    @property
    def n_points(self) -> int:
        """Number of points. [-]"""
        return int(self.distance.shape[0])

    @property
    def limit_names(self) -> list[str]:
        """What limits the car at each point, as words."""
        return [LIMIT_NAMES[c] for c in self.limit]

    @property
    def accel_lat(self) -> np.ndarray:
        """Lateral acceleration v^2 kappa, positive to the left. [m s^-2]"""
        return self.speed**2 * self.curvature

    @property
    def steering(self) -> np.ndarray:
        """Kinematic road-wheel steering angle atan(L kappa), positive to the left. [rad]"""
        return np.arctan(self.wheelbase * self.curvature)

    @property
    def rpm(self) -> np.ndarray:
        """Engine speed in revolutions per minute (for display). [rpm]"""
        return self.engine_speed * _RAD_S_TO_RPM

    def to_columns(self) -> dict[str, Any]:
        """Per-point columns with unit-suffixed names (``speed_mps``, ``rpm``, ...), the
        ``limit`` column as words: the table of :meth:`to_dataframe` and :meth:`to_csv`."""
        return {
            "distance_m": self.distance,
            "time_s": self.time,
            "x_m": self.x,
            "y_m": self.y,
            "curvature_1pm": self.curvature,
            "speed_mps": self.speed,
            "speed_bound_mps": self.speed_bound,
            "accel_long_mps2": self.accel_long,
            "accel_lat_mps2": self.accel_lat,
            "gear": self.gear,
            "rpm": self.rpm,
            "throttle": self.throttle,
            "brake": self.brake,
            "steering_rad": self.steering,
            "limit": self.limit_names,
            "shift": self.shift,
            "shift_elapsed_s": self.shift_elapsed,
            "engine_torque_Nm": self.engine_torque,
            **self._travel_columns(),
        }

    def _travel_columns(self) -> dict[str, Any]:
        travel = self.suspension
        if travel is None:
            return {}
        fl, fr, rl, rr = travel.wheels
        return {
            "roll_rad": travel.roll,
            "travel_fl_m": fl,
            "travel_fr_m": fr,
            "travel_rl_m": rl,
            "travel_rr_m": rr,
            "bump_left_m": travel.bump - travel.used,
        }

    def to_dataframe(self) -> pd.DataFrame:
        """Per-point table with unit-suffixed columns (``speed_mps``, ``rpm``, ...)."""
        import pandas as pd

        return pd.DataFrame(self.to_columns())

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`to_dataframe` as CSV (10 significant digits), atomically (an OSError
        names ``path``); the bytes of ``to_dataframe().to_csv(path, index=False,
        float_format="%.10g")``, written without pandas."""
        with atomic_path(path) as tmp:
            write_csv(tmp, self.to_columns())

    def summary(self) -> dict[str, Any]:
        """Headline figures, JSON-ready."""
        shifts = int(np.count_nonzero(np.diff(self.gear)))
        return {
            "lap_time_s": float(self.lap_time),
            "track": self.track,
            "car": self.vehicle,
            "closed": bool(self.closed),
            "length_m": float(self.length),
            "n_points": self.n_points,
            "sector_times_s": [float(t) for t in self.sector_times],
            "speed_max_mps": float(self.speed.max()),
            "speed_min_mps": float(self.speed.min()),
            "speed_mean_mps": float(self.length / self.lap_time),
            "accel_lat_max_mps2": float(np.abs(self.accel_lat).max()),
            "accel_long_max_mps2": float(self.accel_long.max()),
            "accel_long_min_mps2": float(self.accel_long.min()),
            "rpm_max": float(self.rpm.max()),
            "gear_changes": shifts,
            "full_throttle_share": float(np.mean(self.throttle >= 0.999)),
            "braking_share": float(np.mean(self.brake > 0.0)),
            "limit_share": {
                name: float(np.mean(self.limit == code)) for code, name in enumerate(LIMIT_NAMES)
            },
            **self._travel_summary(),
        }

    def _travel_summary(self) -> dict[str, Any]:
        travel = self.suspension
        if travel is None:
            return {}
        front, rear = travel.margins()
        end = self.length if self.closed else self.distance[-1]
        step = np.diff(self.distance, append=end)  # the length each point stands for
        return {
            "suspension": {
                "roll_max_rad": float(np.max(np.abs(travel.roll))),
                "bump_travel_m": travel.bump,
                "travel_max_front_m": float(np.max(travel.wheels[:2])),
                "travel_max_rear_m": float(np.max(travel.wheels[2:])),
                "bump_left_front_m": front,
                "bump_left_rear_m": rear,
                "droop_max_m": float(max(0.0, -np.min(travel.wheels))),
                "droop_travel_m": travel.droop,
                "bottoming_length_m": float(np.sum(step[travel.bottoming])),
            }
        }

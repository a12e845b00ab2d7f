"""Vehicle models of the minimum-lap-time optimal control problem, as CasADi expressions.

Each model gives, at one station of the grid, dt/ds, the rates d/ds of its states and its path
constraints, from CasADi ``SX`` symbols (or numbers) and the station's data (the curvature and
the gear schedule's figures); :mod:`lapsim.optimize.ocp_nlp` transcribes them. Every formula
of the car comes from :mod:`lapsim.vehicle`, the functions the lap simulation's kernel runs
compiled. :class:`PointMass` is the lap simulation's four-wheel quasi-steady model as smooth
constraints; :class:`DoubleTrack` adds yaw inertia, side slip and Magic-Formula tyres. Both
drive the lap simulation's gearbox (:mod:`lapsim.optimize.ocp_gearbox`). Equations and
references: ``docs/methods/mintime.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from lapsim.optimize.ocp_gearbox import Gearbox
from lapsim.vehicle.aero import drag_force
from lapsim.vehicle.brakes import brake_wheel_shares
from lapsim.vehicle.loads import lateral_force_split, resistance, wheel_loads
from lapsim.vehicle.params import VehicleParams, VehicleTables, pack_vehicle
from lapsim.vehicle.powertrain import drive_wheel_shares
from lapsim.vehicle.smooth import smooth_max
from lapsim.vehicle.tire import (
    ellipse_excess,
    magic_formula,
    magic_formula_slip,
    rolling_resistance,
    slip_drag,
    tire_grip,
)

#: Lowest speed the optimizer may choose (the s-domain dynamics divide by it). [m s^-1]
SPEED_MIN = 1.0
#: Width, as a share of the car's weight, over which :func:`drive_and_brake` rounds the
#: corner where the longitudinal force changes sign. [-]
SPLIT_SMOOTHING = 1e-3


def drive_and_brake(fx, weight, ops=ca):
    """The drive force (>= 0) and the brake force (<= 0) of a longitudinal tyre force ``fx``
    [N]: as in the lap simulation, the car drives or brakes, never both (with both, the
    optimal control could move longitudinal force between the axles, which the fixed drive and
    brake shares do not allow). The corner at 0 is rounded over :data:`SPLIT_SMOOTHING` of
    the ``weight`` [N] (:func:`~lapsim.vehicle.smooth.smooth_max`). Returns ``(fd, fb)``. [N]

    >>> [round(float(f), 6) for f in drive_and_brake(-500.0, 1000.0, np)]
    [0.0005, -500.0005]
    """
    fd = smooth_max(fx, 0.0, SPLIT_SMOOTHING * weight, ops)
    return fd, fx - fd


@dataclass(frozen=True, slots=True)
class Guess:
    """A starting line and speed profile on the optimization grid (one value per station).

    Attributes
    ----------
    offset : lateral offset of the line from the reference line, left positive. [m]
    heading : heading of the line relative to the reference line. [rad]
    speed : [m s^-1]
    accel_long : acceleration along the line. [m s^-2]
    accel_lat : lateral acceleration, left positive. [m s^-2]
    curvature : curvature of the line, left positive. [1/m]
    """

    offset: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel_long: np.ndarray
    accel_lat: np.ndarray
    curvature: np.ndarray


def wheel_grip(p: VehicleParams, loads, gfac=(1.0, 1.0), longitudinal: bool = False) -> tuple:
    """Friction force capacity of each wheel (fl, fr, rl, rr) at its load, lateral or
    longitudinal, with the grip factors ``gfac = (front, rear)``. [N]"""
    mu = p.mu_long if longitudinal else p.mu_lat
    sens = p.load_sens_long if longitudinal else p.load_sens_lat
    return tuple(
        tire_grip(mu * gfac[0 if i < 2 else 1], fz, p.load_ref, sens) for i, fz in enumerate(loads)
    )


@dataclass(frozen=True, slots=True)
class PointMass:
    """The lap simulation's car as an optimal-control model. Build with :meth:`from_vehicle`.

    Attributes
    ----------
    params, tables : VehicleParams, VehicleTables
        The car, as the lap simulation's kernel reads it
        (:func:`lapsim.vehicle.params.pack_vehicle`).
    gearbox : Gearbox
        Its powertrain as constraints on a given gear schedule
        (:mod:`lapsim.optimize.ocp_gearbox`).
    """

    params: VehicleParams
    tables: VehicleTables
    gearbox: Gearbox

    @classmethod
    def from_vehicle(cls, vehicle) -> PointMass:
        """The point-mass model of a :class:`~lapsim.vehicle.config.Vehicle`."""
        pv = pack_vehicle(vehicle)
        return cls(pv.params, pv.tables, Gearbox.from_packed(pv))

    # --- the interface the transcription (lapsim.optimize.ocp_nlp) reads ------------------------
    name: ClassVar[str] = "point_mass"
    #: states, integrated along s
    states: ClassVar[tuple[str, ...]] = ("n", "xi", "v")
    #: weight of the squared rate of change of a control (per metre, in its scale) [s m]
    smoothing: ClassVar[dict[str, float]] = {"ay": 2e-3, "fx": 2e-3}

    @property
    def controls(self) -> tuple[str, ...]:
        """Free at every station: lateral acceleration, the longitudinal tyre force (drive if
        > 0, brake if < 0: :func:`drive_and_brake`), and the gearbox's delivered torque where
        it lags (:attr:`Gearbox.variables`)."""
        return ("ay", "fx", *self.gearbox.variables)

    @property
    def links(self) -> tuple[tuple[str, str], ...]:
        """Variables at the next station that equal another here (:attr:`Gearbox.links`)."""
        return self.gearbox.links

    @property
    def data_names(self) -> tuple[str, ...]:
        """The station data the equations read beyond the curvature."""
        return Gearbox.data_names

    def scales(self) -> dict[str, float]:
        """Typical magnitude of each variable, for scaling the problem."""
        g = self.params.gravity
        return {
            "n": 1.0,
            "xi": 0.1,
            "v": max(0.5 * self.speed_cap, 10.0),
            "ay": g,
            "fx": self.weight,
            **self.gearbox.scales(),
        }

    def bounds(self, n_min, n_max, data) -> dict[str, tuple]:
        """Lower and upper bound of each variable (floats or one value per station); the
        speed at most the rev limit's in the scheduled gears (``data["speed_cap"]``)."""
        g = self.params.gravity
        return {
            "n": (n_min, n_max),
            "xi": (-1.2, 1.2),
            "v": (SPEED_MIN, np.minimum(self.speed_cap, data["speed_cap"])),
            "ay": (-20.0 * g, 20.0 * g),
            "fx": (-self.brake_force, 5.0 * self.weight),
            **self.gearbox.bounds(),
        }

    def equations(self, data: dict, z: dict):
        """dt/ds, the rate d/ds of each state and the path constraints at one station with
        the station's ``data`` (``kappa`` and :attr:`data_names`).

        Returns ``(time_rate, rates, constraints)``; each constraint is
        ``(expression, lower, upper)``. See :func:`point_mass_dynamics`,
        :func:`grip_constraints` and :meth:`Gearbox.constraints`.
        """
        v, gfac = z["v"], self.grip_factor(z["v"])
        res = self.cornering_resistance(v, z["ay"], gfac)
        fd, fb = drive_and_brake(z["fx"], self.weight)
        time_rate, (dn, dxi, dv) = point_mass_dynamics(
            self, data["kappa"], z["n"], z["xi"], v, z["ay"], z["fx"], res
        )
        out = [(c, -np.inf, 0.0) for c in grip_constraints(self, v, z["ay"], fd, fb, gfac, res)]
        out.extend(self.gearbox.constraints(v, z["fx"], z, data, self.weight))
        return time_rate, {"n": dn, "xi": dxi, "v": dv}, out

    def initial(self, guess: Guess, data: dict) -> dict[str, np.ndarray]:
        """Starting values of every variable from a :class:`Guess` on a schedule's ``data``."""
        v = np.clip(guess.speed, SPEED_MIN, data["speed_cap"])
        fx = self.mass * guess.accel_long + resistance(self.params, v)
        fx = np.clip(fx, -self.brake_force, self.gearbox.full_force_values(v, data))
        return {
            "n": guess.offset,
            "xi": guess.heading,
            "v": v,
            "ay": guess.accel_lat,
            "fx": fx,
            **self.gearbox.initial(v, fx, data),
        }

    # --- scalars ------------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        """Total mass. [kg]"""
        return self.params.mass

    @property
    def weight(self) -> float:
        """m g. [N]"""
        return self.params.mass * self.params.gravity

    @property
    def speed_cap(self) -> float:
        """Top speed (rev limit in top gear). [m s^-1]"""
        return self.params.speed_cap

    @property
    def brake_force(self) -> float:
        """Largest brake force of the brake system. [N]"""
        return self.params.brake_force

    @property
    def constant_grip(self) -> bool:
        """Whether the grip factor is 1 at every speed (no pressure/speed surface)."""
        t = self.tables
        return bool(np.all(t.grip_value == 1.0) and np.all(t.grip_value_rear == 1.0))

    def grip_factor(self, v):
        """Grip factors ``(front, rear)`` at speed ``v`` (1 without a surface; else smooth
        splines). [-]"""
        if self.constant_grip:
            return (1.0, 1.0)
        t = self.tables
        front = ca.interpolant("grip", "bspline", [t.grip_speed], t.grip_value)(v)
        if np.array_equal(t.grip_value, t.grip_value_rear):
            return (front, front)
        rear = ca.interpolant("grip_rear", "bspline", [t.grip_speed], t.grip_value_rear)(v)
        return (front, rear)

    def grip_factor_values(self, v) -> tuple[np.ndarray, np.ndarray]:
        """The grip factors ``(front, rear)`` at speeds ``v`` (arrays), as the kernel
        interpolates them. [-]"""
        t = self.tables
        return (
            np.interp(v, t.grip_speed, t.grip_value),
            np.interp(v, t.grip_speed, t.grip_value_rear),
        )

    @property
    def has_slip(self) -> bool:
        """Whether the car has a tyre slip model (and so slip drag in corners)."""
        return bool(self.tables.slip_angle[-1] > 0.0)

    def cornering_resistance(self, v, ay, gfac=(1.0, 1.0)):
        """Drag, rolling resistance and slip drag in a steady corner, as
        :func:`lapsim.vehicle.limits.cornering_resistance` computes it (the slip angles from a
        smooth spline of the same table). [N]"""
        p = self.params
        res = resistance(p, v)
        if not self.has_slip:
            return res
        lat = wheel_grip(p, wheel_loads(p, v, 0.0, ay), gfac)
        need_f, need_r = lateral_force_split(p, p.mass * ay)
        table = self.tables.slip_angle
        slip = ca.interpolant("slip", "bspline", [np.linspace(0.0, 1.0, len(table))], table)
        # |need|, smooth in ay (the need changes sign with ay, the drag does not)
        force_f = ca.sqrt(need_f * need_f + 1e-6)
        force_r = ca.sqrt(need_r * need_r + 1e-6)
        slip_f = slip(ca.fmin(force_f / (lat[0] + lat[1]), 1.0))
        slip_r = slip(ca.fmin(force_r / (lat[2] + lat[3]), 1.0))
        return res + slip_drag(force_f, slip_f) + slip_drag(force_r, slip_r)


def grip_constraints(pm: PointMass, v, ay, fd, fb, gfac, res) -> list:
    """The friction ellipse of each wheel, ``<= 0`` when the tyres can give the forces. [-]

    The lap simulation's limits (:mod:`lapsim.vehicle.limits`) as smooth constraints: the
    wheel loads (:func:`~lapsim.vehicle.loads.wheel_loads`) with the load transfer of the
    acceleration ``(fd + fb - R) / m`` (``res`` the resistance R, see
    :meth:`PointMass.cornering_resistance`) and of ``ay``; each axle's lateral use, its share of
    ``m ay`` (:func:`~lapsim.vehicle.loads.lateral_force_split`) over its capacity; each wheel's
    longitudinal use, its share of ``fd`` and ``fb`` (drive and brake wheel shares) less its
    rolling resistance, over its capacity; and :func:`~lapsim.vehicle.tire.ellipse_excess` of
    the two per wheel.
    """
    p = pm.params
    accel_long = (fd + fb - res) / p.mass
    loads = wheel_loads(p, v, accel_long, ay)
    lat = wheel_grip(p, loads, gfac)
    lon = wheel_grip(p, loads, gfac, longitudinal=True)
    need_f, need_r = lateral_force_split(p, p.mass * ay)
    usage_f = need_f / (lat[0] + lat[1])
    usage_r = need_r / (lat[2] + lat[3])
    drive_f, drive_r = drive_wheel_shares(p)
    brake_f, brake_r = brake_wheel_shares(p)
    out = []
    for i in range(4):
        front = i < 2
        force = (
            (drive_f if front else drive_r) * fd
            + (brake_f if front else brake_r) * fb
            - rolling_resistance(p.rolling, loads[i])
        )
        out.append(ellipse_excess(force / lon[i], usage_f if front else usage_r))
    return out


def point_mass_dynamics(pm: PointMass, kappa, n, xi, v, ay, fx, res):
    """Right-hand sides d/ds of (n, xi, v) and dt/ds, for the point mass.

    Parameters
    ----------
    kappa : reference-line curvature. [1/m]
    n, xi, v : states: lateral offset [m], relative heading [rad], speed [m s^-1].
    ay, fx : lateral acceleration [m s^-2], longitudinal tyre force (drive plus brake) [N].
    res : the resistance, drag, rolling and slip. [N]

    Returns
    -------
    time_rate : dt/ds. [s/m]
    rates : (dn/ds [-], dxi/ds [1/m], dv/ds [s^-1])
    """
    time_rate = (1.0 - n * kappa) / (v * ca.cos(xi))
    dn = time_rate * v * ca.sin(xi)
    dxi = time_rate * ay / v - kappa
    dv = time_rate * (fx - res) / pm.mass
    return time_rate, (dn, dxi, dv)


# --- the load-transfer model: double track with yaw dynamics --------------------------------


@dataclass(frozen=True, slots=True)
class DoubleTrack:
    """Four wheels, yaw inertia, side slip, load transfer, Magic-Formula tyres.

    States ``n, xi, v, beta, omega`` (offset, heading of the body relative to the reference
    line, speed of the centre of gravity, side-slip angle, yaw rate), controls ``delta``
    (road-wheel steering angle), ``fx`` (the longitudinal tyre force: drive force by the drive
    wheel shares if > 0, brake force by the brake wheel shares if < 0, :func:`drive_and_brake`),
    and the algebraic ``ax, ay``
    (body-frame accelerations; their equations close the loop between the tyre forces and the
    load transfer they cause). Per wheel: the normal load of
    :func:`~lapsim.vehicle.loads.wheel_loads`; the lateral force from the Magic Formula at
    the wheel's slip angle with the peak of :func:`~lapsim.vehicle.tire.tire_grip`; the
    longitudinal force from drive, brake and rolling resistance; the friction ellipse of the
    tyre. Drag and downforce act at the centre of gravity. The powertrain (the gearbox on a
    schedule) and brake limits are the point mass's (:class:`PointMass`).
    """

    pm: PointMass
    yaw_inertia: float
    steer_max: float
    b: float
    c: float
    e: float

    name: ClassVar[str] = "load_transfer"
    states: ClassVar[tuple[str, ...]] = ("n", "xi", "v", "beta", "omega")
    smoothing: ClassVar[dict[str, float]] = {"delta": 2e-2, "fx": 2e-3}
    #: Steering limit when the car file gives none. [rad]
    STEER_DEFAULT: ClassVar[float] = 0.6

    @classmethod
    def from_vehicle(cls, vehicle) -> DoubleTrack:
        """The load-transfer model of a vehicle; needs ``chassis.yaw_inertia`` and
        ``tire.magic_formula`` (LapsimError naming the missing key otherwise)."""
        from lapsim.errors import LapsimError

        missing = [
            key
            for key, value in (
                ("chassis.yaw_inertia", vehicle.chassis.yaw_inertia),
                ("tire.magic_formula", vehicle.tire.magic_formula),
            )
            if value is None
        ]
        if missing:
            raise LapsimError(
                f"mintime model 'load_transfer' needs {' and '.join(missing)} in the vehicle "
                f"file of {vehicle.name!r} (see the tum-research-car preset)"
            )
        mf = vehicle.tire.magic_formula
        steer = vehicle.chassis.steer_max
        return cls(
            PointMass.from_vehicle(vehicle),
            float(vehicle.chassis.yaw_inertia),
            cls.STEER_DEFAULT if steer is None else float(steer),
            mf.B,
            mf.C,
            mf.E,
        )

    @property
    def controls(self) -> tuple[str, ...]:
        """Steering, drive and brake force, the body accelerations and the gearbox's
        variables."""
        return ("delta", "fx", "ax", "ay", *self.pm.gearbox.variables)

    @property
    def gearbox(self) -> Gearbox:
        """The point mass's gearbox."""
        return self.pm.gearbox

    @property
    def links(self) -> tuple[tuple[str, str], ...]:
        return self.pm.links

    @property
    def data_names(self) -> tuple[str, ...]:
        return self.pm.data_names

    def scales(self) -> dict[str, float]:
        """Typical magnitude of each variable, for scaling the problem."""
        g = self.pm.params.gravity
        return {
            "n": 1.0,
            "xi": 0.1,
            "v": max(0.5 * self.pm.speed_cap, 10.0),
            "beta": 0.05,
            "omega": 0.5,
            "delta": 0.05,
            "fx": self.pm.weight,
            "ax": g,
            "ay": g,
            **self.pm.gearbox.scales(),
        }

    def bounds(self, n_min, n_max, data) -> dict[str, tuple]:
        """Lower and upper bound of each variable (floats or one value per station)."""
        g = self.pm.params.gravity
        return {
            "n": (n_min, n_max),
            "xi": (-1.2, 1.2),
            "v": (SPEED_MIN, np.minimum(self.pm.speed_cap, data["speed_cap"])),
            "beta": (-0.5, 0.5),
            "omega": (-5.0, 5.0),
            "delta": (-self.steer_max, self.steer_max),
            "fx": (-self.pm.brake_force, 5.0 * self.pm.weight),
            "ax": (-10.0 * g, 10.0 * g),
            "ay": (-10.0 * g, 10.0 * g),
            **self.pm.gearbox.bounds(),
        }

    def equations(self, data: dict, z: dict):
        """dt/ds, the rate d/ds of each state and the path constraints at one station."""
        kappa = data["kappa"]
        pm = self.pm
        p = pm.params
        m = p.mass
        v, beta, omega, delta = z["v"], z["beta"], z["omega"], z["delta"]
        lf, lr = p.cg_to_front, p.cg_to_rear
        half_f, half_r = 0.5 * p.track_front, 0.5 * p.track_rear
        gfac = pm.grip_factor(v)
        loads = wheel_loads(p, v, z["ax"], z["ay"])
        peak_lat = wheel_grip(p, loads, gfac)
        peak_long = wheel_grip(p, loads, gfac, longitudinal=True)
        vx, vy = v * ca.cos(beta), v * ca.sin(beta)
        slips = (
            delta - ca.atan((vy + lf * omega) / (vx - half_f * omega)),
            delta - ca.atan((vy + lf * omega) / (vx + half_f * omega)),
            -ca.atan((vy - lr * omega) / (vx - half_r * omega)),
            -ca.atan((vy - lr * omega) / (vx + half_r * omega)),
        )
        drive_f, drive_r = drive_wheel_shares(p)
        brake_f, brake_r = brake_wheel_shares(p)
        fd, fb = drive_and_brake(z["fx"], pm.weight)
        forces, out = [], []
        for i in range(4):
            front = i < 2
            fy = magic_formula(slips[i], peak_lat[i], self.b, self.c, self.e, ops=ca)
            fx = (
                (drive_f if front else drive_r) * fd
                + (brake_f if front else brake_r) * fb
                - rolling_resistance(p.rolling, loads[i])
            )
            # no separate fz > 0: the ellipse divides by the load, so with drive or brake
            # force on a wheel its load cannot pass through zero
            out.append((ellipse_excess(fx / peak_long[i], fy / peak_lat[i]), -np.inf, 0.0))
            forces.append((fx, fy))
        (fx_fl, fy_fl), (fx_fr, fy_fr), (fx_rl, fy_rl), (fx_rr, fy_rr) = forces
        cos_d, sin_d = ca.cos(delta), ca.sin(delta)
        fxb_fl, fyb_fl = fx_fl * cos_d - fy_fl * sin_d, fx_fl * sin_d + fy_fl * cos_d
        fxb_fr, fyb_fr = fx_fr * cos_d - fy_fr * sin_d, fx_fr * sin_d + fy_fr * cos_d
        force_x = fxb_fl + fxb_fr + fx_rl + fx_rr - drag_force(v, p.drag_area, p.air_density)
        force_y = fyb_fl + fyb_fr + fy_rl + fy_rr
        moment = (
            lf * (fyb_fl + fyb_fr)
            - lr * (fy_rl + fy_rr)
            + half_f * (fxb_fr - fxb_fl)
            + half_r * (fx_rr - fx_rl)
        )
        out.append(((m * z["ax"] - force_x) / pm.weight, 0.0, 0.0))
        out.append(((m * z["ay"] - force_y) / pm.weight, 0.0, 0.0))
        course = z["xi"] + beta
        time_rate = (1.0 - z["n"] * kappa) / (v * ca.cos(course))
        out.extend(pm.gearbox.constraints(v, z["fx"], z, data, pm.weight))
        rates = {
            "n": time_rate * v * ca.sin(course),
            "xi": time_rate * omega - kappa,
            "v": time_rate * (force_x * ca.cos(beta) + force_y * ca.sin(beta)) / m,
            "beta": time_rate
            * ((force_y * ca.cos(beta) - force_x * ca.sin(beta)) / (m * v) - omega),
            "omega": time_rate * moment / self.yaw_inertia,
        }
        return time_rate, rates, out

    def initial(self, guess: Guess, data: dict) -> dict[str, np.ndarray]:
        """Starting values from a :class:`Guess` on a schedule's ``data``: steady-state slip
        angles for the lateral acceleration of the line, split between the axles by the
        yaw-moment balance."""
        pm = self.pm
        p = pm.params
        v = np.clip(guess.speed, SPEED_MIN, data["speed_cap"])
        lf, lr = p.cg_to_front, p.cg_to_rear
        ay, ax = guess.accel_lat, guess.accel_long
        loads = [np.asarray(f, dtype=float) for f in wheel_loads(p, v, ax, ay)]
        peaks = wheel_grip(p, loads, pm.grip_factor_values(v))
        need_f, need_r = lateral_force_split(p, pm.mass * ay)
        sign = np.sign(ay)
        slip_f = sign * magic_formula_slip(
            need_f / np.maximum(peaks[0] + peaks[1], 1.0), self.b, self.c, self.e
        )
        slip_r = sign * magic_formula_slip(
            need_r / np.maximum(peaks[2] + peaks[3], 1.0), self.b, self.c, self.e
        )
        kappa = guess.curvature
        beta = lr * kappa - slip_r
        delta = slip_f + beta + lf * kappa
        fx = pm.mass * ax + resistance(p, v)
        fx = np.clip(fx, -pm.brake_force, pm.gearbox.full_force_values(v, data))
        return {
            "n": guess.offset,
            "xi": guess.heading - beta,
            "v": v,
            "beta": beta,
            "omega": v * kappa,
            "delta": np.clip(delta, -self.steer_max, self.steer_max),
            "fx": fx,
            "ax": ax,
            "ay": ay,
            **pm.gearbox.initial(v, fx, data),
        }

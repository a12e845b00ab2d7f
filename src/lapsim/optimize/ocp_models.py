"""Vehicle models of the minimum-lap-time optimal control problem, as CasADi expressions.

The functions here take CasADi ``SX`` symbols of one station (the transcription in
:mod:`lapsim.optimize.ocp_nlp` differentiates them once and maps them over every station) or
plain numbers and numpy arrays, and return expressions of the same kind. Curvilinear
coordinates along the reference line: ``n`` lateral offset of the car's centre (left
positive), ``xi`` heading of the car relative to the reference line, ``s`` distance along it,
``kappa`` its curvature (left positive).

Two models:

* :class:`PointMass`, the physics of the lap simulation (:mod:`lapsim.simulate.kernel`)
  written as smooth constraints: lateral capacity with downforce, lateral load transfer split by
  roll stiffness and load-sensitive friction; the friction ellipse; braking limited by the
  brakes and by front/rear lock-up under longitudinal load transfer; traction of the driven
  axle under load transfer; drag and rolling resistance; the engine's full-load force in the
  best gear. The formulas are the kernel's (tested equal in ``tests/unit/optimize``), with two
  simplifications that hold for real cars: the inner tyre never lifts (the lateral transfer
  stays below half the axle load; the kernel caps it there) and the load factor of the friction
  stays above the kernel's floor of 0.05. The lateral demand uses a share ``e`` of the
  longitudinal capacity, ``e^2 + (m ay / C)^2 <= 1``, with ``e`` a free variable: the
  kernel's ellipse factor is the largest ``e`` allowed, so the constraints stay smooth.
* :class:`DoubleTrack`: a four-wheel model with yaw inertia and side slip, lateral and
  longitudinal load transfer as algebraic variables, Magic-Formula lateral tyre forces with a
  load-dependent peak and a friction ellipse per tyre, in the spirit of the double-track model
  of Christ et al. (2019).

References
----------
F. Christ, A. Wischnewski, A. Heilmeier and B. Lohmann, "Time-optimal trajectory planning for a
race car considering variable tyre-road friction coefficients", Vehicle System Dynamics 59(4),
2021 (online 2019), sec. 2-3 (curvilinear coordinates, the time-optimal control problem).
D. P. Kelly and R. S. Sharp, "Time-optimal control of the race car: a numerical method to
emulate the ideal driver", Vehicle System Dynamics 48(12), 2010 (the s-domain formulation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np

from lapsim.simulate import kernel as k
from lapsim.simulate.params import pack_vehicle

#: Speed grid of the engine-force envelope given to the optimizer. [m s^-1]
ENVELOPE_STEP = 0.25
#: Lowest speed the optimizer may choose (the s-domain dynamics divide by it). [m s^-1]
SPEED_MIN = 1.0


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


@dataclass(frozen=True, slots=True)
class PointMass:
    """The point-mass car: the lap simulation's parameters plus the engine-force envelope.

    Build with :meth:`from_vehicle`. ``params`` is the kernel's parameter vector
    (:func:`lapsim.simulate.params.pack_vehicle`), so both see the same numbers.

    Attributes
    ----------
    params : ndarray
        Kernel parameter vector (SI).
    envelope_speed : ndarray
        Speeds of the engine-force envelope, 0 to the top speed. [m s^-1]
    envelope_force : ndarray
        Largest drive force of the powertrain (best gear, full load) at those speeds. [N]
    grip_speed, grip_value : ndarray
        The tyre grip factor against speed, as the kernel samples it. [m s^-1], [-]
    """

    params: np.ndarray
    envelope_speed: np.ndarray
    envelope_force: np.ndarray
    grip_speed: np.ndarray
    grip_value: np.ndarray

    @classmethod
    def from_vehicle(cls, vehicle) -> PointMass:
        """The point-mass model of a :class:`~lapsim.vehicle.config.Vehicle`."""
        pv = pack_vehicle(vehicle)
        speed, force = drive_force_envelope(pv)
        return cls(pv.params, speed, force, pv.grip_speed, pv.grip_value)

    # --- the interface the transcription (lapsim.optimize.ocp_nlp) reads ------------------------
    name: ClassVar[str] = "point_mass"
    #: states, integrated along s
    states: ClassVar[tuple[str, ...]] = ("n", "xi", "v")
    #: controls and algebraic variables, free at every station
    controls: ClassVar[tuple[str, ...]] = ("ay", "fx", "e")
    #: weight of the squared rate of change of a control (per metre, in its scale) [s m]
    smoothing: ClassVar[dict[str, float]] = {"ay": 2e-3, "fx": 2e-3}

    def scales(self) -> dict[str, float]:
        """Typical magnitude of each variable, for scaling the problem."""
        g = float(self.params[k.P_GRAVITY])
        return {"n": 1.0, "xi": 0.1, "v": max(0.5 * self.speed_cap, 10.0), "ay": g,
                "fx": self.weight, "e": 1.0}

    def bounds(self, n_min, n_max) -> dict[str, tuple]:
        """Lower and upper bound of each variable (floats or one value per station)."""
        g = float(self.params[k.P_GRAVITY])
        return {"n": (n_min, n_max), "xi": (-1.2, 1.2), "v": (SPEED_MIN, self.speed_cap),
                "ay": (-20.0 * g, 20.0 * g), "fx": (-self.brake_force, 5.0 * self.weight),
                "e": (0.0, 1.0)}

    def equations(self, kappa, z: dict):
        """dt/ds, the rate d/ds of each state and the path constraints at one station.

        Returns ``(time_rate, rates, constraints)``; each constraint is
        ``(expression, lower, upper)``. See :func:`point_mass_dynamics`.
        """
        v, gfac = z["v"], self.grip_factor(z["v"])
        time_rate, (dn, dxi, dv) = point_mass_dynamics(
            self, kappa, z["n"], z["xi"], v, z["ay"], z["fx"])
        out = [(ellipse_constraint(self, v, z["ay"], z["e"], gfac), -np.inf, 0.0)]
        out += [(c, -np.inf, 0.0) for c in longitudinal_constraints(self, v, z["fx"], z["e"], gfac)]
        out.append(((z["fx"] - self.drive_force(v)) / self.weight, -np.inf, 0.0))
        return time_rate, {"n": dn, "xi": dxi, "v": dv}, out

    def initial(self, guess: Guess) -> dict[str, np.ndarray]:
        """Starting values of every variable from a :class:`Guess`."""
        v = np.maximum(guess.speed, SPEED_MIN)
        gfac = np.interp(v, self.grip_speed, self.grip_value)
        cap = lateral_capacity(self, v, guess.accel_lat, gfac)
        ratio = self.mass * guess.accel_lat / np.maximum(cap, 1e-9)
        fx = self.mass * guess.accel_long + resistance(self, v)
        return {"n": guess.offset, "xi": guess.heading, "v": v, "ay": guess.accel_lat,
                "fx": np.clip(fx, -self.brake_force, None),
                "e": np.sqrt(np.clip(1.0 - ratio * ratio, 0.0, 1.0))}

    # --- scalars ------------------------------------------------------------------------------
    @property
    def mass(self) -> float:
        """Total mass. [kg]"""
        return float(self.params[k.P_MASS])

    @property
    def weight(self) -> float:
        """m g. [N]"""
        return float(self.params[k.P_MASS] * self.params[k.P_GRAVITY])

    @property
    def speed_cap(self) -> float:
        """Top speed (rev limit in top gear). [m s^-1]"""
        return float(self.params[k.P_SPEED_CAP])

    @property
    def brake_force(self) -> float:
        """Largest brake force of the brake system. [N]"""
        return float(self.params[k.P_BRAKE_FORCE])

    @property
    def constant_grip(self) -> bool:
        """Whether the grip factor is 1 at every speed (no pressure/speed surface)."""
        return bool(np.all(self.grip_value == 1.0))

    def grip_factor(self, v):
        """Grip factor at speed ``v`` (1 without a surface; else a smooth spline). [-]"""
        if self.constant_grip:
            return 1.0
        spline = ca.interpolant("grip", "bspline", [self.grip_speed], self.grip_value)
        return spline(v)

    def drive_force(self, v):
        """Largest drive force of the powertrain at ``v``, a cubic spline of the envelope. [N]"""
        spline = ca.interpolant("drive", "bspline", [self.envelope_speed], self.envelope_force)
        return spline(v)


def drive_force_envelope(pv, step: float = ENVELOPE_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Full-load drive force in the best gear against road speed, as the kernel drives.

    The kernel's forward pass uses, in the gear it is in, the full-load torque at the engine
    speed (held at the rev limit, launch speed in first gear) through that gear; with no shift
    time the gear is the one with the most force. This is the upper envelope over the gears,
    sampled from 0 to the top speed.

    Parameters
    ----------
    pv : PackedVehicle
        The kernel arrays of the car.
    step : float
        Sampling step. [m s^-1]

    Returns
    -------
    speed : ndarray
        [m s^-1]
    force : ndarray
        [N]
    """
    p = pv.params
    cap = float(p[k.P_SPEED_CAP])
    speed = np.linspace(0.0, cap, max(int(np.ceil(cap / step)), 8) + 1)
    radius, rev, idle = p[k.P_WHEEL_RADIUS], p[k.P_REV_LIMIT], p[k.P_IDLE]
    force = np.zeros_like(speed)
    for i, v in enumerate(speed):
        best = 0.0
        for g, ratio in enumerate(pv.ratios):
            w = v / radius * ratio
            if w > rev * (1.0 + 1e-9) or (g > 0 and w < idle):
                continue
            if g == 0:
                w = max(w, p[k.P_LAUNCH])
            torque = k.engine_torque(min(w, rev), pv.curve_speed, pv.curve_torque)
            best = max(best, k.wheel_force(torque, ratio, p[k.P_EFFICIENCY], radius))
        force[i] = best
    return speed, force


# --- point-mass physics (the kernel's formulas) ---------------------------------------------


def axle_loads(pm: PointMass, v):
    """Front and rear axle loads from weight and downforce, without load transfer. [N]

    :func:`lapsim.simulate.kernel.axle_loads` without its clip at 0 (a lifting axle).
    """
    p = pm.params
    weight = p[k.P_MASS] * p[k.P_GRAVITY]
    lift = 0.5 * p[k.P_AIR_DENSITY] * p[k.P_LIFT_AREA] * v * v
    front = weight * p[k.P_WEIGHT_FRONT] + lift * p[k.P_AERO_FRONT]
    rear = weight * (1.0 - p[k.P_WEIGHT_FRONT]) + lift * (1.0 - p[k.P_AERO_FRONT])
    return front, rear


def resistance(pm: PointMass, v):
    """Drag plus rolling resistance, :func:`lapsim.simulate.kernel.resistance`. [N]"""
    p = pm.params
    front, rear = axle_loads(pm, v)
    return 0.5 * p[k.P_AIR_DENSITY] * p[k.P_DRAG_AREA] * v * v + p[k.P_ROLLING] * (front + rear)


def tire_mu(pm: PointMass, mu, load, longitudinal: bool = False):
    """Load-sensitive friction of one tyre, lateral or longitudinal. [-]

    With ``longitudinal`` the kernel's :func:`~lapsim.simulate.kernel._tire_mu_long`; else the
    lateral law of :func:`~lapsim.simulate.kernel.lateral_capacity`, per tyre.
    """
    p = pm.params
    sens = p[k.P_LOAD_SENS_LONG if longitudinal else k.P_LOAD_SENS]
    return mu * (1.0 - sens + sens * p[k.P_INV_LOAD_REF] * load)


def _pair_capacity(pm: PointMass, mu, axle_load, transfer):
    """Friction force of one axle's two tyres with ``transfer`` from inner to outer. [N]

    ``(1 - s) A + s / Fz0 (A^2 / 2 + 2 T^2)`` times mu: the kernel's sum over the outer
    (A/2 + T) and inner (A/2 - T) tyre, expanded, so it is smooth in T.
    """
    p = pm.params
    sens, inv0 = p[k.P_LOAD_SENS], p[k.P_INV_LOAD_REF]
    return mu * ((1.0 - sens) * axle_load + sens * inv0 * (0.5 * axle_load * axle_load
                                                            + 2.0 * transfer * transfer))


def lateral_capacity(pm: PointMass, v, ay, gfac=1.0):
    """Largest lateral tyre force at speed ``v`` and lateral acceleration ``ay``. [N]

    :func:`lapsim.simulate.kernel.lateral_capacity`: both axles, lateral load transfer
    ``m ay h share / track``, load-sensitive friction, downforce.
    """
    p = pm.params
    front, rear = axle_loads(pm, v)
    roll = p[k.P_MASS] * ay
    mu = p[k.P_MU_LAT] * gfac
    return (_pair_capacity(pm, mu, front, roll * p[k.P_ROLL_ARM_FRONT])
            + _pair_capacity(pm, mu, rear, roll * p[k.P_ROLL_ARM_REAR]))


def ellipse_constraint(pm: PointMass, v, ay, ellipse, gfac=1.0):
    """Friction ellipse, <= 0 when feasible: ``(m ay)^2 + e^2 C^2 - C^2`` over ``(m g)^2``.

    ``ellipse`` (e, in [0, 1]) is the share of the longitudinal capacity left by the lateral
    demand; the kernel's ``e = sqrt(1 - (m ay / C)^2)`` is the largest e this allows, so with
    e a free variable the longitudinal limits below are the kernel's. [-]
    """
    cap = lateral_capacity(pm, v, ay, gfac) / pm.weight
    lat = pm.mass * ay / pm.weight
    return lat * lat + (ellipse * ellipse - 1.0) * cap * cap


def _mu_bound(pm: PointMass) -> float:
    """An upper bound of the longitudinal friction of a tyre at any load and speed. [-]"""
    p = pm.params
    sens = p[k.P_LOAD_SENS_LONG]
    grip = float(np.max(pm.grip_value))
    if sens >= 0.0:  # grows with the load: bound at the largest axle load the car can see
        front, rear = axle_loads(pm, pm.speed_cap)
        return float(tire_mu(pm, p[k.P_MU_LONG] * grip, 0.5 * max(front, rear), True))
    return float(p[k.P_MU_LONG] * grip * (1.0 - sens))


def longitudinal_constraints(pm: PointMass, v, fx, ellipse, gfac=1.0) -> list:
    """Traction and braking limits on the longitudinal force ``fx``, each <= 0 when feasible.

    ``fx`` is positive driving and negative braking (tyre force along the path). The kernel's
    :func:`~lapsim.simulate.kernel.brake_capacity` and
    :func:`~lapsim.simulate.kernel.traction_capacity` with the friction ellipse factor ``e``
    (see :func:`ellipse_constraint`), multiplied out so that no division remains; the brake
    system's own limit is a bound on ``fx``. Scaled by ``1 / (m g)``. [-]
    """
    p = pm.params
    front, rear = axle_loads(pm, v)
    res = resistance(pm, v)
    hl = p[k.P_H_OVER_L]
    mu_long = p[k.P_MU_LONG] * gfac
    mu_f = ellipse * tire_mu(pm, mu_long, 0.5 * front, longitudinal=True)
    mu_r = ellipse * tire_mu(pm, mu_long, 0.5 * rear, longitudinal=True)
    mu_max = _mu_bound(pm)
    out = []
    brake = -fx
    bias = p[k.P_BRAKE_FRONT]
    # front lock-up: bias B <= mu_f (Fz_f + (B + R) h/L); never binds when bias <= mu_f h/L
    if bias - mu_max * hl > 0.0:
        out.append(bias * brake - mu_f * (front + (brake + res) * hl))
    # rear lock-up: (1 - bias) B <= mu_r (Fz_r - (B + R) h/L)
    out.append((1.0 - bias) * brake - mu_r * (rear - (brake + res) * hl))
    driven = int(p[k.P_DRIVEN])
    total = mu_f * front + mu_r * rear
    # the kernel takes the smaller of the driven axle's limit and the total; the total binds
    # only if the driven axle could take more than the whole front load (rear drive) or
    # gains more than it loses (front drive): then it is kept
    static_front = pm.weight * p[k.P_WEIGHT_FRONT]
    drive_max = float(np.max(pm.envelope_force))
    if driven == k.DRIVEN_REAR and mu_max * hl < 1.0:
        out.append(fx - mu_r * (rear + (fx - res) * hl))  # F <= mu_r (Fz_r + (F - R) h/L)
        if mu_max * hl * drive_max >= _mu_floor(pm) * static_front:
            out.append(fx - total)
    elif driven == k.DRIVEN_FRONT:
        out.append(fx - mu_f * (front - (fx - res) * hl))  # F <= mu_f (Fz_f - (F - R) h/L)
    else:
        out.append(fx - total)
    return [c / pm.weight for c in out]


def _mu_floor(pm: PointMass) -> float:
    """A lower bound of the longitudinal friction of a tyre at any load up to 2 m g. [-]"""
    p = pm.params
    sens = p[k.P_LOAD_SENS_LONG]
    grip = float(np.min(pm.grip_value))
    factor = 1.0 - sens + sens * p[k.P_INV_LOAD_REF] * (2.0 * pm.weight if sens < 0 else 0.0)
    return float(p[k.P_MU_LONG] * grip * max(factor, 0.05))


def point_mass_dynamics(pm: PointMass, kappa, n, xi, v, ay, fx):
    """Right-hand sides d/ds of (n, xi, v) and dt/ds, for the point mass.

    Parameters
    ----------
    kappa : reference-line curvature. [1/m]
    n, xi, v : states: lateral offset [m], relative heading [rad], speed [m s^-1].
    ay, fx : controls: lateral acceleration [m s^-2], longitudinal tyre force [N].

    Returns
    -------
    time_rate : dt/ds. [s/m]
    rates : (dn/ds [-], dxi/ds [1/m], dv/ds [s^-1])
    """
    m = pm.mass
    time_rate = (1.0 - n * kappa) / (v * ca.cos(xi))
    dn = time_rate * v * ca.sin(xi)
    dxi = time_rate * ay / v - kappa
    dv = time_rate * (fx - resistance(pm, v)) / m
    return time_rate, (dn, dxi, dv)


# --- the load-transfer model: double track with yaw dynamics --------------------------------


def magic_formula(slip, peak, b, c, e):
    """Lateral tyre force ``D sin(C atan(B a - E (B a - atan(B a))))``. [N]

    Parameters
    ----------
    slip : slip angle a. [rad]
    peak : peak force D. [N]
    b, c, e : the Magic Formula's stiffness, shape and curvature factors. [-]
    """
    x = b * slip
    return peak * ca.sin(c * ca.atan(x - e * (x - ca.atan(x))))


def _magic_formula_slip(ratio, b, c, e):
    """Slip angle at which the Magic Formula gives ``ratio`` of its peak (rising branch). [rad]"""
    ratio = np.clip(np.abs(ratio), 0.0, 0.95)
    target = np.arcsin(ratio) / c  # atan(B a - E (B a - atan(B a))) at the wanted force
    inner = np.tan(target)
    x = inner.copy()
    for _ in range(30):  # Newton on x - E (x - atan x) = inner, monotone for E <= 1
        residual = x - e * (x - np.arctan(x)) - inner
        x = x - residual / (1.0 - e + e / (1.0 + x * x))
    return x / b


@dataclass(frozen=True, slots=True)
class DoubleTrack:
    """Four wheels, yaw inertia, side slip, load transfer, Magic-Formula tyres.

    States ``n, xi, v, beta, omega`` (offset, heading of the body relative to the reference
    line, speed of the centre of gravity, side-slip angle, yaw rate), controls ``delta``
    (road-wheel steering angle), ``fd`` (drive force, >= 0, on the driven axle, shared
    equally by its wheels), ``fb`` (brake force, <= 0, shared by the brake bias), and the
    algebraic ``ax, ay`` (body-frame accelerations; their equations close the loop between
    the tyre forces and the load transfer they cause). Per wheel: the normal load from weight,
    downforce, longitudinal transfer ``m ax h / L`` and lateral transfer ``m ay h`` split by
    roll stiffness; the lateral force from the Magic Formula at the wheel's slip angle with the
    peak ``D = mu_lat(Fz) Fz``; the longitudinal force from drive, brake and rolling
    resistance; the friction ellipse ``(Fx / mu_long(Fz) Fz)^2 + (Fy / mu_lat(Fz) Fz)^2 <= 1``.
    Drag and downforce act at the centre of gravity. The powertrain and brake limits are the
    point mass's (:class:`PointMass`).
    """

    pm: PointMass
    yaw_inertia: float
    steer_max: float
    b: float
    c: float
    e: float

    name: ClassVar[str] = "load_transfer"
    states: ClassVar[tuple[str, ...]] = ("n", "xi", "v", "beta", "omega")
    controls: ClassVar[tuple[str, ...]] = ("delta", "fd", "fb", "ax", "ay")
    smoothing: ClassVar[dict[str, float]] = {"delta": 2e-2, "fd": 2e-3, "fb": 2e-3}
    #: Steering limit when the car file gives none. [rad]
    STEER_DEFAULT: ClassVar[float] = 0.6

    @classmethod
    def from_vehicle(cls, vehicle) -> DoubleTrack:
        """The load-transfer model of a vehicle; needs ``chassis.yaw_inertia`` and
        ``tire.magic_formula`` (LapsimError naming the missing key otherwise)."""
        from lapsim.errors import LapsimError

        missing = [key for key, value in (("chassis.yaw_inertia", vehicle.chassis.yaw_inertia),
                                          ("tire.magic_formula", vehicle.tire.magic_formula))
                   if value is None]
        if missing:
            raise LapsimError(
                f"mintime model 'load_transfer' needs {' and '.join(missing)} in the vehicle "
                f"file of {vehicle.name!r} (see the tum-research-car preset)")
        mf = vehicle.tire.magic_formula
        steer = vehicle.chassis.steer_max
        return cls(PointMass.from_vehicle(vehicle), float(vehicle.chassis.yaw_inertia),
                   cls.STEER_DEFAULT if steer is None else float(steer), mf.B, mf.C, mf.E)

    # --- geometry ------------------------------------------------------------------------
    def _p(self, key):
        return float(self.pm.params[key])

    @property
    def lengths(self) -> tuple[float, float]:
        """Distances from the centre of gravity to the front and rear axle. [m]"""
        wheelbase = self._p(k.P_WHEELBASE)
        front_share = self._p(k.P_WEIGHT_FRONT)
        return wheelbase * (1.0 - front_share), wheelbase * front_share

    def scales(self) -> dict[str, float]:
        """Typical magnitude of each variable, for scaling the problem."""
        g = self._p(k.P_GRAVITY)
        return {"n": 1.0, "xi": 0.1, "v": max(0.5 * self.pm.speed_cap, 10.0), "beta": 0.05,
                "omega": 0.5, "delta": 0.05, "fd": self.pm.weight, "fb": self.pm.weight,
                "ax": g, "ay": g}

    def bounds(self, n_min, n_max) -> dict[str, tuple]:
        """Lower and upper bound of each variable (floats or one value per station)."""
        g = self._p(k.P_GRAVITY)
        return {"n": (n_min, n_max), "xi": (-1.2, 1.2), "v": (SPEED_MIN, self.pm.speed_cap),
                "beta": (-0.5, 0.5), "omega": (-5.0, 5.0),
                "delta": (-self.steer_max, self.steer_max), "fd": (0.0, 5.0 * self.pm.weight),
                "fb": (-self.pm.brake_force, 0.0), "ax": (-10.0 * g, 10.0 * g),
                "ay": (-10.0 * g, 10.0 * g)}

    # --- the model -------------------------------------------------------------------------
    def wheel_loads(self, v, ax, ay):
        """Normal loads (front left, front right, rear left, rear right). [N]"""
        p = self.pm.params
        m, h = p[k.P_MASS], p[k.P_CG_HEIGHT]
        front, rear = axle_loads(self.pm, v)
        shift = m * ax * h / p[k.P_WHEELBASE]
        roll_front = m * ay * h * p[k.P_ROLL_FRONT] / p[k.P_TRACK_FRONT]
        roll_rear = m * ay * h * (1.0 - p[k.P_ROLL_FRONT]) / p[k.P_TRACK_REAR]
        front, rear = front - shift, rear + shift
        return (0.5 * front - roll_front, 0.5 * front + roll_front,
                0.5 * rear - roll_rear, 0.5 * rear + roll_rear)

    def equations(self, kappa, z: dict):
        """dt/ds, the rate d/ds of each state and the path constraints at one station."""
        p, pm = self.pm.params, self.pm
        m = p[k.P_MASS]
        v, beta, omega, delta = z["v"], z["beta"], z["omega"], z["delta"]
        lf, lr = self.lengths
        half_f, half_r = 0.5 * p[k.P_TRACK_FRONT], 0.5 * p[k.P_TRACK_REAR]
        gfac = pm.grip_factor(v)
        loads = self.wheel_loads(v, z["ax"], z["ay"])
        vx, vy = v * ca.cos(beta), v * ca.sin(beta)
        slips = (delta - ca.atan((vy + lf * omega) / (vx - half_f * omega)),
                 delta - ca.atan((vy + lf * omega) / (vx + half_f * omega)),
                 -ca.atan((vy - lr * omega) / (vx - half_r * omega)),
                 -ca.atan((vy - lr * omega) / (vx + half_r * omega)))
        driven = int(p[k.P_DRIVEN])
        share_f = {k.DRIVEN_FRONT: 1.0, k.DRIVEN_REAR: 0.0}.get(driven, p[k.P_WEIGHT_FRONT])
        bias = p[k.P_BRAKE_FRONT]
        long_share = (share_f, share_f, 1.0 - share_f, 1.0 - share_f)
        brake_share = (bias, bias, 1.0 - bias, 1.0 - bias)
        forces, out = [], []
        for i in range(4):
            fz = loads[i]
            mu_lat = tire_mu(pm, p[k.P_MU_LAT] * gfac, fz) * fz
            mu_long = tire_mu(pm, p[k.P_MU_LONG] * gfac, fz, longitudinal=True) * fz
            fy = magic_formula(slips[i], mu_lat, self.b, self.c, self.e)
            fx = 0.5 * (long_share[i] * z["fd"] + brake_share[i] * z["fb"]) - p[k.P_ROLLING] * fz
            # no separate fz > 0: the ellipse divides by the load, so with drive or brake
            # force on a wheel its load cannot pass through zero
            out.append(((fx / mu_long) ** 2 + (fy / mu_lat) ** 2, -np.inf, 1.0))
            forces.append((fx, fy))
        (fx_fl, fy_fl), (fx_fr, fy_fr), (fx_rl, fy_rl), (fx_rr, fy_rr) = forces
        cos_d, sin_d = ca.cos(delta), ca.sin(delta)
        fxb_fl, fyb_fl = fx_fl * cos_d - fy_fl * sin_d, fx_fl * sin_d + fy_fl * cos_d
        fxb_fr, fyb_fr = fx_fr * cos_d - fy_fr * sin_d, fx_fr * sin_d + fy_fr * cos_d
        drag = 0.5 * p[k.P_AIR_DENSITY] * p[k.P_DRAG_AREA] * v * v
        force_x = fxb_fl + fxb_fr + fx_rl + fx_rr - drag
        force_y = fyb_fl + fyb_fr + fy_rl + fy_rr
        moment = (lf * (fyb_fl + fyb_fr) - lr * (fy_rl + fy_rr)
                  + half_f * (fxb_fr - fxb_fl) + half_r * (fx_rr - fx_rl))
        out.append(((m * z["ax"] - force_x) / pm.weight, 0.0, 0.0))
        out.append(((m * z["ay"] - force_y) / pm.weight, 0.0, 0.0))
        out.append(((z["fd"] - pm.drive_force(v)) / pm.weight, -np.inf, 0.0))
        course = z["xi"] + beta
        time_rate = (1.0 - z["n"] * kappa) / (v * ca.cos(course))
        rates = {
            "n": time_rate * v * ca.sin(course),
            "xi": time_rate * omega - kappa,
            "v": time_rate * (force_x * ca.cos(beta) + force_y * ca.sin(beta)) / m,
            "beta": time_rate * ((force_y * ca.cos(beta) - force_x * ca.sin(beta)) / (m * v)
                                 - omega),
            "omega": time_rate * moment / self.yaw_inertia,
        }
        return time_rate, rates, out

    def initial(self, guess: Guess) -> dict[str, np.ndarray]:
        """Starting values from a :class:`Guess`: steady-state slip angles for the lateral
        acceleration of the line, split between the axles by the static weights."""
        pm = self.pm
        p = pm.params
        v = np.maximum(guess.speed, SPEED_MIN)
        lf, lr = self.lengths
        ay, ax = guess.accel_lat, guess.accel_long
        loads = [np.asarray(f, dtype=float) for f in self.wheel_loads(v, ax, ay)]
        gfac = np.interp(v, pm.grip_speed, pm.grip_value)
        peak_f = sum(tire_mu(pm, p[k.P_MU_LAT] * gfac, fz) * fz for fz in loads[:2])
        peak_r = sum(tire_mu(pm, p[k.P_MU_LAT] * gfac, fz) * fz for fz in loads[2:])
        wheelbase = lf + lr
        need_f, need_r = pm.mass * ay * lr / wheelbase, pm.mass * ay * lf / wheelbase
        sign = np.sign(ay)
        slip_f = sign * _magic_formula_slip(need_f / np.maximum(peak_f, 1.0), self.b, self.c,
                                            self.e)
        slip_r = sign * _magic_formula_slip(need_r / np.maximum(peak_r, 1.0), self.b, self.c,
                                            self.e)
        kappa = guess.curvature
        beta = lr * kappa - slip_r
        delta = slip_f + beta + lf * kappa
        fx = pm.mass * ax + resistance(pm, v)
        drive = np.clip(fx, 0.0, pm.envelope_force.max())
        return {"n": guess.offset, "xi": guess.heading - beta, "v": v, "beta": beta,
                "omega": v * kappa, "delta": np.clip(delta, -self.steer_max, self.steer_max),
                "fd": np.minimum(drive, np.interp(v, pm.envelope_speed, pm.envelope_force)),
                "fb": np.clip(fx, -pm.brake_force, 0.0), "ax": ax, "ay": ay}

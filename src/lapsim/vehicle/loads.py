"""Normal loads on the axles: static weight, downforce and load transfer.

Rigid-body steady-state load transfer, without roll-centre geometry: a longitudinal
acceleration ``ax`` moves ``m ax h / L`` from the front to the rear axle; a lateral acceleration
``ay`` moves ``m ay h`` (a roll moment) from the inner to the outer wheels, shared between the
axles in proportion to their roll stiffness.

References
----------
W. F. Milliken and D. L. Milliken, *Race Car Vehicle Dynamics*, 1995, ch. 18 (load transfer).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def longitudinal_load_transfer(mass, accel_long, cg_height, wheelbase):
    """Load moved from the front axle to the rear axle under a longitudinal acceleration.

    Parameters
    ----------
    mass : float
        Vehicle mass. [kg]
    accel_long : float
        Longitudinal acceleration, positive forward (braking is negative). [m s^-2]
    cg_height : float
        Height of the centre of gravity above the ground. [m]
    wheelbase : float
        Distance between the axles. [m]

    Returns
    -------
    float
        m ax h / L, added to the rear axle and taken from the front. [N]

    >>> round(longitudinal_load_transfer(1000.0, 9.81, 0.5, 2.5), 1)
    1962.0
    """
    return mass * accel_long * cg_height / wheelbase


@njit(cache=True)
def lateral_load_transfer(mass, accel_lat, cg_height, track, roll_stiffness_share):
    """Load moved from the inner to the outer wheel of one axle in a steady corner.

    Parameters
    ----------
    mass : float
        Vehicle mass. [kg]
    accel_lat : float
        Lateral acceleration (its magnitude is used). [m s^-2]
    cg_height : float
        Height of the centre of gravity. [m]
    track : float
        Track width of this axle. [m]
    roll_stiffness_share : float
        Share of the total roll stiffness carried by this axle. [-]

    Returns
    -------
    float
        Load transfer on this axle, >= 0. [N]

    >>> round(lateral_load_transfer(1000.0, 9.81, 0.5, 1.5, 0.5), 1)
    1635.0
    """
    return mass * abs(accel_lat) * cg_height * roll_stiffness_share / track

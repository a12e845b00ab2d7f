"""Brakes: the largest brake force, limited by the brakes and by wheel lock-up.

With a fixed front share ``bias`` of the brake force, braking moves load
``(F + R) h / L`` to the front axle (``R`` drag plus rolling resistance, which decelerate too);
the front axle locks when ``bias F > mu_f (Fz_f + (F + R) h / L)``, the rear when
``(1 - bias) F > mu_r (Fz_r - (F + R) h / L)``. Solving both for F gives the limits below.

References
----------
R. Limpert, *Brake Design and Safety*, 3rd ed., SAE, 2011, ch. 7 (braking force distribution).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def brake_force_limit(max_force, bias_front, mu_front, mu_rear, load_front, load_rear,
                      resistance, h_over_l):
    """Largest total brake force before either axle locks or the brakes run out.

    Parameters
    ----------
    max_force : float
        Largest force the brakes can make. [N]
    bias_front : float
        Front share of the brake force. [-]
    mu_front, mu_rear : float
        Longitudinal friction left on each axle (after the friction ellipse). [-]
    load_front, load_rear : float
        Axle loads before the braking load transfer (weight and downforce). [N]
    resistance : float
        Drag plus rolling resistance, which decelerate the car too. [N]
    h_over_l : float
        Centre-of-gravity height over wheelbase. [-]

    Returns
    -------
    float
        Brake force, >= 0. [N]

    >>> round(brake_force_limit(1e5, 0.5, 1.0, 1.0, 5000.0, 5000.0, 0.0, 0.2), 1)
    7142.9
    """
    force = max_force
    denom = bias_front - mu_front * h_over_l
    if denom > 0.0:  # otherwise the front cannot lock: transfer outgrows the front share
        force = min(force, mu_front * (load_front + resistance * h_over_l) / denom)
    rear = mu_rear * (load_rear - resistance * h_over_l) / ((1.0 - bias_front) + mu_rear * h_over_l)
    force = min(force, max(rear, 0.0))
    return max(force, 0.0)

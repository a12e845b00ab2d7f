"""The measured figures of ``docs/methods/centerline.md`` and ``docs/methods/mincurv.md``.

Run with ``python benchmarks/method_figures.py NAME`` (NAME: ``centerline``, ``tum``,
``solvers`` or ``skidpad``; none: all). Prints figures; asserts nothing. Each page names the
NAME that measured each of its figures; timings are single runs or the best of a few, on
whatever machine runs this.

- ``centerline``: Monza with the formula car, the lap on the reference line (the
  ``centerline`` method) and on the exact middle of every gate (lambda = 0.5).
- ``tum``: the ``mincurv`` line (formula car, default step; the default margin 0.25 m and
  none) against TUM's published minimum-curvature race lines of Silverstone, Monza and
  Sepang: the distance from each of their points to this line, the integral of the squared
  curvature of both, and how close each comes to the track's edges.
- ``solvers``: Silverstone at a 3 m step with the formula car: the first curvature QP (at
  the reference line) with Clarabel and with OSQP, and ``mincurv`` with Clarabel's iterative
  refinement on and off.
- ``skidpad``: the FS skidpad with the FS car, ``mincurv`` against the centerline.
"""

from __future__ import annotations

import sys

from bench_mincurv import best_run  # benchmarks/ is on sys.path when this runs as a script

REPEATS = 3


def centerline() -> None:
    import numpy as np

    from lapsim import load_track, load_vehicle, optimize_line
    from lapsim.simulate.lap import simulate_lap

    track, car = load_track("Monza"), load_vehicle("formula")
    reference = optimize_line(track, car, "centerline")
    middle = simulate_lap(track, car, line=np.full(len(track), 0.5)).lap_time
    print(
        f"centerline: Monza, formula car, step {track.step:g} m: reference line "
        f"{reference.lap_time:.2f} s, middle of every gate (lambda = 0.5) {middle:.2f} s"
    )


def tum() -> None:
    import numpy as np
    from scipy.spatial import cKDTree

    from lapsim import load_track, load_vehicle, optimize_line
    from lapsim.io.track_catalog import data_path
    from lapsim.optimize.curvature_qp import spline_state
    from lapsim.track import geometry

    car = load_vehicle("formula")
    for name, margin in [
        (name, margin) for margin in (None, 0.0) for name in ("Silverstone", "Monza", "Sepang")
    ]:
        track = load_track(name)
        res = optimize_line(track, car, "mincurv", margin=margin)
        theirs = np.loadtxt(data_path(f"racetrack-database/racelines/{name}.csv"), delimiter=",")
        if np.allclose(theirs[0], theirs[-1]):
            theirs = theirs[:-1]
        ours = geometry.resample_points(res.path.points, True, 0.1).points
        distance, _ = cKDTree(ours).query(theirs)
        gates = track.gate_point(res.lam)
        edges = np.vstack(
            [
                geometry.resample_points(edge, True, 0.05).points
                for edge in (track.gate_left, track.gate_right)
            ]
        )
        room = [cKDTree(edges).query(line)[0].min() for line in (res.path.points, theirs)]
        print(
            f"tum: {name} (formula car, step {track.step:g} m, margin "
            f"{'default' if margin is None else f'{margin:g} m'}, {res.iterations} "
            f"re-linearizations): distance from TUM's line to this one mean "
            f"{np.mean(distance):.2f} m, median {np.median(distance):.2f} m, max "
            f"{np.max(distance):.1f} m; integral of kappa^2 this "
            f"{spline_state(gates, True).objective:.3f} 1/m, TUM's "
            f"{spline_state(theirs, True).objective:.3f} 1/m; closest to an edge (centre of "
            f"the car) this {room[0]:.2f} m, TUM's {room[1]:.2f} m"
        )


def solvers() -> None:
    import dataclasses

    import numpy as np
    import osqp
    from scipy import sparse

    from lapsim import load_track, load_vehicle
    from lapsim.optimize.common import lambda_limits, offset_to_lambda
    from lapsim.optimize.curvature_qp import ClarabelSettings, curvature_model, solve_curvature_qp
    from lapsim.optimize.mincurv import mincurv
    from lapsim.optimize.shortest import OsqpSettings

    track, car = load_track("Silverstone", step=3.0), load_vehicle("formula")
    lo, hi = lambda_limits(track, car)
    gate = track.gate_right - track.gate_left
    width = np.hypot(gate[:, 0], gate[:, 1])
    lam = np.clip(offset_to_lambda(track, np.zeros(len(track))), lo, hi)
    model = curvature_model(track.gate_left + lam[:, None] * gate, gate / width[:, None], True)
    u_lo, u_hi = (lo - lam) * width, (hi - lam) * width
    n = len(track)

    t_clarabel, sol = best_run(lambda: solve_curvature_qp(model, u_lo, u_hi), REPEATS)
    residual = np.max(np.abs(model.E @ sol.z - model.r))
    print(
        f"solvers: Silverstone @ 3 m ({n} gates), the first curvature QP: Clarabel "
        f"{sol.status} in {sol.iterations} iterations, {t_clarabel * 1e3:.0f} ms "
        f"({t_clarabel / sol.iterations * 1e3:.1f} ms per iteration); spline system "
        f"|E z - r| <= {residual:.1e}"
    )

    def solve_osqp():
        P = 2.0 * (model.R.T @ model.R)
        q = -2.0 * (model.R.T @ model.rho)
        A = sparse.vstack([model.E, sparse.eye(n, 3 * n)], format="csc")
        solver = osqp.OSQP()
        solver.setup(
            sparse.triu(P, format="csc"),
            q,
            A,
            np.concatenate([model.r, u_lo]),
            np.concatenate([model.r, u_hi]),
            **dataclasses.asdict(OsqpSettings()),
        )
        return solver.solve(raise_error=False)

    t_osqp, res = best_run(solve_osqp, REPEATS)
    print(
        f"solvers: the same QP with OSQP (OsqpSettings() defaults): {res.info.status} in "
        f"{res.info.iter} ADMM iterations, {t_osqp:.2f} s"
    )
    off = mincurv(track, car)
    on = mincurv(track, car, solver=ClarabelSettings(iterative_refinement_enable=True))
    for label, result in (("off (default)", off), ("on", on)):
        print(
            f"solvers: mincurv, iterative refinement {label}: {result.iterations} QPs, "
            f"{result.extra['qp_time_s'] / result.iterations * 1e3:.0f} ms per QP (set-up "
            f"and solve), lap {result.lap_time:.4f} s"
        )
    print(
        f"solvers: the two lines differ by at most "
        f"{np.max(np.abs(on.lam - off.lam) * track.width):.1e} m"
    )


def skidpad() -> None:
    from lapsim import load_track, load_vehicle, optimize_line

    track, car = load_track("skidpad"), load_vehicle("fsae")
    times = {m: optimize_line(track, car, m).lap_time for m in ("centerline", "mincurv")}
    print(
        f"skidpad: fsae car, step {track.step:g} m: centerline {times['centerline']:.3f} s, "
        f"mincurv {times['mincurv']:.3f} s"
    )


FIGURES = {"centerline": centerline, "tum": tum, "solvers": solvers, "skidpad": skidpad}


def main(names: list[str]) -> None:
    for name in names or list(FIGURES):
        FIGURES[name]()


if __name__ == "__main__":
    main(sys.argv[1:])

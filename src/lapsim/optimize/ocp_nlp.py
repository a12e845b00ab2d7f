"""The minimum-lap-time optimal control problem as a sparse NLP, and its IPOPT solve.

:class:`Problem` transcribes one model of :mod:`lapsim.optimize.ocp_models` on a uniform grid
along the track by the trapezoidal rule: states, controls and algebraic variables at every
station, periodic on a closed circuit (a flying lap), from a given start state on an open course,
scaled by the model's typical magnitudes. :meth:`Problem.solve` runs IPOPT
(exact Hessian, MUMPS, silent unless asked) with an iteration callback that records the lap
time of every iterate, keeps the best feasible one, reports progress and turns Ctrl-C
(KeyboardInterrupt) into a clean stop. Used by :func:`lapsim.optimize.mintime.optimize_mintime`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy import sparse

from lapsim import interrupt
from lapsim.optimize.common import grid_step
from lapsim.optimize.result import LineStatus

#: An iterate counts as feasible when no constraint (in the problem's scaling) is violated by
#: more than this. [-]
FEASIBILITY_TOL = 1e-6
#: IPOPT's barrier parameter, and how far it pushes the start inside the bounds, when a solve
#: starts from a solution of the same problem with other data and its multipliers. [-]
WARM_MU, WARM_PUSH = 1e-4, 1e-4

_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_MAX_ITER = ("Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded")


@dataclass
class Outcome:
    """What one IPOPT solve returned: lapsim status, IPOPT's status, the iterate, the record."""

    status: LineStatus
    message: str
    ipopt_status: str
    iterations: int
    values: dict  # every variable at the returned iterate, unscaled
    lap_time: float  # [s] optimal control lap time of ``values``
    history: list
    best_values: dict | None
    best_iteration: int
    build_time: float = 0.0  # [s] building the NLP and the solver
    solve_time: float = 0.0  # [s] inside IPOPT
    model: str = ""  # name of the model solved
    # the multipliers of the bounds and the constraints at ``values`` (a converged solve's),
    # to warm-start a solve of the same problem with other data
    multipliers: tuple[np.ndarray, np.ndarray] | None = None


class Problem:
    """The NLP of one model on one grid, with its bounds and starting point (all scaled).

    Variables are scaled (``w = z / scale``) and those of station k are contiguous
    (``w[k * nv:(k + 1) * nv]``). One SX function of a single station gives the rates of the
    states, dt/ds and the path constraints there; it and its exact first and second
    derivatives are mapped over all stations at once. The trapezoidal defects
    ``w_{k+1} - w_k - h/2 (f_k + f_{k+1})`` are linear in those outputs, so the sparse
    Jacobian and Lagrangian Hessian of the whole lap are assembled from the mapped station
    blocks by constant sparse matrices (each station's model is differentiated once). The
    build costs the same on any track length, and IPOPT gets exact derivatives without
    CasADi colouring the whole-lap graph.
    """

    def __init__(self, ocp, grid, n_min, n_max, guess, fixed_start=None, data=None):
        """``guess`` is a :class:`~lapsim.optimize.ocp_models.Guess` or the values of every
        variable (a previous solution); ``data`` the station data the model reads beyond the
        curvature (``ocp.data_names``, one value per station, and what its bounds read);
        ``fixed_start`` maps state names to their values at the first station (open courses:
        the start speed); a closed grid is periodic and fixes none."""
        from lapsim.optimize.ocp_models import Guess

        began = time.perf_counter()
        self.model = ocp.name.replace("_", " ")
        self.names = ocp.states + ocp.controls
        count, nv, ns = len(grid), len(self.names), len(ocp.states)
        self.count = count
        scales = ocp.scales()
        self.scales = np.array([scales[name] for name in self.names])
        data = dict(data or {})
        # the links: a variable at the next station equals another here (same scale)
        links = [(self.names.index(a), self.names.index(b)) for a, b in ocp.links]
        for a, b in ocp.links:
            assert scales[a] == scales[b], (a, b)
        nl = len(links)
        # --- one station, symbolically: out = [rates of the states; dt/ds; path constraints]
        data_names = ("kappa", *ocp.data_names)
        x, d = ca.SX.sym("x", nv), ca.SX.sym("d", len(data_names))
        z = {name: scales[name] * x[i] for i, name in enumerate(self.names)}
        time_rate, rates, path = ocp.equations({name: d[i] for i, name in enumerate(data_names)}, z)
        out = ca.vertcat(
            *[rates[nm] / scales[nm] for nm in ocp.states],
            time_rate,
            *[expr for expr, _, _ in path],
        )
        jac = ca.jacobian(out, x)
        weights = ca.SX.sym("weights", out.shape[0])
        hess = ca.triu(ca.hessian(ca.dot(weights, out), x)[0])

        def mapped(name, inputs, outputs):
            return ca.Function(name, inputs, outputs).map(count, "serial")

        station = mapped("station", [x, d], [out])
        station_rate = mapped("station_rate", [x, d], [time_rate])
        station_time = mapped("station_time", [x, d], [time_rate, ca.gradient(time_rate, x)])
        station_jac = mapped("station_jac", [x, d], [out, jac.nz[:]])
        station_hess = mapped("station_hess", [x, d, weights], [hess.nz[:]])

        # --- the whole lap ----------------------------------------------------------------
        # a closed grid's last station links to its first; an open course's last defect
        # (end to start) is kept in the layout but left free, so the structure is the same
        closed = bool(grid.closed)
        h = grid_step(grid)
        quadrature = np.full(count, h)  # trapezoidal weights of dt/ds over the stations
        if not closed:
            quadrature[[0, -1]] *= 0.5
        quad_row = ca.DM(quadrature[None, :])
        per, total = ns + nl + len(path), nv * count
        w, p = ca.MX.sym("w", total), ca.MX.sym("p", 0, 1)
        at = ca.reshape(w, nv, count)
        columns = [grid.curvature] + [data[name] for name in ocp.data_names]
        kap = ca.DM(np.vstack([np.broadcast_to(np.asarray(c, float), (count,)) for c in columns]))

        def constraints(outs):  # defects, links and path constraints, station by station
            rate = outs[:ns, :]
            defect = (
                ca.horzcat(at[:ns, 1:], at[:ns, :1])
                - at[:ns, :]
                - 0.5 * h * (rate + ca.horzcat(rate[:, 1:], rate[:, :1]))
            )
            linked = [ca.horzcat(at[a, 1:], at[a, :1]) - at[b, :] for a, b in links]
            return ca.vec(ca.vertcat(defect, *linked, outs[ns + 1 :, :]))

        penalty = _penalty(ocp.smoothing, self.names, count, h, closed)
        pen = _casadi_matrix(penalty)

        def objective(time_rates):
            lap = ca.sum2(time_rates * quad_row)
            return lap, lap + 0.5 * ca.bilin(pen, w, w)

        lap_time, f = objective(station_rate(at, kap))
        rates_t, grads = station_time(at, kap)
        grad_f = ca.vec(grads * ca.repmat(quad_row, nv, 1)) + ca.mtimes(pen, w)
        jac_sum, jac_const, jac_sp = _jacobian_layout(jac.sparsity(), ns, nv, per, count, h, links)
        outs_j, jac_nz = station_jac(at, kap)
        jac_g = ca.MX(jac_sp, ca.mtimes(jac_sum, ca.vec(jac_nz)) + jac_const)
        # Hessian of the Lagrangian: each station's block with weights on its outputs from
        # the multipliers (a station's rates enter the defects before and after it), plus
        # the constant Hessian of the smoothing penalty
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", per * count)
        lam = ca.reshape(lam_g, per, count)
        lam_defect = lam[:ns, :]
        station_weights = ca.vertcat(
            -0.5 * h * (lam_defect + ca.horzcat(lam_defect[:, -1:], lam_defect[:, :-1])),
            lam_f * quad_row,
            lam[ns + nl :, :],
        )
        rows, cols = (np.asarray(a) for a in hess.sparsity().get_triplet())
        first = np.arange(count)[:, None] * nv
        upper = sparse.triu(penalty).tocoo()
        hess_sum, hess_const, hess_sp = _assemble(
            [(first + rows, first + cols, np.arange(rows.size * count).reshape(count, -1), 1.0)],
            (upper.row, upper.col, upper.data),
            rows.size * count,
            total,
            total,
        )
        hess_nz = station_hess(at, kap, station_weights)
        hess_l = ca.MX(hess_sp, ca.mtimes(hess_sum, ca.vec(hess_nz)) + lam_f * hess_const)
        self.nlp = {"x": w, "f": f, "g": constraints(station(at, kap))}
        self.derivatives = {
            "grad_f": ca.Function("grad_f", [w, p], [objective(rates_t)[1], grad_f]),
            "jac_g": ca.Function("jac_g", [w, p], [constraints(outs_j), jac_g]),
            "hess_lag": ca.Function("hess_lag", [w, p, lam_f, lam_g], [hess_l]),
        }
        self.lap_time_fn = ca.Function("lap_time", [w], [lap_time])

        # --- bounds and start -------------------------------------------------------------
        lower = np.tile([0.0] * (ns + nl) + [lo for _, lo, _ in path], count).astype(float)
        upper = np.tile([0.0] * (ns + nl) + [hi for _, _, hi in path], count).astype(float)
        if not closed:  # no defect or link from the end back to the start
            last = slice((count - 1) * per, (count - 1) * per + ns + nl)
            lower[last], upper[last] = -np.inf, np.inf
        self.lbg, self.ubg = lower, upper
        values = ca.MX.sym("g", per * count)
        self.violation_fn = ca.Function(
            "violation",
            [values],
            [
                ca.mmax(
                    ca.fmax(ca.DM(np.maximum(lower, -1e300)) - values, 0)
                    + ca.fmax(values - ca.DM(np.minimum(upper, 1e300)), 0)
                )
            ],
        )
        bounds = ocp.bounds(n_min, n_max, data)
        initial = ocp.initial(guess, data) if isinstance(guess, Guess) else guess
        lo, hi, start = (np.empty((nv, count)) for _ in range(3))
        for i, name in enumerate(self.names):
            lo[i] = np.broadcast_to(np.asarray(bounds[name][0], dtype=float), (count,))
            hi[i] = np.broadcast_to(np.asarray(bounds[name][1], dtype=float), (count,))
            start[i] = np.asarray(initial[name], dtype=float)
        for name, value in (fixed_start or {}).items():
            i = self.names.index(name)
            lo[i, 0] = hi[i, 0] = start[i, 0] = float(value)
        scale = self.scales[:, None]
        self.lbx = (lo / scale).ravel(order="F")
        self.ubx = (hi / scale).ravel(order="F")
        self.x0 = np.clip((start / scale).ravel(order="F"), self.lbx, self.ubx)
        self.build_time = time.perf_counter() - began

    def unpack(self, w) -> dict:
        """Every variable of a (scaled) iterate, unscaled, one array per name."""
        at = np.asarray(w, dtype=float).reshape((self.count, len(self.names)))
        return {name: at[:, i] * self.scales[i] for i, name in enumerate(self.names)}

    def solve(self, *, max_iter, tol, verbose, progress, multipliers=None) -> Outcome:
        """Run IPOPT from the start point; see :func:`~lapsim.optimize.mintime.optimize_mintime`
        for the options. ``multipliers`` (an :class:`Outcome`'s, of a problem of the same
        model on the same grid) warm-start the solve at that point: the start is then taken
        as near the solution, with a small barrier parameter."""
        monitor = _Monitor(self, progress)
        options: dict[str, Any] = {
            "iteration_callback": monitor,
            "print_time": bool(verbose),
            "ipopt.print_level": 5 if verbose else 0,
            "ipopt.sb": "yes",
            "ipopt.linear_solver": "mumps",
            "ipopt.hessian_approximation": "exact",
            "ipopt.max_iter": int(max_iter),
            "ipopt.tol": float(tol),
            # the start is near-optimal but sits on many limits (the lap simulation drives at
            # them): pushing it well inside the bounds at a moderate barrier parameter took
            # the fewest iterations (Nuerburgring: 31 against 58 with IPOPT's defaults)
            "ipopt.mu_init": 1e-3,
            "ipopt.bound_push": 0.1,
            "ipopt.bound_frac": 0.1,
            # stop on a stalled but feasible and complementary iterate (the objective changes
            # by < 1e-7 over 5 iterations; dual infeasibility not checked): the double-track
            # problem is degenerate enough that the last digits of dual infeasibility can take
            # as many iterations again as the solve itself, without moving the lap time
            "ipopt.acceptable_tol": 1e10,
            "ipopt.acceptable_iter": 5,
            "ipopt.acceptable_constr_viol_tol": 1e-6,
            "ipopt.acceptable_compl_inf_tol": 1e-6,
            "ipopt.acceptable_obj_change_tol": 1e-7,
        }
        if multipliers is not None:
            # a solution of the same problem with other station data (another gear schedule):
            # start on it, with its multipliers, at a small barrier parameter (Monza with the
            # STI: 20 to 40 iterations a round instead of 50 to 75)
            options.update(
                {
                    "ipopt.warm_start_init_point": "yes",
                    "ipopt.mu_init": WARM_MU,
                    "ipopt.warm_start_bound_push": WARM_PUSH,
                    "ipopt.warm_start_bound_frac": WARM_PUSH,
                    "ipopt.warm_start_slack_bound_push": WARM_PUSH,
                    "ipopt.warm_start_slack_bound_frac": WARM_PUSH,
                    "ipopt.warm_start_mult_bound_push": WARM_PUSH,
                }
            )
        options.update(self.derivatives)
        began = time.perf_counter()
        if interrupt.requested():
            raise KeyboardInterrupt(interrupt.reason())
        solver = ca.nlpsol("mintime", "ipopt", self.nlp, options)
        build_time = self.build_time + time.perf_counter() - began
        began = time.perf_counter()
        interrupted = False
        try:
            duals = {}
            if multipliers is not None:
                duals = {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
            sol = solver(
                x0=self.x0, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg, **duals
            )
            w, stats = np.asarray(sol["x"]).ravel(), solver.stats()
            found = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
            ipopt_status = str(stats.get("return_status", "unknown"))
            iterations = int(stats.get("iter_count", monitor.iteration))
        except KeyboardInterrupt:
            interrupted = True
            w = monitor.last if monitor.last is not None else self.x0
            ipopt_status, iterations = "interrupted", monitor.iteration
            found = None
        solve_time = time.perf_counter() - began
        interrupted = interrupted or monitor.interrupted or ipopt_status == "User_Requested_Stop"
        if interrupted:
            status = LineStatus.INTERRUPTED
            message = f"interrupted after {iterations} IPOPT iterations"
        elif ipopt_status in _CONVERGED:
            status = LineStatus.CONVERGED
            message = f"IPOPT: {ipopt_status} in {iterations} iterations"
        elif ipopt_status in _MAX_ITER:
            status = LineStatus.MAX_ITERATIONS
            message = (
                f"IPOPT stopped at the iteration limit ({ipopt_status}, {iterations} iterations)"
            )
        else:
            status = LineStatus.SOLVER_FAILED
            message = f"IPOPT failed: {ipopt_status} after {iterations} iterations"
        best = None if monitor.best is None else self.unpack(monitor.best)
        return Outcome(
            status=status,
            message=message,
            ipopt_status=ipopt_status,
            iterations=iterations,
            values=self.unpack(w),
            lap_time=float(self.lap_time_fn(w)),
            history=monitor.history,
            best_values=best,
            best_iteration=monitor.best_iteration,
            build_time=build_time,
            solve_time=solve_time,
            model=self.model,
            multipliers=found if status == LineStatus.CONVERGED else None,
        )


def _penalty(
    smoothing: dict, names, count: int, h: float, closed: bool = True
) -> sparse.csc_matrix:
    """``P`` of the smoothing penalty ``0.5 w' P w = sum_k weight / h (w_{k+1} - w_k)^2``
    over the smoothed (scaled) controls, periodic when ``closed``."""
    nv, total = len(names), len(names) * count
    stations = np.arange(count if closed else count - 1)
    rows, cols, vals = [], [], []
    for name, weight in smoothing.items():
        i = names.index(name)
        a, b = stations * nv + i, (stations + 1) % count * nv + i
        coef = np.full(stations.size, 2.0 * weight / h)
        rows += [a, b, a, b]
        cols += [a, b, b, a]
        vals += [coef, coef, -coef, -coef]
    if not rows:
        return sparse.csc_matrix((total, total))
    return sparse.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(total, total)
    ).tocsc()


def _jacobian_layout(station_sparsity, ns: int, nv: int, per: int, count: int, h: float, links=()):
    """How the stations' Jacobian nonzeros (``out`` by ``x``) build the constraint Jacobian.

    Row ``r < ns`` of a station's ``out`` is a state's rate: it enters that station's defect
    and the one before, times ``-h/2``; row ``ns`` (dt/ds) is not a constraint; the rows after
    it are the path constraints, which follow the station's links in its block of rows. The
    defects' ``w_{k+1} - w_k`` and the links ``w_{k+1}[a] - w_k[b]`` (``links``, pairs of
    variable indices) are the constant part.
    """
    rows, cols = (np.asarray(a) for a in station_sparsity.get_triplet())
    nnz = rows.size
    stations = np.arange(count)
    src = stations[:, None] * nnz + np.arange(nnz)[None, :]
    rate, constraint = rows < ns, rows > ns
    entries = [
        (
            (defect[:, None] * per + rows[rate]),
            (stations[:, None] * nv + cols[rate]),
            src[:, rate],
            -0.5 * h,
        )
        for defect in (stations, (stations - 1) % count)
    ]
    nl = len(links)
    entries.append(
        (
            (stations[:, None] * per + rows[constraint] - 1 + nl),
            (stations[:, None] * nv + cols[constraint]),
            src[:, constraint],
            1.0,
        )
    )
    states = np.arange(ns)
    link_rows = stations[:, None] * per + ns + np.arange(nl)
    to = np.array([a for a, _ in links], dtype=int)
    source = np.array([b for _, b in links], dtype=int)
    constant = (
        np.concatenate([stations[:, None] * per + states] * 2 + [link_rows] * 2, axis=None),
        np.concatenate(
            [
                stations[:, None] * nv + states,
                (stations + 1)[:, None] % count * nv + states,
                (stations + 1)[:, None] % count * nv + to,
                stations[:, None] * nv + source,
            ],
            axis=None,
        ),
        np.concatenate(
            [-np.ones((count, ns)), np.ones((count, ns))]
            + [np.ones((count, nl)), -np.ones((count, nl))],
            axis=None,
        ),
    )
    return _assemble(entries, constant, nnz * count, per * count, nv * count)


def _casadi_matrix(matrix) -> Any:
    """A scipy sparse matrix as a CasADi DM with the same sparsity."""
    csc = sparse.csc_matrix(matrix)
    csc.sum_duplicates()
    csc.sort_indices()
    sp = ca.Sparsity(csc.shape[0], csc.shape[1], csc.indptr.tolist(), csc.indices.tolist())
    return ca.DM(sp, csc.data.tolist())


def _assemble(entries, constant, sources, nrow, ncol):
    """Constant matrices that build a sparse matrix's nonzeros from mapped station blocks.

    ``entries`` is a list of ``(rows, cols, source, factor)``: nonzero ``source[t]`` of the
    stacked station blocks, times ``factor``, goes to ``(rows[t], cols[t])``; ``constant`` is
    ``(rows, cols, values)`` of a constant part. Duplicates add up. Returns ``(summation,
    offset, sparsity)`` with nonzeros ``summation @ blocks + offset`` in CasADi's
    column-major order.
    """
    rows = np.concatenate([np.ravel(r) for r, _, _, _ in entries] + [np.ravel(constant[0])])
    cols = np.concatenate([np.ravel(c) for _, c, _, _ in entries] + [np.ravel(constant[1])])
    keys = cols.astype(np.int64) * nrow + rows.astype(np.int64)
    unique, where = np.unique(keys, return_inverse=True)
    sparsity = ca.Sparsity.triplet(nrow, ncol, (unique % nrow).tolist(), (unique // nrow).tolist())
    n_var = sum(np.size(s) for _, _, s, _ in entries)
    src = np.concatenate([np.ravel(s) for _, _, s, _ in entries])
    factor = np.concatenate([np.full(np.size(s), f, dtype=float) for _, _, s, f in entries])
    summation = sparse.coo_matrix((factor, (where[:n_var], src)), shape=(unique.size, sources))
    offset = np.zeros(unique.size)
    np.add.at(offset, where[n_var:], np.ravel(constant[2]).astype(float))
    return _casadi_matrix(summation), ca.DM(offset), sparsity


class _Monitor(ca.Callback):
    """IPOPT iteration callback: history, best feasible iterate, progress, interruption."""

    def __init__(self, problem, progress):
        ca.Callback.__init__(self)
        self.problem, self.progress = problem, progress
        self.nx, self.ng = problem.x0.size, problem.lbg.size
        self.iteration = -1
        self.history: list[float] = []
        self.best, self.best_time, self.best_iteration = None, np.inf, -1
        self.last = None
        self.interrupted = False
        self.construct("mintime_monitor", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.nx, "g": self.ng}  # the multipliers are not needed
        return ca.Sparsity.dense(size[name]) if name in size else ca.Sparsity(0, 0)

    def eval(self, arg):
        try:
            stop = self._step(arg)
        except KeyboardInterrupt:
            stop = 1
        if stop or interrupt.requested():  # a stop request: IPOPT ends at this iterate
            self.interrupted = True
            return [1]
        return [0]

    def _step(self, arg):
        self.iteration += 1
        names = ca.nlpsol_out()
        w = ca.DM(arg[names.index("x")])  # kept as DM: converting every iterate costs
        p = self.problem
        violation = float(p.violation_fn(arg[names.index("g")]))
        lap_time = float(p.lap_time_fn(w))
        self.history.append(lap_time)
        self.last = w
        if violation <= FEASIBILITY_TOL and lap_time < self.best_time:
            self.best, self.best_time, self.best_iteration = w, lap_time, self.iteration
        if self.progress is not None:
            self.progress(
                {
                    "iteration": self.iteration,
                    "lap_time": lap_time,
                    "infeasibility": violation,
                    "message": f"IPOPT iteration {self.iteration}",
                }
            )
        return 0

"""Drive a regime-switching ``System`` with SUNDIALS IDA (scikit-sundae): "how to integrate".

The driver knows modes only as opaque values that the system hands it: it integrates one mode
until a root of that mode's events, a stop time (kinks of the loading programs) or the end,
asks the system for the next mode and a consistent state, and restarts. A new ``IDA`` instance
is built per segment (scikit-sundae keeps event bookkeeping on the events function, so reusing
an instance across segments can stop at stale roots).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from sksundae.ida import IDA

from .errors import OutOfDomain, SolverError

__all__ = ["RawSolution", "integrate", "JACOBIANS"]

#: Jacobians the driver can give IDA (see ``integrate``)
JACOBIANS = ("analytic", "dq", "ida")


@dataclass
class RawSolution:
    t: list = field(default_factory=list)
    y: list = field(default_factory=list)
    yp: list = field(default_factory=list)
    modes: list = field(default_factory=list)
    events: list = field(default_factory=list)
    steps: int = 0
    nfev: int = 0
    njev: int = 0
    segments: int = 0
    wall_time: float = 0.0
    complete: bool = True

    def add(self, t, y, yp, mode):
        self.t.append(float(t))
        self.y.append(np.array(y, dtype=float))
        self.yp.append(np.array(yp, dtype=float))
        self.modes.append(mode)


def _state_dict(system, t, y):
    d = {nm: float(y[i]) for nm, i in system.idx.items()}
    d["t"] = float(t)
    return d


def segment_setup(system, rtol, atol, stops, t0, t_end):
    """(absolute tolerances, segment ends): atol is dimensionless (times the system's natural
    scale of each unknown, default 0.1 rtol) or an SI array; the segments end at the stops
    inside (t0, t_end) and at t_end. Shared by the IDA and the ODE drivers."""
    if atol is None:
        atol = 0.1 * rtol
    atol_vec = np.asarray(atol, dtype=float) if np.ndim(atol) else float(atol) * system.scales
    bounds = sorted({float(s) for s in stops if t0 < s < t_end} | {float(t_end)})
    return atol_vec, bounds


def integrate(system, y0, mode, t0: float, t_end: float, *, t_eval=None, stops=(), rtol=1e-6,
              atol=None, max_step=0.0, max_events=10000, linsolver="dense",
              jacobian="analytic", max_steps=200_000) -> RawSolution:
    """Integrate ``system`` from (t0, y0) in ``mode`` to ``t_end``.

    Output rows keep IDA's differential unknowns and put the algebraic ones back on the mode's
    constraints (``system.consistent``): interpolated rows (``t_eval``, root times) would
    otherwise carry the interpolant's small violation of f = 0, G1 = 0 and the stress balance.

    ``atol`` is dimensionless (multiplied by the system's natural scale of each unknown) or an
    array in SI. ``t_eval``: output times (else every internal step and every event).
    ``jacobian``: "analytic" (``vep_ode.jacobian.analytic_jacobian``, exact), "dq" (the
    system's domain-safe difference quotient, ``System.dq_jacobian``) or "ida" (IDA's internal
    difference quotient, which can step out of the residual's domain near the origin of the
    yield locus; kept for comparison).
    ``max_steps``: budget of internal steps for the whole run; a run that exhausts it (a step
    size collapsed to round-off) stops with a ``SolverError`` instead of running forever.
    Raises ``SolverError`` (with the partial solution attached) when IDA fails.
    """
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps={max_steps!r} is out of range: admissible integers >= 1")
    if jacobian not in JACOBIANS:
        raise ValueError(f"jacobian={jacobian!r} is not one of {JACOBIANS}")
    wall0 = time.perf_counter()
    atol_vec, bounds = segment_setup(system, rtol, atol, stops, t0, t_end)
    sol = RawSolution()
    t = float(t0)
    y, yp = system.consistent(mode, t, y0)
    t_out = None if t_eval is None else np.asarray(t_eval, dtype=float)
    k_out = 0
    if t_out is None:
        sol.add(t, y, yp, mode)
    else:
        while k_out < len(t_out) and t_out[k_out] <= t:
            sol.add(t_out[k_out], y, yp, mode)
            k_out += 1
    n_events_here = 0
    last_event_t = None
    while t < t_end:
        t_stop = next(b for b in bounds if b > t)
        res = system.residual(mode)
        evfn, specs = system.events_function(mode)
        atol_seg = atol_vec.copy()
        for i in system.error_exempt(mode):
            atol_seg[i] = 1e6 * system.scales[i]
        opts = dict(rtol=rtol, atol=atol_seg, algebraic_idx=system.algebraic_indices(mode) or None,
                    linsolver=linsolver, max_step=max_step, calc_initcond=None,
                    max_num_steps=100000)
        if specs:
            opts.update(eventsfn=evfn, num_events=len(specs))
        jacfn = system.jacobian(mode, jacobian)
        if jacfn is not None:
            opts.update(jacfn=jacfn)
        # No IDA inequality constraint on sqrt(T): scikit-sundae 1.2 allocates the constraint
        # vector without zeroing it (entries not given carry garbage constraints) and accepts no
        # "unconstrained" type; sqrt(T) = 0 is repelling in the model itself (docs/model.md).
        solver = IDA(res, **opts)
        sol.segments += 1
        r0 = solver.init_step(t, y, yp)
        if not r0.success:
            raise SolverError(t, mode.name, _state_dict(system, t, y), r0.status,
                              f"initialisation failed: {r0.message}", partial=sol)
        fired = None
        # In one-step mode tout only sets IDA's first-step estimate (1e-3 of the distance, cut
        # where ||h y'|| is large): on long segments (t_end = 1e5 s) from a state at rest that
        # would be a 100 s first step, so the distance is capped at 10 s
        t_toward = min(t_stop, t + 10.0)
        t_last = t
        while True:
            r = solver.step(t_toward, "onestep", t_stop)
            if r.status < 0:
                sol.nfev += r.nfev
                sol.njev += r.njev
                sol.complete = False
                sol.wall_time = time.perf_counter() - wall0
                # a failure next to a known singularity gets the system's hint; it stays an
                # integrator failure (IDA's status), not an explained stop
                hint = system.explain_failure(r.t, r.y, rtol * np.abs(r.y) + atol_seg)
                msg = r.message if hint is None else f"{r.message} [{hint}]"
                raise SolverError(float(r.t), mode.name, _state_dict(system, r.t, r.y), r.status,
                                  msg, partial=sol)
            sol.steps += 1
            tn = float(r.t)
            if sol.steps >= max_steps and tn < t_stop and r.status != 2:
                sol.nfev += r.nfev
                sol.njev += r.njev
                sol.complete = False
                sol.wall_time = time.perf_counter() - wall0
                h = tn - t_last
                raise SolverError(tn, mode.name, _state_dict(system, tn, r.y), "step budget",
                                  f"max_steps={max_steps} internal steps used up before "
                                  f"t_end={t_end:g} s (last step {h:.3g} s): the step size "
                                  "collapsed or the run needs a larger budget", partial=sol)
            if t_out is not None:
                while k_out < len(t_out) and t_out[k_out] <= tn:
                    tk = t_out[k_out]
                    rk = r if tk == tn else solver.step(float(tk), "normal", None)
                    sol.add(tk, *system.restore(mode, tk, rk.y, rk.yp), mode)
                    k_out += 1
            if r.status == 2:
                info = r.i_events[-1]
                fired = [specs[i].name for i in range(len(specs)) if info[i] != 0]
                if t_out is None:
                    sol.add(tn, *system.restore(mode, tn, r.y, r.yp), mode)
                break
            if t_out is None:
                sol.add(tn, *system.restore(mode, tn, r.y, r.yp), mode)
            if r.status == 1 or tn >= t_stop:
                break
            t_last = tn
        sol.nfev += r.nfev
        sol.njev += r.njev
        t, y, yp_hint = tn, np.array(r.y), np.array(r.yp)
        if fired is not None:
            cause = fired[0]
            try:
                new = system.transition(mode, cause, t, y)
            except OutOfDomain as exc:
                sol.complete = False
                sol.wall_time = time.perf_counter() - wall0
                raise SolverError(t, mode.name, _state_dict(system, t, y), "out of domain",
                                  str(exc), partial=sol) from None
            y_new = system.project(new, t, y)
            y_ev, yp_ev = system.restore(new, t, y_new, yp_hint)
            sol.events.append(dict(t=t, from_mode=mode, to_mode=new, cause=cause,
                                   causes=tuple(fired), y=y_ev, yp=yp_ev))
            if last_event_t is not None and t - last_event_t <= 1e-12 * max(1.0, abs(t)):
                n_events_here += 1
            else:
                n_events_here = 0
            last_event_t = t
            if n_events_here > 20 or len(sol.events) > max_events:
                raise SolverError(t, mode.name, _state_dict(system, t, y), 2,
                                  f"regime chattering: {n_events_here} events at the same time, "
                                  f"last cause {cause!r}", partial=sol)
            mode = new
            y = y_new
        y, yp = system.restore(mode, t, y, yp_hint)
        if fired is not None and t_out is None:
            sol.add(t, y, yp, mode)
    if t_out is not None and k_out < len(t_out):
        # output times at t_end exactly (float round-off)
        while k_out < len(t_out) and t_out[k_out] <= t_end * (1 + 1e-12):
            sol.add(t_out[k_out], y, yp, mode)
            k_out += 1
    sol.wall_time = time.perf_counter() - wall0
    return sol

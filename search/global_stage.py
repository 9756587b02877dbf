"""A global stage before the local polish: CMA-ES (the ``cma`` package) or scipy's differential
evolution over every unknown of a search, inside its bounds.

A local Nelder-Mead from one start stops in the basin it starts in; the rest poses of a two-car
crash have several (lock states, spin directions, a second impact or none). The global stage
samples the whole box first, so the polish starts in the best basin it found. Both optimisers
work on the unit cube (each unknown scaled by its bounds) and are seeded: the same inputs give
the same answer.
"""

from __future__ import annotations

import numpy as np

GLOBAL_METHODS = ("cma", "de")
SIGMA0 = 0.3
"""CMA-ES's initial step, as a share of each unknown's range: wide enough to leave the start's basin."""


def unit_box(problem):
    """The bounds as arrays ``(lo, span)``."""
    lo = np.array([b[0] for b in problem.bounds], float)
    hi = np.array([b[1] for b in problem.bounds], float)
    return lo, hi - lo


def global_search(problem, x0: np.ndarray, budget: int, method: str = "cma", seed: int = 1, tick=None,
                  pool=None, score=None, found=None, patience: int | None = None):
    """The best point the global optimiser finds in ``budget`` simulations, started around
    ``x0``; returns ``(x, Fit)``. Each generation is scored at once: in this process through
    ``problem.fit``, or with ``pool`` (a ``map(fn, items)``, e.g. the Dask engine's) on its
    workers; either way the problem keeps the best point any stage evaluated, and the answer is
    the same. ``score`` (``Fit -> float``, default its objective) is what the optimiser
    minimises, e.g. the marks alone (:func:`search.marks_first.marks_score`). With ``found``
    (``Fit -> bool``) and ``patience``, the stage gives up after ``patience`` simulations of
    which none was ``found`` (e.g. none struck the marks)."""
    if method not in GLOBAL_METHODS:
        raise ValueError(f"global method {method!r}: use one of {', '.join(GLOBAL_METHODS)}")
    lo, span = unit_box(problem)
    n = len(lo)
    best = [np.inf, None, None]
    used = [0]
    seen = [found is None]  # whether a point ``found`` was seen

    def gave_up() -> bool:
        return patience is not None and used[0] >= patience and not seen[0]

    def scored(xs: list[np.ndarray]) -> list:
        if pool is None:
            return [problem.fit(x)[0] for x in xs]
        fits = pool.map(problem.remote(), xs)
        for x, fit in zip(xs, fits):
            problem.record(x, fit)
        return fits

    def generation(us) -> list[float]:
        """Objectives of a generation (points past the budget score infinity, unsimulated)."""
        take = 0 if gave_up() else max(0, min(len(us), budget - used[0]))
        xs = [lo + np.clip(np.asarray(u, float), 0.0, 1.0) * span for u in us[:take]]
        fits = scored(xs)
        used[0] += take
        if tick:
            for _ in xs:
                tick()
        objs = [float(fit.objective if score is None else score(fit)) for fit in fits]
        for x, fit, obj in zip(xs, fits, objs):
            if obj < best[0]:
                best[:] = [obj, x, fit]
            seen[0] = seen[0] or bool(found(fit))
        return objs + [float("inf")] * (len(us) - take)

    u0 = np.clip((np.asarray(x0, float) - lo) / span, 0.0, 1.0)
    if method == "cma":
        import cma  # noqa: PLC0415 - only this stage needs it

        # IPOP restarts: when a run converges (to 0.1 % of the box; the local polish does the rest)
        # with budget left, start again from a random point of the box with twice the population,
        # so that the stage does not end in the start's basin
        rng = np.random.default_rng(seed)
        start, popsize, run = u0, 4 + int(3 * np.log(n)), 0
        while used[0] < budget - popsize and not gave_up():
            es = cma.CMAEvolutionStrategy(start, SIGMA0, {"bounds": [0.0, 1.0], "seed": seed + run, "verbose": -9,
                                                          "popsize": popsize, "tolfun": 1e-4, "tolx": 1e-3})
            while not es.stop() and used[0] < budget and not gave_up():
                pop = es.ask()
                es.tell(pop, generation(pop))
            start, popsize, run = rng.uniform(0.0, 1.0, n), 2 * popsize, run + 1
    else:
        from scipy.optimize import differential_evolution  # noqa: PLC0415

        popsize = max(2, min(15, budget // (8 * n)))
        maxiter = max(1, budget // (popsize * n) - 1)
        # vectorized: scipy hands over a whole generation, as columns
        def columns(us) -> np.ndarray:
            us = np.asarray(us, float)
            return np.array(generation(list((us[:, None] if us.ndim == 1 else us).T)))

        differential_evolution(columns, [(0.0, 1.0)] * n, x0=u0,
                               popsize=popsize, maxiter=maxiter, seed=seed, polish=False, tol=0.0, init="sobol",
                               updating="deferred", vectorized=True)
    return best[1], best[2]

"""The marks lead the search (``SearchOptions(marks_first=True)``, ``--marks-first``).

The forward objective adds a mark's squared error (in units of the mark tolerance) to the rest
poses' squared errors. A strike half a metre off its mark (0.3 m tolerance) then costs about
2.8, no more than one rest coordinate 1.7 tolerances off, so the search settles where a corner glances off a side
near the mark and the rest poses come out a little better: on the JARI tests every answer did,
and none struck both marks. A motion whose second impact strikes other body points is no
reconstruction however well it stops, so with this option:

- **a start that strikes the marks**: before each full search, CMA-ES minimises the marks'
  errors plus the priors' penalty alone (:func:`marks_score`, the rest poses ignored) from the
  search's start; the global stage then starts from the best such motion, on the full
  objective, and the local polish runs both from its best and from the plain start (the
  better wins: a basin that strikes the marks is not always the one the rest poses are in);
- **misses are enforced**: an error beyond the mark tolerance costs :data:`MISS_WEIGHT` times
  its square on top of the objective (:func:`miss_penalty`), so a motion that strikes the marks
  and stops a few tolerances off outranks one that glances and stops closer.

Neither changes what a fit is (rest poses inside, marks struck) nor the posterior's likelihood.
"""

from __future__ import annotations

MISS_WEIGHT = 100.0
"""Cost of a mark error beyond the tolerance, per squared tolerance unit, on top of its square."""


def miss_penalty(fit) -> float:
    """What the misses beyond the mark tolerance add to the objective (0 within it)."""
    return MISS_WEIGHT * sum(max(0.0, r - 1.0) ** 2 for r in fit.mark_residuals)


def marks_score(fit) -> float:
    """The marks-first start's score: the marks' squared errors (tolerance units) plus the
    priors' penalty; the objective itself for a motion in which the cars do not collide."""
    if not fit.collision:
        return fit.objective
    return float(sum(r * r for r in fit.mark_residuals)) + fit.prior_penalty


def struck_every_mark(fit) -> bool:
    """Whether a motion in which the cars collide strikes every mark within its tolerance."""
    return bool(fit.collision and fit.marks_matched)


def has_marks(scenario) -> bool:
    """Whether any car in ``scenario`` carries a second-impact mark."""
    return any(v.second_impact_mark is not None for v in scenario.vehicles)

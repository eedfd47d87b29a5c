"""What :func:`polytope_planner.path.plan.plan_path` tried, as data, and its words for it.

:class:`FallbackRecord` holds the attempts in order (:class:`Attempt`: method, headings,
outcome), what became of each requested heading (:class:`HeadingOutcome`) and, with a
curvature bound, the attempts made for it after the first certified path. The text fields of
:class:`~polytope_planner.path.plan.BSplinePath` (``fallback_reason``, ``heading_reason``,
``curvature_reason``, ``solver_status``) are derived from it here and nowhere else.
"""

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

from .certificate import CURVATURE_TOL
from .headings import HeadingLeg

__all__ = [
    "GRADED",
    "CERTIFICATE_FAILED",
    "CURVATURE_ROWS",
    "CERTIFIED",
    "INFEASIBLE",
    "LEGS_LOST",
    "NO_TIME",
    "OUTCOMES",
    "SOLVER_FAILED",
    "Attempt",
    "FallbackRecord",
    "HeadingOutcome",
]

#: the solution passed the certificate: it is the path
CERTIFIED = "certified"
#: an imposed heading leg found no free control point (``bezier_min`` may have too few)
LEGS_LOST = "legs_lost"
#: the time limit was reached before the solve
NO_TIME = "no_time"
#: the solver proved the problem infeasible
INFEASIBLE = "infeasible"
#: the solver stopped without a solution (time limit, iteration limit, numerical trouble)
SOLVER_FAILED = "solver_failed"
#: the solution failed the certificate
CERTIFICATE_FAILED = "certificate_failed"
#: how an :class:`Attempt` can end
OUTCOMES = (CERTIFIED, LEGS_LOST, NO_TIME, INFEASIBLE, SOLVER_FAILED, CERTIFICATE_FAILED)

#: :attr:`FallbackRecord.method` when no attempt was certified: a feasible point of the
#: guarantee problem, along the corridor's shortest polyline or the algebraic point (25)
ALGEBRAIC = "algebraic"

#: :attr:`Attempt.curvature` of an attempt for a curvature bound: intervals graded by length
#: (:func:`~polytope_planner.path.layout.extra_points_graded`), no rows ...
GRADED = "graded"
#: ... or with the curvature rows of :mod:`polytope_planner.path.curvature`
CURVATURE_ROWS = "rows"


@dataclass(frozen=True)
class Attempt:
    """One problem built (and solved, unless its outcome says otherwise) by ``plan_path``.

    Attributes
    ----------
    method : the problem's method.
    headings : heading rows were imposed.
    outcome : one of :data:`OUTCOMES`.
    solver, status : the back-end that ran and its words (None when nothing was solved).
    error : the certificate's message (``CERTIFICATE_FAILED``).
    lost : the legs dropped for lack of control points (``LEGS_LOST``).
    moved : fraction of the way the solution was moved toward the known feasible point to
        satisfy every row before the certificate (0: not moved).
    curvature : ``""`` for the attempts of the method / heading fall-backs, else an attempt
        for the curvature bound: :data:`GRADED` or :data:`CURVATURE_ROWS`.
    max_curvature : (1/m) the certified path's maximum curvature (nan when not certified).
    """

    method: str
    headings: bool
    outcome: str
    solver: Optional[str] = None
    status: Optional[str] = None
    error: Optional[str] = None
    lost: Tuple[HeadingLeg, ...] = ()
    moved: float = 0.0
    curvature: str = ""
    max_curvature: float = math.nan

    @property
    def label(self) -> str:
        text = self.method + (" with headings" if self.headings else "")
        if self.curvature == GRADED:
            text += ", intervals graded by length"
        elif self.curvature == CURVATURE_ROWS:
            text += ", curvature rows"
        return text

    def text(self) -> str:
        """Why this attempt did not give the path (not for ``CERTIFIED``)."""
        if self.outcome == LEGS_LOST:
            return "%s: %s" % (self.method, "; ".join(leg.reason for leg in self.lost))
        if self.outcome == NO_TIME:
            return "%s: time limit reached before solving" % self.label
        if self.outcome in (INFEASIBLE, SOLVER_FAILED):
            what = "infeasible" if self.outcome == INFEASIBLE else "solver failed"
            return "%s: %s (%s)" % (self.label, what, self.status)
        if self.outcome == CERTIFICATE_FAILED:
            return "%s: certificate failed (%s)" % (self.label, self.error)
        if self.curvature:
            return "%s: certified, curvature up to %.3g 1/m" % (self.label, self.max_curvature)
        return "%s: certified" % self.label


@dataclass(frozen=True)
class HeadingOutcome:
    """What became of one requested heading.

    Attributes
    ----------
    end : ``"start"`` or ``"goal"``.
    requested : the requested yaw (rad).
    honoured : the path leaves / arrives along it.
    leg : the leg of the last attempt with headings: the honoured leg, or the dropped one
        (its ``reason`` says why it was shortened or dropped).
    """

    end: str
    requested: float
    honoured: bool
    leg: Optional[HeadingLeg]

    def text(self) -> Optional[str]:
        """None when honoured with the requested leg, else why not."""
        if self.honoured or (self.leg is not None and not self.leg.kept):
            return self.leg.reason
        return "%s heading %.4g rad dropped: the problem with it was not solved" % (
            self.end,
            self.requested,
        )


@dataclass(frozen=True)
class FallbackRecord:
    """The attempts of ``plan_path`` in order and the fate of each requested heading.

    ``method`` is the method of the certified attempt, or :data:`ALGEBRAIC` when none was
    certified and the path is a feasible point of the guarantee problem (along the corridor's
    shortest polyline, else the algebraic point (25)). With a curvature bound
    (``curvature_limit``, 1/m, finite) that the first certified path does not meet,
    ``curvature_attempts`` are the attempts for it (:attr:`Attempt.curvature`) and
    ``curvature_used`` the index of the one that gave the path (None: an attempt of
    ``attempts``), ``curvature_notes`` why none was made; ``curvature`` is the path's
    certified maximum curvature (1/m).
    """

    requested_method: str
    method: str
    attempts: Tuple[Attempt, ...]
    headings: Tuple[HeadingOutcome, ...] = ()
    curvature_limit: float = math.inf
    curvature: float = math.nan
    curvature_attempts: Tuple[Attempt, ...] = ()
    curvature_used: Optional[int] = None
    curvature_notes: Tuple[str, ...] = ()

    @property
    def failures(self) -> Tuple[Attempt, ...]:
        return tuple(a for a in self.attempts if a.outcome != CERTIFIED)

    @property
    def certified(self) -> Optional[Attempt]:
        """The certified attempt of the method / heading fall-backs (None for the algebraic
        point)."""
        last = self.attempts[-1] if self.attempts else None
        return last if last is not None and last.outcome == CERTIFIED else None

    @property
    def used(self) -> Optional[Attempt]:
        """The attempt that gave the path (None for the algebraic point)."""
        if self.curvature_used is not None:
            return self.curvature_attempts[self.curvature_used]
        return self.certified

    @property
    def curvature_ok(self) -> bool:
        """The path meets the curvature bound (certified); True without a bound."""
        return not math.isfinite(self.curvature_limit) or (
            self.curvature <= self.curvature_limit * (1.0 + CURVATURE_TOL)
        )

    @property
    def curvature_reason(self) -> Optional[str]:
        """None when :attr:`curvature_ok`, else the bound, the path's curvature and what was
        tried for the bound."""
        if self.curvature_ok:
            return None
        k = self.curvature_limit
        text = "max curvature %.4g 1/m (turning radius %.4g m) not met: the path's is %s" % (
            k,
            1.0 / k,
            "unbounded (it stops, reverses or has corners)"
            if not math.isfinite(self.curvature)
            else "%.4g 1/m" % self.curvature,
        )
        notes = list(self.curvature_notes) + [a.text() for a in self.curvature_attempts]
        if not notes and self.method == ALGEBRAIC:
            notes.append("no optimised path to bound")
        return text + ("; " + "; ".join(notes) if notes else "")

    @property
    def fallback_reason(self) -> Optional[str]:
        """Each failed attempt, then each dropped heading, ``"; "``-joined; None if none."""
        reasons: List[str] = [a.text() for a in self.failures]
        for h in self.headings:
            if not h.honoured and h.text() not in reasons:
                reasons.append(h.text())
        return "; ".join(reasons) if reasons else None

    @property
    def heading_reason(self) -> Optional[str]:
        """Each shortened or dropped heading, ``"; "``-joined; None if every requested
        heading was honoured with the requested length."""
        notes = [h.text() for h in self.headings if h.text()]
        return "; ".join(notes) if notes else None

    @property
    def solver(self) -> str:
        """The back-end of the attempt that gave the path, ``"none"`` for the algebraic
        point."""
        won = self.used
        return won.solver if won is not None else "none"

    @property
    def solver_status(self) -> str:
        """The words of the solver run that gave the path, else of the last one (or of the
        time limit that prevented it)."""
        if self.curvature_used is not None:
            a = self.used
            moved = "; moved %.2g toward the feasible point" % a.moved if a.moved else ""
            return a.status + moved
        for a in reversed(self.attempts):
            if a.outcome == NO_TIME:
                return "not run (time limit)"
            if a.status is not None:
                moved = a.outcome == CERTIFIED and a.moved > 0
                return a.status + (
                    "; moved %.2g toward the feasible point" % a.moved if moved else ""
                )
        return ""

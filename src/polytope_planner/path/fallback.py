"""What :func:`polytope_planner.path.plan.plan_path` tried, as data, and its words for it.

:class:`FallbackRecord` holds the attempts in order (:class:`Attempt`: method, headings,
outcome) and what became of each requested heading (:class:`HeadingOutcome`). The text
fields of :class:`~polytope_planner.path.plan.BSplinePath` (``fallback_reason``,
``heading_reason``, ``solver_status``) are derived from it here and nowhere else.
"""

from dataclasses import dataclass
from typing import List, Optional, Tuple

from .headings import HeadingLeg

__all__ = [
    "CERTIFICATE_FAILED",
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

#: :attr:`FallbackRecord.method` when no attempt was certified: the algebraic point (25)
ALGEBRAIC = "algebraic"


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
    """

    method: str
    headings: bool
    outcome: str
    solver: Optional[str] = None
    status: Optional[str] = None
    error: Optional[str] = None
    lost: Tuple[HeadingLeg, ...] = ()
    moved: float = 0.0

    @property
    def label(self) -> str:
        return self.method + (" with headings" if self.headings else "")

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
    certified and the path is the algebraic feasible point (25).
    """

    requested_method: str
    method: str
    attempts: Tuple[Attempt, ...]
    headings: Tuple[HeadingOutcome, ...] = ()

    @property
    def failures(self) -> Tuple[Attempt, ...]:
        return tuple(a for a in self.attempts if a.outcome != CERTIFIED)

    @property
    def certified(self) -> Optional[Attempt]:
        """The attempt that gave the path (None for the algebraic point)."""
        last = self.attempts[-1] if self.attempts else None
        return last if last is not None and last.outcome == CERTIFIED else None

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
        """The back-end of the certified attempt, ``"none"`` for the algebraic point."""
        won = self.certified
        return won.solver if won is not None else "none"

    @property
    def solver_status(self) -> str:
        """The words of the last solver run (or of the time limit that prevented it)."""
        for a in reversed(self.attempts):
            if a.outcome == NO_TIME:
                return "not run (time limit)"
            if a.status is not None:
                moved = a.outcome == CERTIFIED and a.moved > 0
                return a.status + (
                    "; moved %.2g toward the feasible point" % a.moved if moved else ""
                )
        return ""

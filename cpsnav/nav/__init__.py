"""Goal-directed navigation of the robust mode: a rolling local map (:mod:`cpsnav.nav.grid`),
a cost-to-go planner (:mod:`cpsnav.nav.planner`) and the heading, stop and escape policy
(:mod:`cpsnav.nav.navigator`). Part of the cpsnav core: no hil imports; the goal comes from
the caller (:meth:`cpsnav.loop.Loop.set_goal`)."""

from cpsnav.nav.grid import LocalMap
from cpsnav.nav.navigator import NAV_STATES, NavCommand, Navigator
from cpsnav.nav.planner import cost_to_go

__all__ = ["LocalMap", "Navigator", "NavCommand", "NAV_STATES", "cost_to_go"]

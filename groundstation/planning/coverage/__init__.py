"""UAV spray coverage of a slick (pure): the thesis' layers and an exact boustrophedon.

All geometry is in local ENU metres. The swath is ``L = sqrt(2) H tan(theta)``
(eq. 4.1-4.2, :attr:`groundstation.model.CoverageParams.swath_m`).

``layers``
    The thesis' method (section 4.2): the contour points are split into layers of
    width L along Y; each layer is flown from the minimum to the maximum X of the
    contour points inside it, alternating direction. The baseline.

``boustrophedon``
    Sweep lines L apart at the direction that minimises mission time. Each swath
    is the band of width L around its sweep line; the polygon's extent inside the
    band (exact scanline intersection of every boundary edge, not only the centre
    line) gives the spray legs, so tips between sweep lines are sprayed, concave
    gaps and holes split a band into separate legs with the sprayer OFF between
    them, and the swaths are centred on the slick's extent. Each leg gets a
    lead-in/lead-out. The legs are then ordered - a band snake, or the
    boustrophedon cells (split/merge of the slick across bands) each snaked and
    ordered greedily then by 2-opt, whichever the objective prefers - starting at
    the end nearest the launch point. The objective (default mission time) is
    passed in, as in Fields2Cover.

Coverage target (``CoverageParams.coverage_target`` < 1, default 1): the legs may stop
short of the extent, the route-optimal trims (exact areas, dynamic programme over the
flight order) down to that covered fraction of the oil, on band grids shifted and thinned
by one band (:func:`~.trim.trim_legs`, :func:`~.target.target_candidates`).

The stages, one module each (the arrows point one way: each imports only those above it):

* :mod:`.legs` the :class:`SprayLegs` value type, :mod:`.inputs` the slick and swath check;
* :mod:`.swaths` bands and their legs, the sprayed footprint; :mod:`.layers` the thesis' layers;
* :mod:`.cells` the boustrophedon decomposition; :mod:`.objectives` the route costs;
* :mod:`.routing` leg ordering (snake, cells, 2-opt, exact); :mod:`.angle` the sweep-angle search;
* :mod:`.trim` leg-end trimming, :mod:`.turns` leads and sprayed turns, :mod:`.target` the target mode;
* :mod:`.boustrophedon` the composition; :mod:`.sorties` payload and endurance;
  :mod:`.plan` one UAV's :class:`~groundstation.model.CoveragePlan`.

Several UAVs are split in :mod:`groundstation.planning.team`, on top of these stages.
"""

from groundstation.planning.coverage.angle import best_sweep_angle_deg
from groundstation.planning.coverage.boustrophedon import (LEAD_FRACTION, boustrophedon_candidates,
                                                           boustrophedon_coverage, boustrophedon_legs)
from groundstation.planning.coverage.cells import boustrophedon_cells
from groundstation.planning.coverage.inputs import check_coverage_inputs
from groundstation.planning.coverage.layers import layers_coverage
from groundstation.planning.coverage.legs import SprayLegs
from groundstation.planning.coverage.objectives import Objective, mission_time_objective, route_length_objective
from groundstation.planning.coverage.plan import plan_coverage
from groundstation.planning.coverage.routing import order_legs, two_opt
from groundstation.planning.coverage.swaths import band_legs, band_legs_many, swath_union
from groundstation.planning.coverage.trim import trim_legs
from groundstation.planning.coverage.turns import covered_fraction, sprayable_turns, with_turns

__all__ = ["SprayLegs", "Objective", "mission_time_objective", "route_length_objective", "layers_coverage",
           "boustrophedon_coverage", "boustrophedon_legs", "boustrophedon_candidates", "plan_coverage",
           "band_legs", "band_legs_many", "order_legs", "trim_legs", "swath_union", "sprayable_turns", "with_turns",
           "covered_fraction", "boustrophedon_cells", "two_opt", "best_sweep_angle_deg", "check_coverage_inputs",
           "LEAD_FRACTION"]

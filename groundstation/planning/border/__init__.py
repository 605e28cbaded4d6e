"""ASV border following (pure): the exact offset planner and the thesis' methods I, II, III, one module each.

Everything is in local ENU metres. ``plan_border`` is the entry point; it dispatches on
``BorderParams.method``:

* ``"offset"`` (default, the real planner): the exact offset of the slick(s) at the border
  offset kappa (shapely buffer of the union of the slicks' outer rings, so slicks closer
  than 2 kappa merge into one loop and holes are ignored), closed by the ASV's turning
  radius r (``buffer(kappa + r).buffer(-r)``: concave bends get a radius >= r, the loop
  never comes closer than kappa), then walked into waypoints at least ``spacing_m`` apart
  whose every leg keeps >= 0.5 kappa from the oil (:func:`place_loop_waypoints`).
* ``"I"``, ``"II"``, ``"III"``: the thesis' artificial-potential-field control laws run
  through :func:`groundstation.planning.fields.integrate` (see that module for the gains),
  their trajectory then reduced to waypoints >= ``spacing_m`` apart.

Loops run clockwise by default and start at the waypoint nearest the ASV. Each waypoint
carries ``aim_deg``: the bearing to the nearest oil relative to the heading of the leg that
starts there (degrees clockwise, in (-180, 180]); a clockwise loop aims about +90 (starboard).

The modules, each importing only those above it:

* :mod:`.oil` the oil outline, its offset rings, the clearance index;
* :mod:`.walk` the placement problem on one ring and its leg rules; :mod:`.placement` the chord walk;
* :mod:`.aim` the sprayer's aim per waypoint;
* :mod:`.offset` the exact offset planner (and the transits between loops); :mod:`.potential_fields` the
  thesis' methods I, II, III;
* :mod:`.plan` one ASV's plan (:func:`plan_border`); :mod:`.asv_team` several ASVs sharing the border.

``groundstation.planning.contour`` re-exports these names for older imports.
"""

from groundstation.planning.border.aim import aim_angles_deg, bearing_deg, wrap_deg
from groundstation.planning.border.asv_team import plan_asv_team, split_arcs
from groundstation.planning.border.offset import flight_sequence, offset_waypoints
from groundstation.planning.border.oil import OilIndex, offset_loops, offset_region, oil_outline
from groundstation.planning.border.placement import place_loop_waypoints
from groundstation.planning.border.plan import plan_border
from groundstation.planning.border.potential_fields import (contour_points, extreme_goals, field_schedule,
                                                            normal_offset_points, rings_of, run_field_method,
                                                            thin_path)

__all__ = ["OilIndex", "aim_angles_deg", "bearing_deg", "contour_points", "extreme_goals", "field_schedule",
           "flight_sequence", "normal_offset_points", "offset_loops", "offset_region", "offset_waypoints",
           "oil_outline", "place_loop_waypoints", "plan_asv_team", "plan_border", "rings_of", "run_field_method",
           "split_arcs", "thin_path", "wrap_deg"]

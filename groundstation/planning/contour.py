"""The ASV border planner's former address: a re-export of :mod:`groundstation.planning.border` (nothing else)."""

from groundstation.planning.border import (OilIndex, aim_angles_deg, bearing_deg, contour_points, extreme_goals,
                                           field_schedule, flight_sequence, normal_offset_points, offset_loops,
                                           offset_region, offset_waypoints, oil_outline, place_loop_waypoints,
                                           plan_asv_team, plan_border, rings_of, run_field_method, split_arcs,
                                           thin_path, wrap_deg)

__all__ = ["OilIndex", "aim_angles_deg", "bearing_deg", "contour_points", "extreme_goals", "field_schedule",
           "flight_sequence", "normal_offset_points", "offset_loops", "offset_region", "offset_waypoints",
           "oil_outline", "place_loop_waypoints", "plan_asv_team", "plan_border", "rings_of", "run_field_method",
           "split_arcs", "thin_path", "wrap_deg"]

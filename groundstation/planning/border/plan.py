"""One ASV's border plan (pure): the method of ``BorderParams`` picked, offset or potential field."""

from __future__ import annotations

import shapely

from groundstation.errors import InputError
from groundstation.model import BorderParams, BorderPlan, Spill, VehicleProfile
from groundstation.planning.border.offset import check_border_params, plan_offset
from groundstation.planning.border.potential_fields import plan_field


def plan_border(spill: Spill, asv: VehicleProfile, params: BorderParams,
                start_enu: tuple[float, float]) -> BorderPlan:
    """One ASV's loop around the spill with ``params.method`` (I, II, III or offset)."""
    check_border_params(params)
    if params.method == "offset":
        return plan_offset(spill, asv, params, start_enu)
    if params.method in ("I", "II", "III"):
        if shapely.intersects(spill.geometry, shapely.Point(start_enu)):
            raise InputError(f"the ASV start E{start_enu[0]:.0f} N{start_enu[1]:.0f} m is inside the slick; "
                             "give a start position (--asv-start) in clean water")
        return plan_field(spill, asv, params, start_enu)
    raise InputError(f"unknown ASV method {params.method!r}; use I, II, III or offset")

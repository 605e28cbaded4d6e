"""The MAVLink protocols both ends of a link speak, written once.

:mod:`~groundstation.protocol.mission` (the mission protocol: messages, MISSION_ACK results and their
meaning, the sequencing of a transfer, timeouts) and :mod:`~groundstation.protocol.mission_items`
(items on the wire: positions, frames, the item rules) are used by the vehicle links (``links/``) and
by the project's mock vehicles (``sim/``) alike, as pymavlink's ``mavwp`` is. Pure functions and small
value types over pymavlink messages and :mod:`groundstation.model`; no I/O, no asyncio. It imports
nothing from ``links/``, ``sim/``, ``service/`` or ``commands/``.
"""

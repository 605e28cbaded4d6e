"""The demo: the project's mock vehicles wired to the real service from outside.

The service (:mod:`groundstation.service`) knows nothing of the simulator; this package, beside
:mod:`groundstation.sim`, builds a simulated scene (:mod:`~groundstation.demo.scene`), starts the mock
PX4, the mock ASV and the camera stream, configures the service with their UDP ports as an operator
would, plays the operator through the REST API (:mod:`~groundstation.demo.run`) and measures the
result against the simulator's truth (:mod:`~groundstation.demo.report`). ``groundstation demo`` and
``python -m groundstation.demo`` run it; :mod:`~groundstation.demo.options` holds its options.
"""

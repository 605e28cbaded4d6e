"""Ground station for oil-spill response with a heterogeneous team of autonomous vehicles (UAV + ASV)."""

#: The package version (as in pyproject.toml); the service reports it on /api/health and in its OpenAPI.
VERSION = "0.1.0"
__version__ = VERSION

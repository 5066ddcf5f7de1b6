"""lyapgen: symbolic Lyapunov-based controller design and code generation.

The pipeline is one-way::

    plant.yaml --lyapgen.plant--> Plant --lyapgen.design--> Design
               --lyapgen.verify--> proof report
               --lyapgen.codegen--> generated/<name>.py, <name>.c, <name>.h
               --lyapgen.sim--> closed-loop checks against the true plant
"""
__version__ = "0.1.0"

from .errors import ClaimError, DesignError, LyapgenError, PlantError  # noqa: E402,F401

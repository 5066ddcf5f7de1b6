"""Reading plant files: YAML with lines, the safe expression parser, typed design options."""
from .loader import load_plant, plant_from_text  # noqa: F401
from .model import Parameter, Plant, SimulationSpec  # noqa: F401
from .options import DesignOptions  # noqa: F401

__all__ = ["load_plant", "plant_from_text", "DesignOptions", "Parameter", "Plant",
           "SimulationSpec"]

"""Formation Designer's engine: presets, graph analysis, the distributed NMPC-GPNN and metrics."""
from .preset import Preset, PresetError
from .preset_io import parse_preset, read_preset, save_preset
from .scenario import Scenario, load_preset, scenario_from_dict
from .simulate import Result, Simulation, simulate

__all__ = ["Preset", "PresetError", "parse_preset", "read_preset", "save_preset", "Scenario", "load_preset",
           "scenario_from_dict", "Result", "Simulation", "simulate"]

"""Formation Designer's engine: presets, graph analysis, the distributed NMPC-GPNN and metrics."""
from .preset import Preset, PresetError
from .preset_io import parse_preset, read_preset, save_preset
from .scenario import Scenario, load_preset, scenario_from_dict
from .simulate import Result, Simulation, simulate


def sweep(spec, **options):
    """Run a sweep spec -> pandas.DataFrame, one row per run (core.sweeps.sweep; imported when called,
    so that `import core` stays light)."""
    from .sweeps import sweep as run
    return run(spec, **options)


__all__ = ["Preset", "PresetError", "parse_preset", "read_preset", "save_preset", "Scenario", "load_preset",
           "scenario_from_dict", "Result", "Simulation", "simulate", "sweep"]

"""Formation Designer's applications of the engine (core): cli (the command line), gui (the browser designer),
outputs, sweeps, bench, classroom; loose: paths, arg_types, logs."""

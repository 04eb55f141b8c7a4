"""FMI co-simulation (needs the ``fmi`` extra: FMPy, pythonfmu3): controllers given as FMUs
(:mod:`hybridsusp_mj.fmi.controller`) and the rig exported as an FMU
(:mod:`hybridsusp_mj.fmi.export`)."""

"""Making FMUs: the pythonfmu build of the fmu_src/plate3dof_*.py scripts (build), the
modelDescription writers and the deterministic zip (model_description), the native C FMUs'
registry and build (native), their generated config.h (native_config) and source tables
(native_sources).

Running them (the master, SSP files and runners, FMI statuses) is plate3dof.cosim. Nothing here
imports plate3dof.cosim: making an FMU needs no co-simulation.
"""

"""Making FMUs: the pythonfmu build of the fmu_src/plate3dof_*.py scripts and of the track
source scripts it generates (build), the modelDescription writers and the deterministic zip
(model_description), the native C FMUs' registry and build (native), their generated config.h
(native_config) and source tables (native_sources), and the compiler toolchain (toolchain).

Running them (the master, SSP files and runners, FMI statuses) is plate3dof.cosim. No module
here imports plate3dof.cosim; the FMU scripts built here do (plate3dof.cosim.affine and
.source_slave, the Python FMUs' own code, which runs inside them).
"""

# Hydrodynamics from the measured surface: nonlinear surface velocities (WHVS-Net Eqs. 1-3)
# and the subsurface potential fit (Eqs. 4-5). Depends on core and waves only.
whvs_library(hydro
  SOURCES derivatives.cc surface_velocity.cc direct_solver.cc
  DEPS whvs_waves whvs_core PkgConfig::FFTW3 OpenMP::OpenMP_CXX)

whvs_test(hydro_test hydro_test.cc whvs_hydro whvs_core)
whvs_test(hydro_synth_sea_test hydro_synth_sea_test.cc whvs_hydro whvs_synth)

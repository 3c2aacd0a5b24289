# Hydrodynamics from the measured surface: nonlinear surface velocities (WHVS-Net Eqs. 1-3)
# and the subsurface potential fit (Eqs. 4-5). Depends on core and waves only; with libtorch
# (WHVS_BUILD_MODEL) also the network solver, in its own library whvs_hydro_net.
whvs_library(hydro
  SOURCES derivatives.cc surface_velocity.cc direct_solver.cc denoise.cc
  DEPS whvs_waves whvs_core PkgConfig::FFTW3 OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)

if(WHVS_BUILD_MODEL)
  # The network solver (hydro/network_solver.h): libtorch, on top of whvs_hydro (FillMissing,
  # the direct solver's GCV). It registers itself with PotentialSolver (one-way: whvs_hydro
  # never names it); the pipeline links it and calls RegisterNetworkPotentialSolver().
  whvs_library(hydro_net SOURCES network_solver.cc DEPS whvs_hydro ${TORCH_LIBRARIES})
  target_compile_definitions(whvs_hydro_net PUBLIC WHVS_HAVE_NETWORK_SOLVER)
  whvs_test(network_solver_test network_solver_test.cc whvs_hydro_net whvs_hydro whvs_core)
endif()

whvs_test(hydro_test hydro_test.cc whvs_hydro whvs_core)
whvs_test(hydro_synth_sea_test hydro_synth_sea_test.cc whvs_hydro whvs_synth)

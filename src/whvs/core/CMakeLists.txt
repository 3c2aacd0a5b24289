whvs_library(core SOURCES logging.cc progress.cc fs.cc interrupt.cc memory.cc parallel.cc fftw_planner.cc cpu_load.cc
  DEPS nlohmann_json::nlohmann_json)
if(WHVS_WITH_MPI)
  target_link_libraries(whvs_core PUBLIC MPI::MPI_CXX)
  target_compile_definitions(whvs_core PRIVATE WHVS_WITH_MPI=1)
endif()
whvs_test(core_test core_test.cc whvs_core)
whvs_test(options_test options_test.cc whvs_core)

find_package(CLI11 CONFIG REQUIRED)
add_executable(whvs main.cc synth_command.cc calib_command.cc reconstruct_command.cc eval_command.cc
  spectrum_command.cc velocity_command.cc)
target_link_libraries(whvs PRIVATE whvs_pipeline whvs_io whvs_camera whvs_core CLI11::CLI11)
target_include_directories(whvs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
install(TARGETS whvs RUNTIME DESTINATION bin)

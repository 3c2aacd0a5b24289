find_package(CLI11 CONFIG REQUIRED)
add_executable(whvs main.cc synth_command.cc calib_command.cc reconstruct_command.cc eval_command.cc
  spectrum_command.cc velocity_command.cc report_command.cc
  train_command.cc study_command.cc)
target_link_libraries(whvs PRIVATE whvs_pipeline whvs_io whvs_camera whvs_core CLI11::CLI11)
target_include_directories(whvs PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# `whvs report` runs this interpreter on the package in BUILD/python (env WHVS_PYTHON overrides).
if(Python_EXECUTABLE)
  set(WHVS_REPORT_PYTHON ${Python_EXECUTABLE})
else()
  set(WHVS_REPORT_PYTHON python3)
endif()
set_source_files_properties(report_command.cc PROPERTIES COMPILE_DEFINITIONS
  "WHVS_PYTHON_EXECUTABLE=\"${WHVS_REPORT_PYTHON}\";WHVS_PYTHON_DIR=\"${CMAKE_BINARY_DIR}/python\"")
if(WHVS_BUILD_MODEL)
  target_link_libraries(whvs PRIVATE whvs_train)
  target_compile_definitions(whvs PRIVATE WHVS_HAVE_MODEL)
endif()
install(TARGETS whvs RUNTIME DESTINATION bin)

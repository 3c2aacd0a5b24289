whvs_library(pipeline
  SOURCES synth_sequence.cc reconstruct.cc reconstruct_options.cc reconstruct_setup.cc calibration_pass.cc frame_reconstructor.cc
          reconstruct_assembly.cc frame_store.cc evaluate.cc wass_compat.cc spectrum.cc velocity.cc velocity_figure.cc
          occlusion_study.cc spectrum_options.cc velocity_options.cc
          synth_options.cc synth_store.cc occlusion_study_options.cc quality_report.cc
  DEPS whvs_hydro whvs_waves whvs_synth whvs_stereo whvs_geometry whvs_eval whvs_io whvs_camera whvs_core
       OpenMP::OpenMP_CXX)
if(WHVS_BUILD_MODEL)
  target_link_libraries(whvs_pipeline PUBLIC whvs_hydro_net)
endif()
whvs_test(synth_sequence_test synth_sequence_test.cc whvs_pipeline)
whvs_test(synth_options_test synth_options_test.cc whvs_pipeline)
whvs_test(synth_store_test synth_store_test.cc whvs_pipeline)
whvs_test(reconstruct_test reconstruct_test.cc whvs_pipeline)
whvs_test(reconstruct_options_test reconstruct_options_test.cc whvs_pipeline)
whvs_test(frame_store_test frame_store_test.cc whvs_pipeline)
whvs_test(wass_compat_test wass_compat_test.cc whvs_pipeline)
# The spectral analysis against the synthetic sea (needs whvs_synth, so it lives here).
whvs_test(spectrum_sea_test spectrum_sea_test.cc whvs_synth whvs_waves)
whvs_test(spectrum_pipeline_test spectrum_test.cc whvs_pipeline)
whvs_test(spectrum_options_test spectrum_options_test.cc whvs_pipeline)
whvs_test(velocity_test velocity_test.cc whvs_pipeline)
whvs_test(velocity_options_test velocity_options_test.cc whvs_pipeline)
whvs_test(occlusion_study_test occlusion_study_test.cc whvs_pipeline)
whvs_test(occlusion_study_options_test occlusion_study_options_test.cc whvs_pipeline)
whvs_test(evaluate_test evaluate_test.cc whvs_pipeline)
whvs_test(quality_report_test quality_report_test.cc whvs_pipeline)

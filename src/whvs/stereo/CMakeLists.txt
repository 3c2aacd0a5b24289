# Disparity estimation on rectified pairs: the DisparityEstimator interface, the registry of
# methods and their options (disparity_method.h), the OpenCV SGBM/BM baselines, and the
# sparse-match search-range estimate.
whvs_library(stereo
  SOURCES disparity_estimator.cc disparity_method.cc sgbm_estimator.cc bm_estimator.cc rectified_pair.cc photometric.cc plane_prior.cc disparity_check.cc left_right_check.cc
  DEPS whvs_core whvs_camera Eigen3::Eigen ${OpenCV_LIBS})
if(WHVS_BUILD_MODEL)
  # The "whvs" method: WHVS-Net (src/whvs/model) behind the same interface.
  target_sources(whvs_stereo PRIVATE whvs_estimator.cc)
  target_link_libraries(whvs_stereo PUBLIC whvs_model)
  target_compile_definitions(whvs_stereo PUBLIC WHVS_HAVE_MODEL PRIVATE WHVS_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
  whvs_test(whvs_estimator_test whvs_estimator_test.cc whvs_stereo)
endif()

whvs_test(stereo_test stereo_test.cc whvs_stereo whvs_synth)
whvs_test(plane_prior_test plane_prior_test.cc whvs_stereo)
whvs_test(disparity_check_test disparity_check_test.cc whvs_stereo)
whvs_test(left_right_check_test left_right_check_test.cc whvs_stereo)

# Disparity estimation on rectified pairs: the DisparityEstimator interface and factory,
# the OpenCV SGBM/BM baselines, and the sparse-match search-range estimate.
whvs_library(stereo
  SOURCES disparity_estimator.cc sgbm_estimator.cc bm_estimator.cc rectified_pair.cc photometric.cc plane_prior.cc
  DEPS whvs_core whvs_camera Eigen3::Eigen ${OpenCV_LIBS})

whvs_test(stereo_test stereo_test.cc whvs_stereo whvs_synth)
whvs_test(plane_prior_test plane_prior_test.cc whvs_stereo)

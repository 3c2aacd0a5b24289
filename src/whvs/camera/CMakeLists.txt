# Camera model (Brown distortion), WASS calibration I/O and stereo rectification.
whvs_library(camera
  SOURCES camera.cc wass_calibration.cc rectification.cc storage_check.cc
  DEPS whvs_core Eigen3::Eigen ${OpenCV_LIBS})

whvs_test(camera_test camera_test.cc whvs_camera)
whvs_test(wass_calibration_test wass_calibration_test.cc whvs_camera)
whvs_test(rectification_test rectification_test.cc whvs_camera)
whvs_test(storage_check_test storage_check_test.cc whvs_camera)

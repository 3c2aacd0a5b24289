# Triangulation with filters, outlier rejection, the mean sea plane and the sea frame,
# gridding onto the sea-frame (X, Y) grid, and extrinsic self-calibration.
whvs_library(geometry
  SOURCES point_cloud.cc plane.cc gridding.cc self_calibration.cc sea_mask.cc
  DEPS whvs_core whvs_camera Eigen3::Eigen ${OpenCV_LIBS} OpenMP::OpenMP_CXX)

whvs_test(geometry_test geometry_test.cc whvs_geometry whvs_synth)
whvs_test(self_calibration_test self_calibration_test.cc whvs_geometry whvs_synth)
whvs_test(sea_mask_test sea_mask_test.cc whvs_geometry)

whvs_library(io
  SOURCES netcdf.cc pfm.cc image.cc sequence.cc vtk.cc figure.cc
  DEPS whvs_core PkgConfig::NETCDF ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
whvs_test(io_netcdf_test netcdf_test.cc whvs_io)
whvs_test(io_pfm_test pfm_test.cc whvs_io)
whvs_test(io_image_test image_test.cc whvs_io)
whvs_test(io_sequence_test sequence_test.cc whvs_io)
whvs_test(io_vtk_test vtk_test.cc whvs_io)
whvs_test(io_figure_test figure_test.cc whvs_io)
whvs_test(io_fuzz_test fuzz_test.cc whvs_io)

# The synthetic sea: spectra, FFT cascades, scene and its solid objects, stereo renderer, occlusion masks.
whvs_library(synth
  SOURCES spectrum.cc bound_waves.cc sea_surface.cc scene.cc objects.cc renderer.cc sensor_effects.cc occlusion.cc
  DEPS whvs_core whvs_camera whvs_waves PkgConfig::FFTW3F OpenMP::OpenMP_CXX Eigen3::Eigen ${OpenCV_LIBS})

whvs_test(spectrum_test spectrum_test.cc whvs_synth)
whvs_test(bound_waves_test bound_waves_test.cc whvs_synth)
whvs_test(sea_surface_test sea_surface_test.cc whvs_synth whvs_waves)
whvs_test(renderer_test renderer_test.cc whvs_synth)
whvs_test(occlusion_test occlusion_test.cc whvs_synth)
whvs_test(scene_test scene_test.cc whvs_synth)
whvs_test(objects_test objects_test.cc whvs_synth)
whvs_test(sensor_effects_test sensor_effects_test.cc whvs_synth)

# The renderer's per-pixel loops (cascade interpolation, shading) at -O3: the fixed-count
# loops over cells and cascades are unrolled. No fast-math, so the images are the same.
set_source_files_properties(sea_surface.cc renderer.cc sensor_effects.cc PROPERTIES COMPILE_OPTIONS "$<$<CONFIG:Release>:-O3>")

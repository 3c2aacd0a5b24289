# Wave statistics: Welch spectra, spectral moments and bulk parameters, eta volumes and point
# series, the 3D wavenumber-frequency and directional spectra.
# FFTW double precision for the 1D Welch spectra (the project-wide PkgConfig::FFTW3F is single
# precision, used here for the large 3D transform). GLOBAL so that modules linking whvs_waves
# from other directories can resolve the imported target.
if(NOT TARGET PkgConfig::FFTW3)
  pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET GLOBAL fftw3)
endif()

whvs_library(waves SOURCES psd.cc wave_parameters.cc eta_volume.cc spectrum3d.cc resolved_band.cc
  DEPS whvs_io whvs_core PkgConfig::FFTW3 PkgConfig::FFTW3F)

whvs_test(psd_test psd_test.cc whvs_waves)
whvs_test(waves_spectrum3d_test spectrum3d_test.cc whvs_waves)
whvs_test(waves_parameters_test wave_parameters_test.cc whvs_waves)
# Tests that need the synthetic sea (whvs_synth, which is added after this directory and sits
# above waves/) are in src/whvs/pipeline/spectrum_test.cc, where every target exists.

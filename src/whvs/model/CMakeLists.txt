# WHVS-Net modules (libtorch): encoders, extrinsic FiLM, 1D correlation, attention, decoder,
# temporal fusion, the supervised and self-supervised losses and the composed network; verified reading of weights files (zip
# CRC-32s, DEFLATE, the MD5 of the record beside them). Depends on core, libtorch and nlohmann_json.
# Every .cc here includes <torch/torch.h> (~17 s per translation unit on one core); a
# precompiled header compiles it once for the library.
whvs_library(model
  SOURCES encoders.cc film.cc correlation.cc attention.cc decoder.cc refine.cc temporal_fusion.cc loss.cc self_supervised_loss.cc whvs_net.cc
          checksum.cc inflate.cc weights_file.cc
  DEPS whvs_core ${TORCH_LIBRARIES} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
target_precompile_headers(whvs_model PRIVATE <torch/torch.h>)
# Lets the inference kernels' exponentials vectorize (decoder.cc ConvexRows); no number changes.
target_compile_options(whvs_model PRIVATE -fno-math-errno)

whvs_test(model_test model_test.cc whvs_model)
# (The test is one translation unit: a precompiled header would not save time there, and
# GCC refuses to share the library's -fPIC header with a -fPIE executable.)
whvs_test(weights_file_test weights_file_test.cc whvs_model)
whvs_test(self_supervised_loss_test self_supervised_loss_test.cc whvs_model)

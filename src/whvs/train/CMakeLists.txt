# WHVS-Net training: synthetic stereo crops (dataset) and the training loop with
# checkpoints and resume (trainer). Depends on model (libtorch), synth (occlusion masks), camera (extrinsics), io (PFM),
# stereo (the smooth fill of masked pixels that inference uses, for filled occluders).
whvs_library(train
  SOURCES dataset.cc trainer.cc train_options.cc
  DEPS whvs_model whvs_synth whvs_stereo whvs_camera whvs_io whvs_core nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_precompile_headers(whvs_train PRIVATE <torch/torch.h>)

whvs_test(train_test train_test.cc whvs_train)
whvs_test(train_options_test train_options_test.cc whvs_train)

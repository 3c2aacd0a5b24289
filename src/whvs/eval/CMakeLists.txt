# Evaluation: metrics that compare a stage's output with ground truth (DESIGN.md "Definitions"),
# and the pieces of the occlusion study (areas of the grid, harmonic hole filling).
whvs_library(eval SOURCES metrics.cc occlusion.cc DEPS whvs_core whvs_waves ${OpenCV_LIBS})
whvs_test(eval_metrics_test metrics_test.cc whvs_eval)
whvs_test(eval_occlusion_test occlusion_test.cc whvs_eval)

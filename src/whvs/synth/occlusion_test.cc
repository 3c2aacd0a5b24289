#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "whvs/synth/occlusion.h"

namespace whvs {
namespace {

TEST(Occlusion, MasksHitTheRequestedRatio) {
  const cv::Size size(1228, 1029);
  const cv::Rect region(206, 194, 816, 640);
  for (const char* pattern : {"localized", "distributed"}) {
    for (double ratio : {0.05, 0.15, 0.30}) {
      const cv::Mat m = MakeOcclusionMask(size, region, pattern, ratio, 17);
      EXPECT_NEAR(MaskRatio(m, region), ratio, 0.005) << pattern << " " << ratio;
    }
  }
  EXPECT_EQ(cv::countNonZero(MakeOcclusionMask(size, region, "localized", 0.0, 1)), 0);
}

TEST(Occlusion, MasksHitTheRatioAtEverySizeSeedAndStep) {
  // The requirement: within 0.5% (absolute) of the requested ratio, for the paper's
  // full-resolution region, the quarter-resolution one `whvs study occlusion`'s test uses, and
  // every 5% step to 30%, over several seeds (the generator aims at 0.02%).
  struct Case {
    cv::Size size;
    cv::Rect region;
  };
  const Case cases[] = {{{2456, 2058}, {412, 389, 1632, 1280}}, {{614, 514}, {103, 97, 408, 320}}};
  for (const auto& c : cases)
    for (const char* pattern : {"localized", "distributed"})
      for (int step = 1; step <= 6; ++step)
        for (uint64_t seed : {1u, 2u, 3u}) {
          const double ratio = 0.05 * step;
          const cv::Mat m = MakeOcclusionMask(c.size, c.region, pattern, ratio, seed);
          EXPECT_NEAR(MaskRatio(m, c.region), ratio, 0.005)
              << pattern << " " << ratio << " seed " << seed << " " << c.size;
        }
}

TEST(Occlusion, PatternsDiffer) {
  // Localized: few large connected blobs; distributed: many small specks.
  const cv::Size size(1228, 1029);
  const cv::Rect region(206, 194, 816, 640);
  cv::Mat labels;
  const int n_loc = cv::connectedComponents(MakeOcclusionMask(size, region, "localized", 0.1, 3), labels) - 1;
  const int n_dis = cv::connectedComponents(MakeOcclusionMask(size, region, "distributed", 0.1, 3), labels) - 1;
  EXPECT_LE(n_loc, 12);
  EXPECT_GE(n_dis, 500);
}

TEST(Occlusion, ApplyPaintsOnlyMaskedPixels) {
  cv::Mat img(100, 100, CV_8UC1, cv::Scalar(50));
  const cv::Mat m = MakeOcclusionMask(img.size(), cv::Rect(0, 0, 100, 100), "distributed", 0.2, 5);
  ApplyOcclusion(&img, m, 235);
  EXPECT_EQ(cv::countNonZero(img == 235), cv::countNonZero(m));
  EXPECT_EQ(cv::countNonZero(img == 50), 100 * 100 - cv::countNonZero(m));
}

}  // namespace
}  // namespace whvs

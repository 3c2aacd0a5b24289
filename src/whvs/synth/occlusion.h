// Occlusion masks for robustness studies (paper Fig. 5a): "localized" (a few large
// irregular blobs: spray clouds, glare patches) and "distributed" (many small speckles:
// rain and droplets). The requested ratio is the occluded fraction of the reconstruction
// region; masks are drawn independently for each view (seeded), so each camera sees its
// own occluders, and are applied by painting the pixels with a fill value.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

namespace whvs {

// CV_8UC1 mask (255 = occluded) of `size`; the occluded fraction of `region` is `ratio`
// within 0.1% (blobs may extend outside the region). pattern: none|localized|distributed.
cv::Mat MakeOcclusionMask(cv::Size size, const cv::Rect& region, const std::string& pattern, double ratio,
                          uint64_t seed);

// Fraction of `region` that is non-zero in `mask`.
double MaskRatio(const cv::Mat& mask, const cv::Rect& region);

// Sets the masked pixels of an 8-bit image to fill_dn (8-bit DN); of a 16-bit image to
// the same fraction of full scale, fill_dn * 65535 / 255.
void ApplyOcclusion(cv::Mat* image, const cv::Mat& mask, double fill_dn);

}  // namespace whvs

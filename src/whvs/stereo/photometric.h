// Photometric preparation of a rectified pair before matching.
//
// Focus matching: real rigs are rarely focused alike (the arctic ship rig's cam1 is visibly
// softer than cam0), and a window cost sees a sharp and a blurred view of the same texture
// as different patterns. MatchFocus measures the relative blur of the two views and blurs
// the sharper one with the Gaussian that makes their normalized sharpness equal.
//
// Sharpness here is the contrast-normalized gradient energy over a window of the image:
//   s = mean(|grad I_b|^2) / var(I_b), I_b = I blurred by sigma_floor (0.7 px, so that sensor
// noise and 8-bit quantization do not count as detail). It does not depend on gain or offset
// and, for the same scene seen from two nearby views, differs only through the optics (a
// Gaussian blur of sigma multiplies the energy at wavenumber k by exp(-sigma^2 k^2)).
// The sigma is found by bisection on log(s_sharp(sigma) / s_soft) over [0, max_sigma].
// Measured: synthetic pairs (equal focus) give sigma < 0.3 px, below the threshold
// (min_sigma = 0.4 px) at which anything is changed; the arctic pairs give ~1.2-1.6 px on cam0.
#pragma once

#include <opencv2/core.hpp>

namespace whvs {

struct FocusMatch {
  double sharpness_left = 0, sharpness_right = 0;  // before (1/px^2)
  double sigma = 0;             // px of the Gaussian applied (0: nothing changed)
  bool blurred_left = false;    // which image was blurred (the sharper one)
};

struct FocusMatchOptions {
  double sigma_floor = 0.7;     // px, pre-blur of both images for the measurement only
  double min_sigma = 0.4;       // px; smaller differences are left alone
  double max_sigma = 4.0;       // px
  int max_side = 768;           // the measurement uses a centred window of at most this
  void Check() const;
};

// Measures the relative focus of `left` and `right` (8-bit, same size) over `region` (empty:
// the whole image; the central max_side x max_side window of it is used) and blurs the
// sharper of the two in place. Throws whvs::Error on bad input.
FocusMatch MatchFocus(cv::Mat* left, cv::Mat* right, const cv::Rect& region = {},
                      const FocusMatchOptions& options = {});

// The normalized sharpness s defined above, of `image` (8-bit) over `window`.
double NormalizedSharpness(const cv::Mat& image, const cv::Rect& window, double sigma_floor = 0.7);

// Masked pixels (keep == 0) of an 8-bit image replaced by a smooth fill from the kept ones,
// for a network that sees every pixel (WHVS-Net with a known mask; SGBM simply drops masked
// pixels). Push-pull: the kept pixels' weighted image pyramid (INTER_AREA halvings) is
// built until every pixel of the coarsest level has a kept pixel under it, then filled from
// the coarsest level up, each level's empty pixels taking the bilinear upsampling of the
// level above. Kept pixels are returned unchanged; the fill is a low-pass of their
// surroundings, with no texture to match, so the network's attention has to carry the
// surface across (as training's occluders teach it, train/dataset.h). keep: CV_8UC1 of the
// image's size; all-masked input is returned as mid-grey.
cv::Mat FillMaskedPixels(const cv::Mat& image, const cv::Mat& keep);

// What WHVS-Net is shown at the masked pixels of a view (`whvs reconstruct --method whvs
// --mask-fill`): the smooth fill above, and with paint_radius > 0 the grey `paint_dn` for
// every masked region that holds a disk of radius `paint_radius` px (the morphological
// opening of the masked pixels by that disk: blobs of spray, a crop; speckles keep the fill),
// i.e. an occluder as the network was trained with (`whvs train --occlusion` paints DN
// 160-255). Which is better depends on the scene (README, occlusion study: painting the
// study's large blobs helps there, and hurts on the guard crop); the default is the fill.
// Kept pixels are returned unchanged.
cv::Mat PrepareMaskedPixels(const cv::Mat& image, const cv::Mat& keep, int paint_radius, int paint_dn);

// The masked pixels (keep == 0) of the regions that hold a disk of `radius` px: the
// morphological opening of the masked pixels by that disk (255 = in such a region).
cv::Mat LargeMaskedRegions(const cv::Mat& keep, int radius);

// `keep` with every masked region that holds a disk of `margin` px grown by `margin` px
// (speckles narrower than that stay as they are). What WHVS-Net computes within a few px of
// a wide occluder saw the occluder's fill through its convolutions (`whvs reconstruct
// --mask-drop-margin`, pipeline/reconstruct.h). margin <= 0 or an empty mask: a copy.
cv::Mat GrowLargeMaskedRegions(const cv::Mat& keep, int margin);

}  // namespace whvs

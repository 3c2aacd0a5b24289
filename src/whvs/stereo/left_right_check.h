// Left-right consistency of a disparity map, whatever method made it: the same method run
// with the right view as reference must find the same matches.
//
// Any method that takes the left view as reference gives the right view's map when it is run
// on the mirrored pair (MirrorPair): left' = flip(right), right' = flip(left), flipped about
// the vertical axis (u' = W - 1 - u). A right pixel u_r that matches the left pixel
// u_l = u_r + d_r becomes u' = W - 1 - u_r, and its match W - 1 - u_l = u' - d_r, so the
// mirrored map d'(u') is d_r(W - 1 - u') with the usual sign (RightFromMirrored flips it
// back). A sea plane d = a u + b v + c of the left view is, for the right view,
// d_r = (a u_r + b v + c) / (1 - a) (u_l = u_r + d_r on the plane), and in the mirrored pair
// (MirrorPlane) a' = -a / (1 - a), b' = b / (1 - a), c' = (a (W - 1) + c) / (1 - a).
//
// The check (CompareLeftRight): for each left pixel u with a value d_l, the right map at
// u - d_l (linear between its two neighbours, both with values), e = d_l(u) - d_r(u - d_l).
// Where both maps are right, e is the sum of their errors; a mismatch in either view, an
// occlusion, or a map that is biased in the way the views differ shows as |e| of a pixel or
// more. The summary counts the left pixels with a value, those compared, the median |e| and
// the share within `tolerance_px`.
#pragma once

#include <opencv2/core.hpp>

#include "whvs/stereo/plane_prior.h"

namespace whvs {

struct MirroredPair {
  cv::Mat left, right;  // flip(right), flip(left)
};
MirroredPair MirrorPair(const cv::Mat& left, const cv::Mat& right);

// The plane of the left view's disparity as the mirrored pair's (above); width: the images'.
// Throws whvs::Error for a >= 1 (no right-view plane).
DisparityPlane MirrorPlane(const DisparityPlane& plane, int width);

// The mirrored pair's map (left' reference) as the right view's map, d_r(u_r) = d'(W - 1 - u_r).
cv::Mat RightFromMirrored(const cv::Mat& mirrored_disparity);

struct LeftRightSummary {
  long pixels = 0;                 // left pixels in the region with a value
  long compared = 0;               // of those, with a right value at their match
  double median_abs_px = NAN;      // median |e| over the compared
  double consistent_fraction = NAN;  // share of the compared with |e| <= tolerance_px
  double unmatched_fraction = NAN;   // share of the pixels without a right value (occluded, masked, failed)
};

// left_disparity, right_disparity: CV_32FC1 of one size (NaN = no value); region: the left
// pixels judged (empty: all). Throws whvs::Error on bad sizes or types, or tolerance <= 0.
LeftRightSummary CompareLeftRight(const cv::Mat& left_disparity, const cv::Mat& right_disparity,
                                  const cv::Rect& region, double tolerance_px = 1.0);

}  // namespace whvs

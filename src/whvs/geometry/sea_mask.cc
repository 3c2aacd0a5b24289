#include "whvs/geometry/sea_mask.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <unordered_map>

#include "whvs/core/error.h"

namespace whvs {

namespace {

void CheckNeighbour(const cv::Mat& cur, const cv::Mat& other, const char* name) {
  if (other.empty()) return;
  WHVS_CHECK(other.size() == cur.size() && other.type() == CV_8UC1, "TemporalZncc: the ", name,
             " frame must be 8-bit of ", cur.cols, "x", cur.rows, ", got ", other.cols, "x", other.rows);
}

cv::Mat Box(const cv::Mat& m, int w) {
  cv::Mat out;
  cv::blur(m, out, cv::Size(w, w), cv::Point(-1, -1), cv::BORDER_REFLECT);
  return out;
}

// Local mean and variance of a (blurred, CV_32F) image.
struct LocalMoments {
  cv::Mat mean, var;
};
LocalMoments Moments(const cv::Mat& a, int w) {
  LocalMoments m;
  m.mean = Box(a, w);
  m.var = Box(a.mul(a), w) - m.mean.mul(m.mean);
  cv::max(m.var, 0, m.var);
  return m;
}

cv::Mat Blurred(const cv::Mat& img) {
  cv::Mat f, out;
  img.convertTo(f, CV_32F);
  cv::GaussianBlur(f, out, cv::Size(0, 0), 1.0);
  return out;
}

double MedianOf(std::vector<float> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

cv::Mat TemporalZncc(const cv::Mat& cur, const cv::Mat& prev, const cv::Mat& next, int window) {
  WHVS_CHECK(!cur.empty() && cur.type() == CV_8UC1, "TemporalZncc: the frame must be an 8-bit image");
  WHVS_CHECK(window >= 1, "TemporalZncc: window must be >= 1 px, got ", window);
  CheckNeighbour(cur, prev, "previous");
  CheckNeighbour(cur, next, "next");
  if (prev.empty() && next.empty()) return {};
  const cv::Mat a = Blurred(cur);
  const LocalMoments ma = Moments(a, window);
  cv::Mat out;
  for (const cv::Mat* other : {&prev, &next}) {
    if (other->empty()) continue;
    const cv::Mat b = Blurred(*other);
    const LocalMoments mb = Moments(b, window);
    const cv::Mat cov = Box(a.mul(b), window) - ma.mean.mul(mb.mean);
    cv::Mat den;
    cv::sqrt(ma.var.mul(mb.var) + 1e-3, den);
    const cv::Mat z = cov / den;
    if (out.empty()) out = z;
    else cv::min(out, z, out);
  }
  return out;
}

cv::Mat MovingMask(const cv::Mat& zncc, double still_zncc, int clean) {
  cv::Mat m = zncc < still_zncc;  // 255 / 0
  if (clean > 1) {
    const cv::Mat k = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(clean, clean));
    cv::morphologyEx(m, m, cv::MORPH_OPEN, k);
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, k);
  }
  return m;
}

cv::Mat RangeMask(cv::Size size, double a, double b, double c, double min_disparity) {
  cv::Mat m(size, CV_8UC1);
  for (int v = 0; v < size.height; ++v) {
    uint8_t* row = m.ptr<uint8_t>(v);
    for (int u = 0; u < size.width; ++u) row[u] = a * u + b * v + c >= min_disparity ? 255 : 0;
  }
  return m;
}

double TrimmedSigma(std::vector<float> abs_z) {
  if (abs_z.empty()) return 0;
  double sigma = 1.4826 * MedianOf(abs_z);
  for (int it = 0; it < 20 && sigma > 0; ++it) {
    std::vector<float> inside;
    inside.reserve(abs_z.size());
    for (float z : abs_z)
      if (z < 3 * sigma) inside.push_back(z);
    const double next = MedianOf(inside) / 0.67237;
    const bool settled = std::fabs(next - sigma) <= 1e-3 * sigma;
    sigma = next;
    if (settled) break;
  }
  return sigma;
}

OffSeaResult KeepSeaPoints(const std::vector<Eigen::Vector3f>& points, const std::vector<cv::Point>& pixels,
                           const OffSeaOptions& o) {
  WHVS_CHECK(points.size() == pixels.size(), "KeepSeaPoints: ", points.size(), " points but ", pixels.size(),
             " pixels");
  WHVS_CHECK(o.block >= 1 && o.block_sigmas > 0 && o.point_sigmas > 0, "KeepSeaPoints: bad options");
  OffSeaResult r;
  r.keep.assign(points.size(), 1);
  std::vector<float> az(points.size());
  for (size_t k = 0; k < points.size(); ++k) az[k] = std::fabs(points[k].z());
  r.sigma = TrimmedSigma(az);
  if (r.sigma <= 0) return r;
  // The points of each block (row-major block index).
  int columns = 1;
  for (const cv::Point& p : pixels) columns = std::max(columns, p.x / o.block + 1);
  std::unordered_map<long, std::vector<size_t>> blocks;
  for (size_t k = 0; k < points.size(); ++k)
    blocks[long(pixels[k].y / o.block) * columns + pixels[k].x / o.block].push_back(k);
  for (const auto& [index, idx] : blocks) {
    if (int(idx.size()) < o.min_block_points) continue;
    std::vector<float> z;
    z.reserve(idx.size());
    for (size_t k : idx) z.push_back(points[k].z());
    if (std::fabs(MedianOf(z)) <= o.block_sigmas * r.sigma) continue;
    for (size_t k : idx) r.keep[k] = 0;
    r.dropped_blocks.emplace_back(int(index % columns) * o.block, int(index / columns) * o.block, o.block, o.block);
  }
  for (size_t k = 0; k < points.size(); ++k) {
    if (az[k] > o.point_sigmas * r.sigma) r.keep[k] = 0;
    r.dropped += r.keep[k] == 0;
  }
  return r;
}

}  // namespace whvs

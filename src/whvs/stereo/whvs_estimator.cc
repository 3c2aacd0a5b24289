#include "whvs/stereo/whvs_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>

#include <torch/torch.h>

#include "whvs/core/error.h"
#include "whvs/model/whvs_net.h"

#ifndef WHVS_MODELS_DIR
#define WHVS_MODELS_DIR "models"
#endif

namespace whvs {
namespace fs = std::filesystem;

struct WhvsEstimator::Impl {
  model::WhvsNet net{nullptr};
  torch::Device device{torch::kCPU};
  torch::Tensor extrinsics;  // [1, 12]
};

std::string WhvsEstimator::ResolveModelPath(const std::string& requested) {
  if (!requested.empty()) {
    if (!fs::is_regular_file(requested)) WHVS_THROW("whvs: --model ", requested, ": no such file");
    return requested;
  }
  if (const char* env = std::getenv("WHVS_MODEL"); env && *env) {
    if (!fs::is_regular_file(env)) WHVS_THROW("whvs: $WHVS_MODEL=", env, ": no such file");
    return env;
  }
  const fs::path shipped = fs::path(WHVS_MODELS_DIR) / "whvsnet.pt";
  if (!fs::is_regular_file(shipped))
    WHVS_THROW("whvs: no model given and the shipped ", shipped.string(),
               " is missing (train one with whvs train, pass it with --model FILE)");
  return shipped.string();
}

WhvsEstimator::WhvsEstimator(const DisparityOptions& options) : impl_(std::make_unique<Impl>()), options_(options) {
  options_.Check();
  model_path_ = ResolveModelPath(options.model);
  if (options.device == "cuda") {
    WHVS_CHECK(torch::cuda::is_available(), "whvs: --device cuda: this libtorch has no CUDA device");
    impl_->device = torch::Device(torch::kCUDA);
  }
  if (options.threads > 0) at::set_num_threads(options.threads);
  impl_->net = model::LoadWhvsNet(model_path_, impl_->device);
  impl_->net->eval();
  // The soft-argmax (Eq. 12) of a wide row is pulled towards the middle of its candidates by
  // the probability left on far ones: keep the candidates to the window training saw.
  impl_->net->set_max_disparity(options.search_window);
  std::vector<float> e = options.extrinsics;
  if (e.empty()) e = {1, 0, 0, 0, 1, 0, 0, 0, 1, -1, 0, 0};
  impl_->extrinsics = torch::from_blob(e.data(), {1, 12}, torch::kFloat32).clone().to(impl_->device);
}

WhvsEstimator::~WhvsEstimator() = default;

bool WhvsEstimator::temporal() const { return options_.temporal && impl_->net->options.use_temporal(); }
long long WhvsEstimator::parameters() const { return model::CountParameters(*impl_->net); }

namespace {

// rows [y0, y0 + h) x cols [x0, x0 + w) of img, edge pixels replicated outside it, as [1,1,h,w] in [-1, 1].
torch::Tensor Window(const cv::Mat& img, int x0, int y0, int w, int h) {
  auto t = torch::empty({1, 1, h, w}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (int y = 0; y < h; ++y) {
    const uint8_t* row = img.ptr<uint8_t>(std::clamp(y0 + y, 0, img.rows - 1));
    for (int x = 0; x < w; ++x) p[int64_t(y) * w + x] = row[std::clamp(x0 + x, 0, img.cols - 1)] / 127.5f - 1.f;
  }
  return t;
}

}  // namespace

cv::Mat WhvsEstimator::Compute(const cv::Mat& left, const cv::Mat& right) {
  CheckStereoPair(left, right, "whvs");
  const cv::Rect roi = options_.roi.area() > 0 ? (options_.roi & cv::Rect(0, 0, left.cols, left.rows))
                                               : cv::Rect(0, 0, left.cols, left.rows);
  WHVS_CHECK(roi.area() > 0, "whvs: the region ", options_.roi, " is outside the ", left.cols, "x", left.rows, " image");
  const int m = static_cast<int>(impl_->net->size_multiple());
  const int W = (roi.width + m - 1) / m * m;
  const int strip = std::min(options_.strip_rows, (roi.height + m - 1) / m * m) / m * m;
  const int overlap = std::min(options_.strip_overlap, strip / 4);
  cv::Mat out(left.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  torch::InferenceMode guard;
  // Strip starts: stride strip - overlap, the last one aligned to the region's bottom.
  std::vector<int> starts;
  for (int y = roi.y;; y += strip - overlap) {
    if (y + strip >= roi.br().y) {
      starts.push_back(std::max(roi.y, roi.br().y - strip));
      break;
    }
    starts.push_back(y);
  }
  for (size_t k = 0; k < starts.size(); ++k) {
    const int y0 = starts[k];
    int shift = options_.min_disparity;
    if (has_guess_) {
      double lo = 1e30;
      for (int y : {y0, y0 + strip - 1})
        for (int x : {roi.x, roi.br().x - 1}) lo = std::min(lo, guess_.At(x, y));  // affine: min at a corner
      shift = static_cast<int>(std::floor(lo)) - options_.guess_margin;
    }
    shift = std::max(0, shift);
    auto l = Window(left, roi.x, y0, W, strip).to(impl_->device);
    auto r = Window(right, roi.x - shift, y0, W, strip).to(impl_->device);
    auto d = impl_->net->forward(l, r, impl_->extrinsics).disparity.to(torch::kCPU).contiguous();
    const float* p = d.data_ptr<float>();
    // Rows this strip owns: from the middle of the overlap with the previous strip to the
    // middle of the overlap with the next one.
    const int own0 = k == 0 ? y0 : (y0 + starts[k - 1] + strip) / 2;
    const int own1 = k + 1 == starts.size() ? std::min(roi.br().y, y0 + strip) : (y0 + strip + starts[k + 1]) / 2;
    for (int y = own0; y < own1; ++y) {
      float* o = out.ptr<float>(y);
      const float* q = p + int64_t(y - y0) * W;
      for (int x = 0; x < roi.width; ++x) {
        const float dv = q[x] + static_cast<float>(shift);
        const int u = roi.x + x;
        o[u] = (std::isfinite(dv) && u - dv >= 0) ? dv : std::numeric_limits<float>::quiet_NaN();
      }
    }
  }
  has_guess_ = false;  // one guess per frame
  return out;
}

cv::Mat WhvsEstimator::Fuse(const cv::Mat& prev, const cv::Mat& cur, const cv::Mat& next) const {
  WHVS_CHECK(cur.type() == CV_32FC1, "whvs: Fuse: expected CV_32FC1 disparities");
  if (!temporal()) return cur.clone();
  const auto& t = impl_->net->options.temporal();
  auto as_tensor = [&](const cv::Mat& m) -> torch::Tensor {
    if (m.empty()) return {};
    WHVS_CHECK(m.size() == cur.size() && m.type() == CV_32FC1, "whvs: Fuse: neighbour disparity size/type differs");
    cv::Mat c = m.isContinuous() ? m : m.clone();
    return torch::from_blob(c.data, {1, 1, c.rows, c.cols}, torch::kFloat32).clone();
  };
  torch::InferenceMode guard;
  auto dt = as_tensor(cur);
  auto valid = torch::isfinite(dt);
  auto term = [&](const torch::Tensor& n, double tau) {
    if (!n.defined()) return torch::zeros_like(dt);
    auto diff = torch::where(torch::isfinite(n) & valid, n - dt, torch::zeros_like(dt));
    return tau * torch::exp(-diff.abs() / t.sigma_d()) * diff;
  };
  // With learnable fusion the trained values are used (TemporalFusion::forward); set values otherwise.
  torch::Tensor fused;
  if (t.learnable()) {
    auto clean = [&](const torch::Tensor& n) {
      return n.defined() ? torch::where(torch::isfinite(n) & valid, n, dt) : torch::Tensor();
    };
    fused = impl_->net->fuse(clean(as_tensor(prev)), dt, clean(as_tensor(next)));
  } else {
    fused = dt + term(as_tensor(prev), t.tau_prev()) + term(as_tensor(next), t.tau_next());
  }
  fused = fused.contiguous();
  cv::Mat out(cur.size(), CV_32FC1);
  std::memcpy(out.data, fused.data_ptr<float>(), sizeof(float) * cur.total());
  return out;
}

}  // namespace whvs

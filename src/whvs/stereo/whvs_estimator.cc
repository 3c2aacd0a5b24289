#include "whvs/stereo/whvs_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <torch/torch.h>

#include "whvs/core/cpu_load.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/model/precision.h"
#include "whvs/model/threads.h"
#include "whvs/model/whvs_net.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"

#ifndef WHVS_MODELS_DIR
#define WHVS_MODELS_DIR "models"
#endif

namespace whvs {
namespace fs = std::filesystem;

struct WhvsEstimator::Impl {
  OtherCpuLoad load;  // parallel "auto": other processes' use of the CPU since the last frame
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

std::string WhvsEstimator::ResolvePrecision(const DisparityOptions& options) {
  if (options.whvs.precision != "auto") return options.whvs.precision;
  if (options.whvs.device != "cpu") return "fp32";
  // oneDNN limited to an ISA without bf16 (DNNL_MAX_CPU_ISA, e.g. AVX2 to time what an
  // AVX2-only CPU runs) has no bf16 convolutions either.
  if (const char* isa = std::getenv("DNNL_MAX_CPU_ISA")) {
    const std::string s = isa;
    if (s.find("BF16") == std::string::npos && s.find("AMX") == std::string::npos && s != "ALL") return "fp32";
  }
#if defined(__x86_64__) && defined(__GNUC__)
  return __builtin_cpu_supports("avx512bf16") ? "bf16" : "fp32";
#else
  return "fp32";
#endif
}

WhvsEstimator::WhvsEstimator(const DisparityOptions& options) : impl_(std::make_unique<Impl>()), options_(options) {
  options_.method = "whvs";
  options_.Check();
  model_path_ = ResolveModelPath(options.whvs.model);
  bf16_ = ResolvePrecision(options_) == "bf16";
  if (options.whvs.device == "cuda") {
    WHVS_CHECK(torch::cuda::is_available(), "whvs: --device cuda: this libtorch has no CUDA device");
    impl_->device = torch::Device(torch::kCUDA);
  }
  // Threads (header): "strips" runs a frame's strips on parallel threads, "ops" one strip at a
  // time with libtorch's threads inside it.
  threads_ = options.threads > 0 ? options.threads : model::DefaultIntraOpThreads();
  model::SetIntraOpThreads(threads_);
  impl_->net = model::LoadWhvsNet(model_path_, impl_->device);
  impl_->net->eval();
  if (impl_->net->options.channels_last()) model::UseChannelsLast(*impl_->net);
  // The soft-argmax (Eq. 12) of a wide row is pulled towards the middle of its candidates by
  // the probability left on far ones: keep the candidates to the window training saw.
  impl_->net->set_max_disparity(2 * impl_->net->options.residual_margin());
  std::vector<float> e = options.extrinsics;
  if (e.empty()) e = {1, 0, 0, 0, 1, 0, 0, 0, 1, -1, 0, 0};
  impl_->extrinsics = torch::from_blob(e.data(), {1, 12}, torch::kFloat32).clone().to(impl_->device);
}

WhvsEstimator::~WhvsEstimator() = default;

bool WhvsEstimator::temporal() const { return options_.whvs.temporal && impl_->net->options.use_temporal(); }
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

// The attention keys of the window at (x0, y0), [1, 1, h, w] each, edge pixels replicated as
// Window does (see the header): `weight` 0 where a masked position is no key, `prior` 1 where
// a masked position stays a key with the sea-plane guess as its cue (in a wide masked region
// of prior_left, or its match by the guess in prior_right). Both undefined without masks;
// weight undefined when under 5% of the positions are keys, prior when none has the prior.
struct Keys {
  torch::Tensor weight, prior;
};
Keys KeyWeights(const cv::Mat& key_left, const cv::Mat& key_right, const cv::Mat& prior_left,
                const cv::Mat& prior_right, const DisparityPlane* guess, const cv::Size& size, int x0, int y0,
                int w, int h) {
  if (key_left.empty() && key_right.empty()) return {};
  for (const cv::Mat* m : {&key_left, &key_right, &prior_left, &prior_right})
    WHVS_CHECK(m->empty() || m->size() == size, "whvs: mask size ", m->size(), " differs from the image's ", size);
  auto t = torch::empty({1, 1, h, w}, torch::kFloat32), pt = torch::zeros({1, 1, h, w}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  float* pp = pt.data_ptr<float>();
  double sum = 0, priors = 0;
  for (int y = 0; y < h; ++y) {
    const int v = std::clamp(y0 + y, 0, size.height - 1);
    const uint8_t* ml = key_left.empty() ? nullptr : key_left.ptr<uint8_t>(v);
    const uint8_t* mr = key_right.empty() ? nullptr : key_right.ptr<uint8_t>(v);
    const uint8_t* pl = prior_left.empty() || !guess ? nullptr : prior_left.ptr<uint8_t>(v);
    const uint8_t* pr = prior_right.empty() || !guess ? nullptr : prior_right.ptr<uint8_t>(v);
    for (int x = 0; x < w; ++x) {
      const int u = std::clamp(x0 + x, 0, size.width - 1);
      bool ok = !ml || ml[u], prior = !ok && pl && pl[u];
      if (mr && guess) {  // the match by the sea-plane guess (without one: the left mask only)
        const long ur = std::lround(u - guess->At(u, v));
        const bool in = ur >= 0 && ur < size.width;
        if (ok && !(in && mr[ur])) ok = false, prior = pr && (!in || pr[ur]);
      }
      if (prior) ok = true, pp[int64_t(y) * w + x] = 1.f, priors += 1;
      p[int64_t(y) * w + x] = ok ? 1.f : 0.f;
      sum += ok;
    }
  }
  // A strip with almost no usable key: leave the attention as trained rather than average
  // over a handful of positions.
  Keys k;
  if (sum >= 0.05 * double(w) * h) k.weight = t;
  if (k.weight.defined() && priors > 0) k.prior = pt;
  return k;
}

// The weights [1, 1, h, w] of a mask's window at (x0, y0): 1 where the mask is usable, edge
// pixels replicated as Window does; undefined when the mask is empty or under 5% are usable.
// Used for the right view's correlation candidates and, for both views, as the position
// weights of the encoders' GroupNorm statistics.
torch::Tensor MaskWeights(const cv::Mat& mask, int x0, int y0, int w, int h) {
  if (mask.empty()) return {};
  auto t = torch::empty({1, 1, h, w}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  double sum = 0;
  for (int y = 0; y < h; ++y) {
    const uint8_t* m = mask.ptr<uint8_t>(std::clamp(y0 + y, 0, mask.rows - 1));
    for (int x = 0; x < w; ++x) sum += p[int64_t(y) * w + x] = m[std::clamp(x0 + x, 0, mask.cols - 1)] ? 1.f : 0.f;
  }
  return sum >= 0.05 * double(w) * h ? t : torch::Tensor();
}

}  // namespace

void WhvsEstimator::SetMasks(const cv::Mat& left, const cv::Mat& right) {
  auto grow = [&](const cv::Mat& m, int r) -> cv::Mat {
    if (m.empty()) return {};
    WHVS_CHECK(m.type() == CV_8UC1, "whvs: masks must be 8-bit single-channel");
    cv::Mat usable = m != 0;  // 255 / 0
    if (size_t(cv::countNonZero(usable)) == usable.total()) return {};
    if (r > 0) cv::erode(usable, usable, cv::getStructuringElement(cv::MORPH_RECT, {2 * r + 1, 2 * r + 1}));
    return usable;
  };
  // The left mask as given (grown, speckle would leave few keys: measured worse), the right one
  // grown for the keys' matches (a match by the guess is a few px off), as given for candidates.
  masks_both_ = !left.empty() && !right.empty();
  key_left_ = grow(left, 0);
  key_right_ = grow(right, options_.whvs.key_mask_margin);
  candidates_right_ = grow(right, 0);
  // The masked regions whose keys keep their place with the guess as cue: those holding a disk
  // of key_prior_radius px (speckles narrower than that are no keys); the right one grown as
  // the keys' right mask is. Only with both views' masks given (header).
  prior_left_ = prior_right_ = cv::Mat();
  if (options_.whvs.key_prior && masks_both_) {
    if (!key_left_.empty()) prior_left_ = LargeMaskedRegions(key_left_, options_.whvs.key_prior_radius);
    if (!candidates_right_.empty()) {
      prior_right_ = LargeMaskedRegions(candidates_right_, options_.whvs.key_prior_radius);
      if (options_.whvs.key_mask_margin > 0)
        cv::dilate(prior_right_, prior_right_,
                   cv::getStructuringElement(cv::MORPH_RECT, {2 * options_.whvs.key_mask_margin + 1, 2 * options_.whvs.key_mask_margin + 1}));
    }
  }
}

namespace {

// The plane the right view is warped by: the sea-plane guess less the model's residual margin
// (without a guess, the constant min_disparity), so that the network's d' = (d - base) / (1 - a)
// lies in [0, 2 margin] (header).
DisparityPlane WarpBase(const DisparityPlane* guess, int min_disparity, int margin) {
  if (!guess) return {0, 0, double(min_disparity)};
  return {guess->a, guess->b, guess->c - margin};
}

// Strip starts: stride strip - overlap, the last one aligned to the region's bottom.
std::vector<int> StripStarts(const cv::Rect& roi, int strip, int overlap) {
  std::vector<int> starts;
  for (int y = roi.y;; y += strip - overlap) {
    if (y + strip >= roi.br().y) {
      starts.push_back(std::max(roi.y, roi.br().y - strip));
      break;
    }
    starts.push_back(y);
  }
  return starts;
}

// A usable-mask's window warped as the right view is (nearest; outside the image: unusable),
// as MaskWeights gives it (undefined when the mask is empty or under 5% are usable).
torch::Tensor WarpedMaskWeights(const cv::Mat& mask, const DisparityPlane& base, const cv::Rect& window) {
  if (mask.empty()) return {};
  const cv::Mat w = WarpRightByPlane(mask, base, window, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
  return MaskWeights(w, 0, 0, w.cols, w.rows);
}

}  // namespace

struct WhvsEstimator::StripMaps {
  torch::Tensor keys, candidates, norm, prior, prior_weight;  // undefined = not used
};

// The strip's attention keys, candidates, GroupNorm weights and key prior (header).
WhvsEstimator::StripMaps WhvsEstimator::MaskMaps(const cv::Size& size, const DisparityPlane& base,
                                                 const cv::Rect& window) const {
  StripMaps s;
  const int x0 = window.x, y0 = window.y, W = window.width, H = window.height;
  const Keys keys = KeyWeights(key_left_, key_right_, prior_left_, prior_right_, has_guess_ ? &guess_ : nullptr, size,
                               x0, y0, W, H);
  s.keys = keys.weight;
  s.candidates = WarpedMaskWeights(candidates_right_, base, window);
  // GroupNorm position weights only with both views' masks given (either may be all usable):
  // with one view's occluders unknown, the two views would be normalised over different
  // content and their features compared unlike with like (measured worse).
  if (masks_both_) {
    const auto lw = MaskWeights(key_left_, x0, y0, W, H);
    const auto ones = [&] { return torch::ones({1, 1, H, W}); };
    if (lw.defined() || s.candidates.defined())
      s.norm = torch::cat({lw.defined() ? lw : ones(), s.candidates.defined() ? s.candidates : ones()}, 0);
  }
  // A key with the prior has the guess's residual as its cue: margin / (1 - a) everywhere.
  if (keys.prior.defined()) {
    s.prior_weight = keys.prior;
    s.prior = torch::full({1, 1, H, W}, float((guess_.c - base.c) / (1 - base.a)));
  }
  const auto dev = [&](torch::Tensor& t) { if (t.defined()) t = t.to(impl_->device); };
  for (torch::Tensor* t : {&s.keys, &s.candidates, &s.norm, &s.prior, &s.prior_weight}) dev(*t);
  return s;
}

// How a region is cut into strips and where each strip's window lies (Compute).
struct WhvsEstimator::StripPlan {
  cv::Rect roi;
  int strip = 0, pad = 0, x0 = 0, W = 0;
  DisparityPlane base;
  std::vector<int> starts;
};

WhvsEstimator::StripPlan WhvsEstimator::PlanStrips(const cv::Mat& left) const {
  StripPlan p;
  p.roi = options_.roi.area() > 0 ? (options_.roi & cv::Rect(0, 0, left.cols, left.rows))
                                  : cv::Rect(0, 0, left.cols, left.rows);
  WHVS_CHECK(p.roi.area() > 0, "whvs: the region ", options_.roi, " is outside the ", left.cols, "x", left.rows,
             " image");
  const int m = static_cast<int>(impl_->net->size_multiple());
  p.strip = std::min(options_.whvs.strip_rows, (p.roi.height + m - 1) / m * m) / m * m;
  const int overlap = std::min(options_.whvs.strip_overlap, p.strip / 4);
  const int margin = static_cast<int>(impl_->net->options.residual_margin());
  p.base = WarpBase(has_guess_ ? &guess_ : nullptr, options_.min_disparity, margin);
  WHVS_CHECK(std::abs(1 - p.base.a) > 1e-3, "whvs: degenerate sea-plane guess (a = ", p.base.a, ")");
  // Left context: the first 2 margin columns of a window have their matches left of it, so the
  // window starts that far (+ 16 px) left of the region, as far as the image allows.
  p.pad = options_.whvs.left_context ? std::clamp(2 * margin + 16, 0, p.roi.x) : 0;
  p.x0 = p.roi.x - p.pad;
  p.W = (p.roi.width + p.pad + m - 1) / m * m;
  p.starts = StripStarts(p.roi, p.strip, overlap);
  return p;
}

// The network's residual d' [1, 1, strip, W] (CPU, float32) of strip k.
torch::Tensor WhvsEstimator::StripResidual(const cv::Mat& left, const cv::Mat& right, const StripPlan& p,
                                           size_t k) const {
  torch::InferenceMode guard;  // thread-local: set in the thread that runs the strip
  const cv::Rect window(p.x0, p.starts[k], p.W, p.strip);
  auto l = Window(left, window.x, window.y, p.W, p.strip).to(impl_->device);
  auto r = Window(WarpRightByPlane(right, p.base, window, cv::INTER_CUBIC, cv::BORDER_REPLICATE), 0, 0, p.W, p.strip)
               .to(impl_->device);
  const StripMaps s = MaskMaps(left.size(), p.base, window);
  model::BFloat16Autocast bf16(bf16_);
  return impl_->net->forward(l, r, impl_->extrinsics, s.keys, s.candidates, s.norm, s.prior, s.prior_weight)
      .disparity.to(torch::kCPU)
      .to(torch::kFloat32)
      .contiguous();
}

// Writes the rows strip k owns, d = base + (1 - a) d', into out: from the middle of the
// overlap with the previous strip to the middle of the overlap with the next one.
void WhvsEstimator::WriteStrip(const StripPlan& p, size_t k, const torch::Tensor& residual, cv::Mat& out) {
  const float* q0 = residual.data_ptr<float>();
  const int y0 = p.starts[k], n = static_cast<int>(p.starts.size());
  const int own0 = k == 0 ? y0 : (y0 + p.starts[k - 1] + p.strip) / 2;
  const int own1 = static_cast<int>(k) + 1 == n ? std::min(p.roi.br().y, y0 + p.strip) : (y0 + p.strip + p.starts[k + 1]) / 2;
  for (int y = own0; y < own1; ++y) {
    float* o = out.ptr<float>(y);
    const float* q = q0 + int64_t(y - y0) * p.W + p.pad;
    for (int x = 0; x < p.roi.width; ++x) {
      const int u = p.roi.x + x;
      const float dv = static_cast<float>(p.base.At(u, y) + (1 - p.base.a) * q[x]);
      o[u] = (std::isfinite(dv) && u - dv >= 0) ? dv : std::numeric_limits<float>::quiet_NaN();
    }
  }
}

// "auto": strips while other processes kept over a quarter of a core busy since the previous
// frame (or since the model was loaded), else libtorch's threads (header).
bool WhvsEstimator::StripsInParallel() const {
  if (options_.whvs.parallel != "auto") return options_.whvs.parallel == "strips";
  const double others = impl_->load.Sample();
  const bool strips = others > 0.25;
  WHVS_LOG_DEBUG("whvs: other processes used ", others, " cores since the last frame: ",
                 strips ? "strips in parallel" : "libtorch's threads");
  return strips;
}

cv::Mat WhvsEstimator::Compute(const cv::Mat& left, const cv::Mat& right) {
  CheckStereoPair(left, right, "whvs");
  const StripPlan plan = PlanStrips(left);
  cv::Mat out(left.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  // Strips in parallel (model/threads.h), each with threads / workers intra-op threads; the
  // strips own disjoint output rows.
  const int n = static_cast<int>(plan.starts.size());
  const int workers = impl_->device.is_cpu() && StripsInParallel() ? std::min(threads_, n) : 1;
  model::ForEachOnWorkers(plan.starts.size(), workers, std::max(1, threads_ / workers), [&](size_t k) {
    WriteStrip(plan, k, StripResidual(left, right, plan, k), out);
  });
  has_guess_ = false;  // one guess per frame
  return out;
}

cv::Mat WhvsEstimator::Fuse(const cv::Mat& prev, const cv::Mat& cur, const cv::Mat& next) const {
  WHVS_CHECK(cur.type() == CV_32FC1, "whvs: Fuse: expected CV_32FC1 disparities");
  if (!temporal()) return cur.clone();
  for (const cv::Mat* n : {&prev, &next})
    WHVS_CHECK(n->empty() || (n->size() == cur.size() && n->type() == CV_32FC1),
               "whvs: Fuse: neighbour disparity size/type differs");
  // Eq. 16 pixel by pixel, with the trained sigma_d, tau_{-1}, tau_{+1} (or the set ones):
  // d_t + sum_n tau_n exp(-|d_n - d_t| / sigma_d) (d_n - d_t); a neighbour that is missing or
  // has no value at the pixel adds nothing, a pixel without d_t stays without.
  const auto& t = impl_->net->temporal;
  const float inv_sigma = static_cast<float>(1.0 / t->sigma_d());
  const float tau[2] = {static_cast<float>(t->tau_prev()), static_cast<float>(t->tau_next())};
  const cv::Mat* nb[2] = {&prev, &next};
  cv::Mat out = cur.clone();
  cv::parallel_for_(cv::Range(0, cur.rows), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      float* o = out.ptr<float>(y);
      for (int k = 0; k < 2; ++k) {
        if (nb[k]->empty() || tau[k] == 0.f) continue;
        const float* n = nb[k]->ptr<float>(y);
        const float* c = cur.ptr<float>(y);
        for (int x = 0; x < cur.cols; ++x) {
          if (!std::isfinite(c[x]) || !std::isfinite(n[x])) continue;
          const float diff = n[x] - c[x];
          o[x] += tau[k] * std::exp(-std::abs(diff) * inv_sigma) * diff;
        }
      }
    }
  });
  return out;
}

}  // namespace whvs

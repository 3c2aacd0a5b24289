#include "whvs/train/dataset.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/io/pfm.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#include "whvs/synth/occlusion.h"

namespace whvs::train {
namespace fs = std::filesystem;

namespace {

bool IsRun(const fs::path& p) { return fs::is_directory(p / "gt" / "disparity") && fs::is_directory(p / "rectified"); }

// Calls load(run) for every run under `folders`: a folder that is a run (is_run), or, sorted, its
// subfolders that are (a run still being written, NAME.partial, is not a run yet). Throws naming
// the folder when it is not one (`expected`) or holds no run (`none`).
template <class IsRunFn, class LoadFn>
void ForEachRun(const std::vector<fs::path>& folders, const IsRunFn& is_run, const char* expected, const char* none,
                const LoadFn& load) {
  for (const auto& folder : folders) {
    if (!fs::is_directory(folder)) WHVS_THROW(folder.string(), ": not a folder (expected ", expected, ")");
    if (is_run(folder)) {
      load(folder);
      continue;
    }
    std::vector<fs::path> runs;
    for (const auto& e : fs::directory_iterator(folder))
      if (e.is_directory() && is_run(e.path()) && e.path().extension() != ".partial") runs.push_back(e.path());
    std::sort(runs.begin(), runs.end());
    if (runs.empty()) WHVS_THROW(folder.string(), ": ", none);
    for (const auto& r : runs) load(r);
  }
}

cv::Mat ReadGray(const fs::path& p,
                 const char* needed = "every frame of gt/disparity needs its rectified images and valid mask") {
  if (!fs::exists(p)) WHVS_THROW(p.string(), ": not found (", needed, ")");
  cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
  if (m.empty()) WHVS_THROW(p.string(), ": cannot read the image (expected an 8-bit PNG)");
  return m;
}

std::vector<float> ReadExtrinsics(const fs::path& config) {
  const Eigen::MatrixXd R = ReadOpenCvMatrix(config / "ext_R.xml");
  const Eigen::MatrixXd T = ReadOpenCvMatrix(config / "ext_T.xml");
  if (R.rows() != 3 || R.cols() != 3) WHVS_THROW((config / "ext_R.xml").string(), ": expected a 3x3 matrix");
  if (T.size() != 3) WHVS_THROW((config / "ext_T.xml").string(), ": expected 3 values");
  if (!R.allFinite()) WHVS_THROW((config / "ext_R.xml").string(), ": contains a non-finite value (NaN or Inf)");
  if (!T.allFinite()) WHVS_THROW((config / "ext_T.xml").string(), ": contains a non-finite value (NaN or Inf)");
  std::vector<float> e;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) e.push_back(static_cast<float>(R(i, j)));
  for (int i = 0; i < 3; ++i) e.push_back(static_cast<float>(T(i)));
  return e;
}

// The frame's sea-plane disparity as inference estimates it (sparse matches of the rectified
// pair, stereo/plane_prior.h), so that training sees the plane's real errors; where that finds
// too few matches (small or textureless test frames), the plane fitted to the exact disparity.
DisparityPlane FramePlane(const StereoFrame& f) {
  try {
    return EstimateDisparityPlane(f.left, f.right).plane;
  } catch (const Error&) {
  }
  std::vector<cv::Point3f> pts;
  const int step = std::max(1, int(std::sqrt(double(f.disparity.total()) / 4000)));
  for (int v = 0; v < f.disparity.rows; v += step)
    for (int u = 0; u < f.disparity.cols; u += step)
      if (f.valid.at<uint8_t>(v, u)) pts.emplace_back(float(u), float(v), f.disparity.at<float>(v, u));
  if (pts.size() < 20) return {0, 0, f.disparity_min};
  return FitDisparityPlane(pts).plane;
}

void LoadRun(const fs::path& run, std::vector<StereoFrame>& out) {
  const auto ext = ReadExtrinsics(run / "config");
  std::vector<fs::path> pfms;
  for (const auto& e : fs::directory_iterator(run / "gt" / "disparity"))
    if (e.path().extension() == ".pfm") pfms.push_back(e.path());
  std::sort(pfms.begin(), pfms.end());
  if (pfms.empty())
    WHVS_THROW((run / "gt" / "disparity").string(), ": no .pfm disparity (expected one per frame, as whvs synth writes)");
  for (const auto& pfm : pfms) {
    const std::string stem = pfm.stem().string();
    StereoFrame f;
    f.name = run.filename().string() + "/" + stem;
    f.file = pfm;
    f.left = ReadGray(run / "rectified" / "cam0" / (stem + ".png"));
    f.right = ReadGray(run / "rectified" / "cam1" / (stem + ".png"));
    f.disparity = ReadPfm(pfm);
    f.valid = ReadGray(run / "gt" / "valid" / (stem + ".png"));
    if (f.right.size() != f.left.size() || f.disparity.size() != f.left.size() || f.valid.size() != f.left.size())
      WHVS_THROW(f.name, ": rectified images, disparity and valid mask differ in size");
    if (f.disparity.type() != CV_32FC1) WHVS_THROW(pfm.string(), ": expected a one-channel float PFM");
    f.extrinsics = ext;
    float lo = 1e30f, hi = -1e30f;
    for (int v = 0; v < f.disparity.rows; ++v) {
      const float* d = f.disparity.ptr<float>(v);
      uint8_t* m = f.valid.ptr<uint8_t>(v);
      for (int u = 0; u < f.disparity.cols; ++u) {
        if (!std::isfinite(d[u])) m[u] = 0;
        if (!m[u]) continue;
        lo = std::min(lo, d[u]);
        hi = std::max(hi, d[u]);
      }
    }
    if (hi < lo) WHVS_THROW(pfm.string(), ": no valid disparity");
    f.disparity_min = lo;
    f.disparity_max = hi;
    f.plane = FramePlane(f);
    out.push_back(std::move(f));
  }
}

// Fills sample b of the batch tensors from the crop at (u0, v0) with `shift`. `occ`: null, or
// the two views' occluder masks (crop-sized) painted with fill[0], fill[1].
// The H x W crops of both views as the network sees them before the photometric mapping:
// left at (u0, v0), right warped by `base` (bicubic, edge pixels replicated, as at inference),
// each view's occluders (occ[k] != 0) painted with fill[k], or with `smooth` filled from their
// surroundings.
void CropViews(const StereoFrame& f, int u0, int v0, const DisparityPlane& base, int W, int H, const cv::Mat* occ,
               const uint8_t* fill, bool smooth, cv::Mat views[2]) {
  const cv::Rect window(u0, v0, W, H);
  views[0] = f.left(window).clone();
  views[1] = WarpRightByPlane(f.right, base, window, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  if (!occ) return;
  for (int k = 0; k < 2; ++k) {
    if (smooth) {
      cv::Mat keep;
      cv::compare(occ[k], 0, keep, cv::CMP_EQ);
      views[k] = FillMaskedPixels(views[k], keep);
    } else {
      views[k].setTo(fill[k], occ[k]);
    }
  }
}

void FillSample(const StereoFrame& f, int u0, int v0, const DisparityPlane& base, const CropOptions& o, Batch& batch, int b,
                std::mt19937_64* rng, const cv::Mat* occ = nullptr, const uint8_t* fill = nullptr,
                bool smooth = false) {
  const int H = o.height, W = o.width;
  // [B, 1, H, W] contiguous: sample b starts at b * H * W.
  float* L = batch.left.data_ptr<float>() + static_cast<int64_t>(b) * H * W;
  float* R = batch.right.data_ptr<float>() + static_cast<int64_t>(b) * H * W;
  float* D = batch.disparity.data_ptr<float>() + static_cast<int64_t>(b) * H * W;
  float* V = batch.valid.data_ptr<float>() + static_cast<int64_t>(b) * H * W;
  // Photometric jitter per view: y = gain * x^gamma (x in [0, 1]) + noise.
  float gain[2] = {1, 1}, gam[2] = {1, 1};
  std::normal_distribution<float> noise(0.f, static_cast<float>(o.noise_dn / 255.0));
  if (rng) {
    std::uniform_real_distribution<double> u(-1, 1);
    for (int k = 0; k < 2; ++k) {
      gain[k] = static_cast<float>(1 + o.gain_jitter * u(*rng));
      gam[k] = static_cast<float>(1 + o.gamma_jitter * u(*rng));
    }
  }
  auto map = [&](uint8_t x, int k) {
    float y = gain[k] * std::pow(x / 255.f, gam[k]);
    if (rng && o.noise_dn > 0) y += noise(*rng);
    return std::clamp(y, 0.f, 1.f) * 2.f - 1.f;
  };
  cv::Mat views[2];
  CropViews(f, u0, v0, base, W, H, occ, fill, smooth, views);
  const double scale = 1 / (1 - base.a), top = 2.0 * o.residual_margin;
  for (int y = 0; y < H; ++y) {
    const uint8_t* l = views[0].ptr<uint8_t>(y);
    const uint8_t* r = views[1].ptr<uint8_t>(y);
    const float* d = f.labeled ? f.disparity.ptr<float>(v0 + y) : nullptr;
    const uint8_t* m = f.valid.ptr<uint8_t>(v0 + y);
    for (int x = 0; x < W; ++x) {
      const int64_t i = static_cast<int64_t>(y) * W + x;
      L[i] = map(l[x], 0);
      R[i] = map(r[x], 1);
      if (!f.labeled) {  // no truth: the usable pixels
        V[i] = m[u0 + x] != 0 ? 1.f : 0.f;
        D[i] = 0.f;
        continue;
      }
      const double r = (d[u0 + x] - base.At(u0 + x, v0 + y)) * scale;  // d' (plane_prior.h)
      const bool ok = m[u0 + x] != 0 && r >= 0 && r <= top;
      V[i] = ok ? 1.f : 0.f;
      D[i] = ok ? static_cast<float>(r) : 0.f;
    }
  }
  float* E = batch.extrinsics.data_ptr<float>() + 12 * b;
  for (int i = 0; i < 12; ++i) E[i] = f.extrinsics[i];
  batch.base[b] = base;
}

Batch Allocate(int n, const CropOptions& o) {
  Batch b;
  b.left = torch::zeros({n, 1, o.height, o.width});
  b.right = torch::zeros({n, 1, o.height, o.width});
  b.disparity = torch::zeros({n, 1, o.height, o.width});
  b.valid = torch::zeros({n, 1, o.height, o.width});
  b.extrinsics = torch::zeros({n, 12});
  b.base.assign(n, DisparityPlane{});
  return b;
}

// The valid fraction of a crop (every other row and column).
double CropValid(const StereoFrame& f, int u0, int v0, const CropOptions& o) {
  long n = 0;
  for (int y = 0; y < o.height; y += 2) {
    const uint8_t* m = f.valid.ptr<uint8_t>(v0 + y);
    for (int x = 0; x < o.width; x += 2) n += m[u0 + x] != 0;
  }
  return n / (std::ceil(o.height / 2.0) * std::ceil(o.width / 2.0));
}

// Both views' occluders and grey values of one crop.
void DrawOcclusion(const CropOptions& o, std::mt19937_64& rng, cv::Mat occ[2], uint8_t fill[2]) {
  for (int k = 0; k < 2; ++k) {
    occ[k] = DrawCropOcclusion(o, rng);
    fill[k] = static_cast<uint8_t>(std::uniform_int_distribution<int>(o.occlusion_dn_low, o.occlusion_dn_high)(rng));
  }
}

}  // namespace

void CheckCropFits(const StereoFrame& f, const CropOptions& o) {
  if (f.left.cols < o.width || f.left.rows < o.height)
    WHVS_THROW(f.file.empty() ? f.name : f.file.string(), ": frame ", f.left.cols, "x", f.left.rows,
               " is smaller than the ", o.width, "x", o.height, " crop (--crop ", o.height, " ", o.width, ")");
}

cv::Mat DrawCropOcclusion(const CropOptions& o, std::mt19937_64& rng) {
  const bool localized = std::uniform_int_distribution<int>(0, 1)(rng) == 1;
  const double ratio = std::uniform_real_distribution<double>(0.02, o.occlusion_max_ratio)(rng);
  const uint64_t seed = rng();
  if (!localized)
    return MakeOcclusionMask({o.width, o.height}, {0, 0, o.width, o.height}, "distributed", ratio, seed);
  // Blobs sized by the virtual frame, drawn at half resolution; a random window of it.
  const int vw = std::max(o.occlusion_frame_width, o.width) / 2, vh = std::max(o.occlusion_frame_height, o.height) / 2;
  const cv::Mat half = MakeOcclusionMask({vw, vh}, {0, 0, vw, vh}, "localized", ratio, seed);
  const int cw = (o.width + 1) / 2, ch = (o.height + 1) / 2;
  const int x0 = std::uniform_int_distribution<int>(0, vw - cw)(rng);
  const int y0 = std::uniform_int_distribution<int>(0, vh - ch)(rng);
  cv::Mat up;
  cv::resize(half(cv::Rect(x0, y0, cw, ch)), up, {2 * cw, 2 * ch}, 0, 0, cv::INTER_NEAREST);
  return up(cv::Rect(0, 0, o.width, o.height)).clone();
}

std::vector<StereoFrame> LoadStereoFrames(const std::vector<fs::path>& folders) {
  std::vector<StereoFrame> frames;
  ForEachRun(folders, IsRun, "a whvs synth run or a folder of runs",
             "no whvs synth run with rectified images and gt/disparity found (render one with whvs synth, or "
             "scripts/make-training-data.py)",
             [&](const fs::path& run) { LoadRun(run, frames); });
  if (frames.empty()) WHVS_THROW("no training frames found");
  return frames;
}

namespace {

bool IsReconstructRun(const fs::path& p) {
  return fs::is_directory(p / "rectified" / "left") && fs::is_directory(p / "rectified" / "right");
}

void LoadUnlabeledRun(const fs::path& run, std::vector<StereoFrame>& out) {
  const auto ext = ReadExtrinsics(run / "config");
  std::vector<fs::path> lefts;
  for (const auto& e : fs::directory_iterator(run / "rectified" / "left"))
    if (e.path().extension() == ".png") lefts.push_back(e.path());
  std::sort(lefts.begin(), lefts.end());
  if (lefts.empty())
    WHVS_THROW((run / "rectified" / "left").string(),
               ": no .png image (expected the rectified pairs of whvs reconstruct --write-rectified)");
  for (const auto& lp : lefts) {
    const std::string file = lp.filename().string();
    StereoFrame f;
    f.labeled = false;
    f.name = run.filename().string() + "/" + lp.stem().string();
    f.file = lp;
    f.left = ReadGray(lp);
    f.right = ReadGray(run / "rectified" / "right" / file, "every rectified/left image needs its rectified/right view");
    if (f.right.size() != f.left.size())
      WHVS_THROW((run / "rectified" / "right" / file).string(), ": ", f.right.cols, "x", f.right.rows,
                 " differs from its left view's ", f.left.cols, "x", f.left.rows);
    cv::compare(f.left, 0, f.valid, cv::CMP_GT);
    const fs::path mask = run / "rectified" / "mask" / file;
    if (fs::exists(mask)) {
      const cv::Mat m = ReadGray(mask);
      if (m.size() != f.left.size())
        WHVS_THROW(mask.string(), ": ", m.cols, "x", m.rows, " differs from the rectified views' ", f.left.cols, "x",
                   f.left.rows);
      f.valid &= m;
    }
    f.extrinsics = ext;
    f.run = run.string();
    const std::string stem = lp.stem().string();
    if (!stem.empty() && stem.size() < 18 && std::all_of(stem.begin(), stem.end(), ::isdigit)) f.index = std::stol(stem);
    try {
      f.plane = EstimateDisparityPlane(f.left, f.right).plane;
    } catch (const Error& e) {
      WHVS_THROW(lp.string(), ": the sea-plane disparity cannot be estimated from this pair (", e.what(), ")");
    }
    out.push_back(std::move(f));
  }
}

}  // namespace

std::vector<StereoFrame> LoadUnlabeledFrames(const std::vector<fs::path>& folders) {
  std::vector<StereoFrame> frames;
  ForEachRun(folders, IsReconstructRun, "a whvs reconstruct --write-rectified run or a folder of them",
             "no rectified pairs found (expected rectified/left and rectified/right, as whvs reconstruct "
             "--write-rectified writes, in it or in its subfolders)",
             [&](const fs::path& run) { LoadUnlabeledRun(run, frames); });
  if (frames.empty()) WHVS_THROW("no unlabeled frames found");
  return frames;
}

torch::Tensor ImageToTensor(const cv::Mat& gray8) {
  if (gray8.type() != CV_8UC1) WHVS_THROW("ImageToTensor: expected an 8-bit one-channel image");
  cv::Mat c = gray8.isContinuous() ? gray8 : gray8.clone();
  auto t = torch::from_blob(c.data, {1, 1, c.rows, c.cols}, torch::kUInt8).to(torch::kFloat32);
  return t.div_(127.5).sub_(1.0);
}

Batch SampleBatch(const std::vector<StereoFrame>& frames, int n, const CropOptions& o, std::mt19937_64& rng) {
  Batch batch = Allocate(n, o);
  for (int b = 0; b < n; ++b) {
    for (int attempt = 0;; ++attempt) {
      const StereoFrame& f = frames[std::uniform_int_distribution<size_t>(0, frames.size() - 1)(rng)];
      CheckCropFits(f, o);
      const int u0 = std::uniform_int_distribution<int>(0, f.left.cols - o.width)(rng);
      const int v0 = std::uniform_int_distribution<int>(0, f.left.rows - o.height)(rng);
      const double valid = CropValid(f, u0, v0, o);
      if (valid < o.min_valid && attempt < 100) continue;
      if (valid <= 0) {
        if (attempt >= 10000)
          WHVS_THROW("no ", o.width, "x", o.height, " crop with valid pixels found in ", attempt,
                     " draws from the training frames (the first: ", frames[0].file.string(),
                     "): their gt/valid masks are (nearly) empty");
        continue;
      }
      DisparityPlane base = f.plane;  // the sea plane less the margin, its offset jittered
      base.c += std::uniform_real_distribution<double>(-o.plane_jitter, o.plane_jitter)(rng) - o.residual_margin;
      // (drawn only when enabled, so that runs without it keep their random sequence)
      const bool occluded =
          o.occlusion_probability > 0 && std::uniform_real_distribution<double>(0, 1)(rng) < o.occlusion_probability;
      cv::Mat occ[2];
      uint8_t fill[2];
      if (occluded) DrawOcclusion(o, rng, occ, fill);
      // (drawn only when enabled, as above)
      const bool smooth = occluded && o.occlusion_fill_probability > 0 &&
                          std::uniform_real_distribution<double>(0, 1)(rng) < o.occlusion_fill_probability;
      FillSample(f, u0, v0, base, o, batch, b, &rng, occluded ? occ : nullptr, fill, smooth);
      break;
    }
  }
  return batch;
}

std::vector<int> TemporalCentres(const std::vector<StereoFrame>& frames) {
  std::vector<int> centres;
  auto follows = [&](size_t a, size_t b) {
    return frames[a].run == frames[b].run && frames[a].index >= 0 && frames[b].index == frames[a].index + 1 &&
           frames[a].left.size() == frames[b].left.size();
  };
  for (size_t k = 1; k + 1 < frames.size(); ++k)
    if (!frames[k].labeled && follows(k - 1, k) && follows(k, k + 1)) centres.push_back(int(k));
  return centres;
}

std::array<Batch, 3> SampleTemporalTriplets(const std::vector<StereoFrame>& frames, const std::vector<int>& centres,
                                            int n, const CropOptions& o, std::mt19937_64& rng) {
  WHVS_CHECK(!centres.empty(), "temporal term: no three frames in a row in the unlabeled runs");
  std::array<Batch, 3> out{Allocate(n, o), Allocate(n, o), Allocate(n, o)};
  for (int b = 0; b < n; ++b) {
    for (int attempt = 0;; ++attempt) {
      const int c = centres[std::uniform_int_distribution<size_t>(0, centres.size() - 1)(rng)];
      const StereoFrame& f = frames[c];
      CheckCropFits(f, o);
      const int u0 = std::uniform_int_distribution<int>(0, f.left.cols - o.width)(rng);
      const int v0 = std::uniform_int_distribution<int>(0, f.left.rows - o.height)(rng);
      double valid = 1;
      for (int k = -1; k <= 1; ++k) valid = std::min(valid, CropValid(frames[c + k], u0, v0, o));
      if (valid < o.min_valid && attempt < 100) continue;
      if (valid <= 0) {
        if (attempt >= 10000) WHVS_THROW("temporal term: no crop with usable pixels in all three frames around ", f.name);
        continue;
      }
      DisparityPlane base = f.plane;
      base.c += std::uniform_real_distribution<double>(-o.plane_jitter, o.plane_jitter)(rng) - o.residual_margin;
      for (int k = 0; k < 3; ++k) FillSample(frames[c - 1 + k], u0, v0, base, o, out[k], b, nullptr);
      break;
    }
  }
  return out;
}

Batch FixedCrop(const StereoFrame& f, int u0, int v0, const DisparityPlane& base, const CropOptions& o, int64_t occlusion_seed,
                bool smooth) {
  if (u0 < 0 || v0 < 0 || u0 + o.width > f.left.cols || v0 + o.height > f.left.rows)
    WHVS_THROW(f.name, ": crop ", o.width, "x", o.height, " at (", u0, ", ", v0, ") outside the image");
  Batch batch = Allocate(1, o);
  cv::Mat occ[2];
  uint8_t fill[2];
  if (occlusion_seed >= 0) {
    std::mt19937_64 rng(static_cast<uint64_t>(occlusion_seed));
    DrawOcclusion(o, rng, occ, fill);
  }
  FillSample(f, u0, v0, base, o, batch, 0, nullptr, occlusion_seed >= 0 ? occ : nullptr, fill, smooth);
  return batch;
}

std::vector<Batch> ValidationCrops(const std::vector<StereoFrame>& frames, int per_frame, const CropOptions& o,
                                   bool occluded) {
  std::vector<Batch> out;
  for (const auto& f : frames) {
    CheckCropFits(f, o);
    const int nu = std::max(1, f.left.cols / o.width), nv = std::max(1, f.left.rows / o.height);
    int made = 0;
    // Crops on a regular grid, visited in a fixed scattered order, first `per_frame` that are valid enough.
    for (int k = 0; k < nu * nv && made < per_frame; ++k) {
      const int idx = (k * 7919) % (nu * nv);
      const int u0 = (idx % nu) * (f.left.cols - o.width) / std::max(1, nu - 1);
      const int v0 = (idx / nu) * (f.left.rows - o.height) / std::max(1, nv - 1);
      const double valid = CropValid(f, u0, v0, o);
      if (valid < o.min_valid) continue;
      const DisparityPlane base{f.plane.a, f.plane.b, f.plane.c - o.residual_margin};
      out.push_back(FixedCrop(f, u0, v0, base, o, occluded ? 1000 + static_cast<int64_t>(out.size()) : -1));
      ++made;
    }
  }
  if (out.empty())
    WHVS_THROW("validation: no ", o.width, "x", o.height, " crop of the ", frames.size(), " frames (the first: ",
               frames.empty() ? std::string("none") : frames[0].file.string(), ") has ", 100 * o.min_valid,
               "% valid pixels or more");
  return out;
}

}  // namespace whvs::train

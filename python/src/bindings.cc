// whvs._whvs: the Python bindings of WHVS (pybind11). Thin wrappers over the C++ API of
// src/whvs/*: calibration and sequences, disparity on numpy arrays, the frame pipeline
// (RunReconstruct), spectral analysis (waves/ + RunSpectrum) and velocities (hydro/ +
// RunVelocity). Conventions:
//  - images are 2-D uint8 numpy arrays (rows, columns); disparities float32, NaN = invalid;
//  - records eta(t, y, x) are 3-D float arrays (float32 internally), NaN = no data;
//  - options are keyword arguments named like the C++ option fields (see the docstrings);
//  - the GIL is released around every computation;
//  - whvs::Error arrives as whvs.Error (a subclass of RuntimeError and ValueError) with its
//    message; other C++ exceptions as pybind11 translates them (RuntimeError, ValueError, ...).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "whvs/camera/rectification.h"
#include "whvs/camera/wass_calibration.h"
#include "whvs/core/error.h"
#include "whvs/core/logging.h"
#include "whvs/core/options.h"
#include "whvs/core/version.h"
#include "whvs/hydro/derivatives.h"
#include "whvs/hydro/potential_solver.h"
#include "whvs/hydro/surface_velocity.h"
#include "whvs/io/image.h"
#include "whvs/io/pfm.h"
#include "whvs/io/sequence.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/reconstruct_options.h"
#include "whvs/pipeline/spectrum.h"
#include "whvs/pipeline/spectrum_options.h"
#include "whvs/pipeline/velocity.h"
#include "whvs/pipeline/velocity_options.h"
#include "whvs/stereo/disparity_estimator.h"
#include "whvs/stereo/disparity_method.h"
#include "whvs/stereo/photometric.h"
#include "whvs/stereo/plane_prior.h"
#include "whvs/stereo/rectified_pair.h"
#include "whvs/waves/psd.h"
#include "whvs/waves/spectrum3d.h"
#include "whvs/waves/wave_parameters.h"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace whvs {
namespace {

// ---- conversions ---------------------------------------------------------------------------

// nlohmann::json -> Python object (via the json module: exact for every JSON value).
py::object ToPython(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
}

template <typename Matrix>
py::array_t<double> ToNumpy(const Matrix& m) {
  py::array_t<double> a({py::ssize_t(m.rows()), py::ssize_t(m.cols())});
  auto r = a.mutable_unchecked<2>();
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) r(i, j) = m(i, j);
  return a;
}

std::string Describe(const py::array& a) {
  std::ostringstream os;
  os << py::str(a.dtype()).cast<std::string>() << " array of shape (";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) os << (i ? ", " : "") << a.shape(i);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

// A 2-D uint8 numpy array -> cv::Mat (a copy: the GIL is released while it is used).
cv::Mat ImageFromNumpy(const py::array& a, const std::string& what) {
  WHVS_CHECK(a.ndim() == 2 && a.dtype().is(py::dtype::of<uint8_t>()), what,
             ": expected a 2-D uint8 array (a grayscale image), got a ", Describe(a));
  auto c = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
  cv::Mat m(int(a.shape(0)), int(a.shape(1)), CV_8UC1);
  std::memcpy(m.data, c.data(), size_t(m.total()));
  return m;
}

py::array ImageToNumpy(const cv::Mat& m) {
  if (m.type() == CV_8UC1) {
    py::array_t<uint8_t> a({py::ssize_t(m.rows), py::ssize_t(m.cols)});
    for (int r = 0; r < m.rows; ++r) std::memcpy(a.mutable_data(r, 0), m.ptr(r), size_t(m.cols));
    return std::move(a);
  }
  WHVS_CHECK(m.type() == CV_32FC1, "internal: unexpected image type ", m.type());
  py::array_t<float> a({py::ssize_t(m.rows), py::ssize_t(m.cols)});
  for (int r = 0; r < m.rows; ++r) std::memcpy(a.mutable_data(r, 0), m.ptr(r), size_t(m.cols) * 4);
  return std::move(a);
}

std::vector<double> VectorFromNumpy(const py::array& a, const std::string& what) {
  WHVS_CHECK(a.ndim() == 1, what, ": expected a 1-D array, got a ", Describe(a));
  auto c = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  WHVS_CHECK(c, what, ": expected numbers, got a ", Describe(a));
  return std::vector<double>(c.data(), c.data() + c.size());
}

py::array_t<double> ToNumpy(const std::vector<double>& v) {
  py::array_t<double> a(py::ssize_t(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// (nt, ny, nx) float array -> GridRecord.
GridRecord RecordFromNumpy(const py::array& a, double dt, double dx, double dy, const std::string& what) {
  WHVS_CHECK(a.ndim() == 3, what, ": expected a 3-D array (time, y, x), got a ", Describe(a));
  WHVS_CHECK(dt > 0 && dx > 0 && dy > 0 && std::isfinite(dt) && std::isfinite(dx) && std::isfinite(dy), what,
             ": expected positive spacings, got dt=", dt, " s, dx=", dx, " m, dy=", dy, " m");
  auto c = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  WHVS_CHECK(c, what, ": expected numbers, got a ", Describe(a));
  GridRecord r(int(a.shape(0)), int(a.shape(1)), int(a.shape(2)), dt, dx, dy);
  std::copy(c.data(), c.data() + c.size(), r.data.begin());
  return r;
}

py::array_t<float> ToNumpy(const GridRecord& r) {
  py::array_t<float> a({py::ssize_t(r.nt), py::ssize_t(r.ny), py::ssize_t(r.nx)});
  std::copy(r.data.begin(), r.data.end(), a.mutable_data());
  return a;
}

// ---- keyword arguments ---------------------------------------------------------------------

// Pops the keyword arguments a function knows, and rejects the rest with the list of known ones.
class Kwargs {
 public:
  Kwargs(const py::kwargs& kw, std::string who) : who_(std::move(who)) {
    for (auto item : kw) values_[py::str(item.first).cast<std::string>()] = py::reinterpret_borrow<py::object>(item.second);
  }
  template <typename T>
  void Get(const std::string& name, T* value) {
    known_.insert(name);
    auto it = values_.find(name);
    if (it == values_.end() || it->second.is_none()) return;
    try {
      *value = it->second.cast<T>();
    } catch (const py::cast_error&) {
      WHVS_THROW(who_, ": keyword ", name, " has the wrong type (", py::str(py::type::of(it->second)).cast<std::string>(),
                 ")");
    }
  }
  bool Has(const std::string& name) {
    known_.insert(name);
    auto it = values_.find(name);
    return it != values_.end() && !it->second.is_none();
  }
  py::object Raw(const std::string& name) {
    known_.insert(name);
    return values_.at(name);
  }
  const std::string& who() const { return who_; }
  // Throws when a keyword was not consumed.
  void Finish() const {
    for (const auto& [name, value] : values_) {
      if (known_.count(name)) continue;
      std::string list;
      for (const auto& k : known_) list += (list.empty() ? "" : ", ") + k;
      WHVS_THROW(who_, ": unknown keyword argument '", name, "' (known: ", list, ")");
    }
  }

 private:
  std::string who_;
  std::map<std::string, py::object> values_;
  std::set<std::string> known_;
};

// The options of an option table (core/options.h) as keywords, each by its key: plain values
// cast to the field's type, lists checked for their size. Test hooks (hidden options) are no
// keywords.
template <class T>
void ApplyKwargs(Kwargs& k, const OptionTable<T>& table, T& target) {
  for (const Option<T>& o : table.options()) {
    if (o.info.hidden) continue;
    const std::string& key = o.info.key;
    if (!o.is_list()) {
      std::visit([&](auto* p) { k.Get(key, p); }, o.ref(target));
      continue;
    }
    if (!k.Has(key)) continue;
    std::vector<double> v;
    k.Get(key, &v);
    WHVS_CHECK(o.list_size <= 0 || v.size() == size_t(o.list_size), k.who(), ": keyword ", key, ": expected ",
               o.list_size, " values, got ", v.size());
    o.set_list(target, v);
  }
}

// ---- calibration and sequences -------------------------------------------------------------

py::dict CameraDict(const Camera& c, bool size_known) {
  py::dict d;
  d["K"] = ToNumpy(c.K);
  py::array_t<double> dist(5);
  for (int i = 0; i < 5; ++i) dist.mutable_data()[i] = c.dist[i];
  d["dist"] = dist;
  d["width"] = size_known ? py::object(py::int_(c.width)) : py::object(py::none());
  d["height"] = size_known ? py::object(py::int_(c.height)) : py::object(py::none());
  return d;
}

py::dict ReadCalibration(const fs::path& config_dir, std::optional<int> width, std::optional<int> height,
                         std::optional<fs::path> image) {
  int w = width.value_or(0), h = height.value_or(0);
  if (image) {
    const cv::Mat im = ReadGrayImage(*image);
    w = im.cols, h = im.rows;
  }
  const bool size_known = w > 0 && h > 0;
  WHVS_CHECK(size_known || (!width && !height), config_dir.string(),
             ": give both width and height (positive), or an image");
  bool has_ext = false;
  const StereoRig rig = ReadWassCalibration(config_dir, size_known ? w : 1, size_known ? h : 1, &has_ext);
  py::dict d;
  d["config_dir"] = config_dir.string();
  d["cam0"] = CameraDict(rig.cam0, size_known);
  d["cam1"] = CameraDict(rig.cam1, size_known);
  d["has_extrinsics"] = has_ext;
  if (has_ext) {
    d["R"] = ToNumpy(rig.cam1_from_cam0.R);
    py::array_t<double> t(3);
    for (int i = 0; i < 3; ++i) t.mutable_data()[i] = rig.cam1_from_cam0.t[i];
    d["T"] = t;
    d["baseline"] = rig.Baseline();
  } else {
    d["R"] = py::none();
    d["T"] = py::none();
    d["baseline"] = py::none();
  }
  if (has_ext && size_known) {
    const Rectification r = ComputeRectification(rig);
    py::dict rd;
    rd["Kr"] = ToNumpy(r.Kr);
    rd["cam0_is_left"] = r.cam0_is_left;
    rd["baseline"] = r.baseline;
    d["rectification"] = rd;
  }
  return d;
}

// A sequence opened once; frames listed, pairs read (raw or rectified) as numpy.
class PySequence {
 public:
  PySequence(const fs::path& root, const py::kwargs& kwargs) {
    SequenceOptions o;
    Kwargs k(kwargs, "Sequence");
    k.Get("fps", &o.fps);
    k.Get("first", &o.first);
    k.Get("count", &o.count);
    k.Get("step", &o.step);
    k.Get("config_dir", &o.config_dir);
    k.Get("timestamp_unit", &o.timestamp_unit);
    k.Get("max_skew", &o.max_skew);
    k.Finish();
    seq_ = OpenStereoSequence(root, o);
  }
  int size() const { return int(seq_.frames.size()); }
  py::list frames() const {
    py::list l;
    for (const StereoFrame& f : seq_.frames) {
      py::dict d;
      d["index"] = f.index;
      d["time"] = f.time;
      d["cam0"] = f.cam0.string();
      d["cam1"] = f.cam1.string();
      d["has_timestamp"] = f.has_timestamp;
      d["source_index"] = f.source_index;
      d["frame_number"] = f.frame_number;
      l.append(d);
    }
    return l;
  }
  const StereoFrame& Frame(int i) const {
    const int n = size();
    if (i < 0) i += n;
    if (i < 0 || i >= n) throw py::index_error("frame " + std::to_string(i) + " out of range (" + std::to_string(n) + " frames)");
    return seq_.frames[size_t(i)];
  }
  py::tuple ReadPair(int i, bool rectified) {
    const StereoFrame f = Frame(i);
    cv::Mat a, b;
    {
      py::gil_scoped_release release;
      a = ReadGrayImage(f.cam0);
      b = ReadGrayImage(f.cam1);
      WHVS_CHECK(a.size() == b.size(), f.cam1.string(), ": size ", b.cols, "x", b.rows, " differs from cam0's ", a.cols,
                 "x", a.rows, " (", f.cam0.string(), ")");
      if (rectified) {
        if (!rect_ || rect_->width != a.cols || rect_->height != a.rows) {
          bool has_ext = false;
          const StereoRig rig = ReadWassCalibration(seq_.config_dir, a.cols, a.rows, &has_ext);
          WHVS_CHECK(has_ext, seq_.config_dir.string(),
                     ": no ext_R.xml/ext_T.xml, so the pair cannot be rectified here (whvs reconstruct "
                     "self-calibrates and writes OUT/config; open the sequence with config_dir=OUT/config)");
          rect_ = std::make_unique<Rectification>(ComputeRectification(rig));
        }
        cv::Mat left, right;
        RectifyPair(*rect_, a, b, &left, &right);
        a = left, b = right;
      }
    }
    return py::make_tuple(ImageToNumpy(a), ImageToNumpy(b));
  }
  std::string root() const { return seq_.root.string(); }
  std::string config_dir() const { return seq_.config_dir.string(); }
  std::string layout() const { return seq_.layout; }
  std::string timestamp_unit() const { return seq_.timestamp_unit; }
  bool cam0_is_left() const { return rect_ ? rect_->cam0_is_left : true; }

 private:
  StereoSequence seq_;
  std::unique_ptr<Rectification> rect_;
};

// ---- disparity -----------------------------------------------------------------------------

py::array Disparity(const py::array& left, const py::array& right, const py::kwargs& kwargs) {
  DisparityOptions o;
  o.num_disparities = 64;
  Kwargs k(kwargs, "disparity");
  ApplyKwargs(k, DisparityOptionTable(), o);  // every method's options of this build
  k.Get("threads", &o.threads);
  std::vector<double> plane;
  k.Get("plane", &plane);
  cv::Mat masks[2];
  const char* mask_names[2] = {"mask_left", "mask_right"};
  for (int i = 0; i < 2; ++i)
    if (k.Has(mask_names[i]))
      masks[i] = ImageFromNumpy(k.Raw(mask_names[i]).cast<py::array>(), std::string("disparity: ") + mask_names[i]).clone();
  bool mask_fill = false;
  MaskFillOptions fill;
  k.Get("mask_fill", &mask_fill);
  k.Get("mask_paint_radius", &fill.paint_radius);
  k.Get("mask_paint_dn", &fill.paint_dn);
  k.Get("mask_cross_fill", &fill.cross);
  std::vector<int> region;
  k.Get("region", &region);
  k.Finish();
  WHVS_CHECK(region.empty() || (region.size() == 4 && region[2] > region[0] && region[3] > region[1]),
             "disparity: keyword region: expected (u0, v0, u1, v1) px with u1 > u0, v1 > v0");
  if (!region.empty()) o.roi = cv::Rect(region[0], region[1], region[2] - region[0], region[3] - region[1]);
  WHVS_CHECK(plane.empty() || plane.size() == 3, "disparity: keyword plane: expected (a, b, c) of d = a u + b v + c, got ",
             plane.size(), " values");
  cv::Mat l = ImageFromNumpy(left, "disparity: left"), r = ImageFromNumpy(right, "disparity: right");
  cv::Mat d;
  {
    py::gil_scoped_release release;
    o.Check();
    CheckStereoPair(l, r, "disparity");
    for (int i = 0; i < 2; ++i)
      WHVS_CHECK(masks[i].empty() || masks[i].size() == l.size(), "disparity: keyword ", mask_names[i],
                 ": expected the images' shape ", l.rows, " x ", l.cols, ", got ", masks[i].rows, " x ", masks[i].cols);
    DisparityPlane g;
    if (!plane.empty()) g.a = plane[0], g.b = plane[1], g.c = plane[2];
    WHVS_CHECK(!fill.cross || !plane.empty(), "disparity: keyword mask_cross_fill: needs plane=(a, b, c)");
    if (mask_fill) {  // as whvs reconstruct --mask-fill (--mask-cross-fill: through `plane`)
      l = l.clone(), r = r.clone();
      PrepareMaskedPair(&l, &r, masks[0], masks[1], fill, plane.empty() ? nullptr : &g);
    }
    auto est = DisparityEstimator::Create(o);
    est->SetMasks(masks[0], masks[1]);
    if (!plane.empty()) est->SetDisparityGuess(g);
    d = est->Compute(l, r);
  }
  return ImageToNumpy(d);
}

py::dict DisparityRangeOf(const py::array& left, const py::array& right, double margin) {
  const cv::Mat l = ImageFromNumpy(left, "disparity_range: left"), r = ImageFromNumpy(right, "disparity_range: right");
  DisparityRange dr;
  {
    py::gil_scoped_release release;
    CheckStereoPair(l, r, "disparity_range");
    dr = EstimateDisparityRange(l, r, margin);
  }
  py::dict d;
  d["min_disparity"] = dr.min_disparity;
  d["num_disparities"] = dr.num_disparities;
  d["matches"] = dr.matches;
  d["low"] = dr.low;
  d["high"] = dr.high;
  py::array_t<float> sparse({py::ssize_t(dr.sparse.size()), py::ssize_t(3)});
  for (size_t i = 0; i < dr.sparse.size(); ++i) {
    sparse.mutable_at(i, 0) = dr.sparse[i].x, sparse.mutable_at(i, 1) = dr.sparse[i].y,
    sparse.mutable_at(i, 2) = dr.sparse[i].z;
  }
  d["sparse"] = sparse;
  return d;
}

// ---- pipeline ------------------------------------------------------------------------------

py::object Reconstruct(const fs::path& input, const fs::path& out, const py::kwargs& kwargs) {
  ReconstructOptions o;
  Kwargs k(kwargs, "reconstruct");
  ApplyKwargs(k, ReconstructOptionTable(), o);
  o.input = input;
  o.out = out;
  bool quiet = true;
  k.Get("quiet", &quiet);
  k.Finish();
  {
    py::gil_scoped_release release;
    const LogLevel level = GetLogLevel();
    if (quiet) SetLogLevel(LogLevel::kWarning);
    try {
      RunReconstruct(o);
    } catch (...) {
      SetLogLevel(level);
      throw;
    }
    SetLogLevel(level);
  }
  return ToPython(ReadJson(o.out / "summary.json"));
}

// ---- spectra -------------------------------------------------------------------------------

py::dict PsdDict(const Psd& p) {
  py::dict d;
  d["f"] = ToNumpy(p.f);
  d["S"] = ToNumpy(p.S);
  d["segments"] = p.segments;
  d["df"] = p.df;
  d["dof"] = p.dof;
  return d;
}

py::dict WelchPsdOf(const py::array& x, double fs, int segment, bool detrend, double confidence) {
  const std::vector<double> v = VectorFromNumpy(x, "welch_psd: x");
  WHVS_CHECK(fs > 0 && std::isfinite(fs), "welch_psd: fs: expected a positive sampling rate, got ", fs);
  WHVS_CHECK(confidence > 0 && confidence < 1, "welch_psd: confidence: expected a level in (0, 1), got ", confidence);
  Psd p;
  ConfidenceFactors c;
  {
    py::gil_scoped_release release;
    WelchOptions o;
    o.segment_length = segment;
    o.detrend = detrend;
    o.Check(int(v.size()));
    for (double e : v) WHVS_CHECK(std::isfinite(e), "welch_psd: x holds a non-finite value (fill gaps first)");
    p = WelchPsd(v, fs, o);
    c = SpectralConfidence(p.dof, confidence);
  }
  py::dict d = PsdDict(p);
  d["ci_lo"] = c.lo;
  d["ci_hi"] = c.hi;
  return d;
}

Psd PsdFromArrays(const py::array& f, const py::array& S, const std::string& who) {
  Psd p;
  p.f = VectorFromNumpy(f, who + ": f");
  p.S = VectorFromNumpy(S, who + ": S");
  WHVS_CHECK(p.f.size() == p.S.size() && p.f.size() >= 3, who, ": f and S must have the same length (>= 3), got ",
             p.f.size(), " and ", p.S.size());
  p.df = p.f[1] - p.f[0];
  WHVS_CHECK(p.df > 0, who, ": f must increase evenly from 0");
  for (size_t i = 1; i < p.f.size(); ++i)
    WHVS_CHECK(std::abs(p.f[i] - p.f[i - 1] - p.df) <= 1e-6 * p.df + 1e-12, who, ": f must be evenly spaced (bin ", i, ")");
  return p;
}

py::dict FitDict(const PowerLawFit& f) {
  py::dict d;
  d["f_lo"] = f.f_lo;
  d["f_hi"] = f.f_hi;
  d["bins"] = f.bins;
  d["exponent"] = f.exponent;
  d["amplitude"] = f.amplitude;
  d["r2"] = f.r2;
  d["status"] = f.status;
  return d;
}

py::dict WaveParametersOf(const py::array& f, const py::array& S, std::optional<double> fs) {
  const Psd p = PsdFromArrays(f, S, "wave_parameters");
  const double rate = fs.value_or(2 * p.f.back());
  WaveParameters w;
  {
    py::gil_scoped_release release;
    w = ComputeWaveParameters(p, rate);
  }
  py::dict d;
  d["hm0"] = w.hm0;
  d["fp"] = w.fp;
  d["tp"] = w.tp;
  d["fp_weighted"] = w.fp_weighted;
  d["tm01"] = w.tm01;
  d["tm02"] = w.tm02;
  d["tm_10"] = w.tm_10;
  d["m0"] = w.m0;
  d["m1"] = w.m1;
  d["m2"] = w.m2;
  d["m_1"] = w.m_1;
  d["equilibrium"] = FitDict(w.equilibrium);
  d["saturation"] = FitDict(w.saturation);
  return d;
}

py::dict FitPowerLawOf(const py::array& f, const py::array& S, double f_lo, double f_hi, int min_bins) {
  const Psd p = PsdFromArrays(f, S, "fit_power_law");
  PowerLawFit r;
  {
    py::gil_scoped_release release;
    r = FitPowerLaw(p, f_lo, f_hi, min_bins);
  }
  return FitDict(r);
}

py::dict DirectionalSpectrum(const py::array& eta, double dt, double dx, double dy, const py::kwargs& kwargs) {
  Spectrum3dOptions o;
  Kwargs k(kwargs, "directional_spectrum");
  k.Get("theta_bins", &o.theta_bins);
  k.Get("depth", &o.depth);
  k.Get("min_valid_fraction", &o.min_valid_fraction);
  k.Get("shell_halfwidth", &o.shell_halfwidth);
  double band_lo = 0.7, band_hi = 1.5;
  k.Get("peak_band_lo", &band_lo);
  k.Get("peak_band_hi", &band_hi);
  k.Finish();
  const GridRecord r = RecordFromNumpy(eta, dt, dx, dy, "directional_spectrum: eta");
  EtaVolume v;
  v.source = "numpy array";
  v.nt = r.nt, v.ny = r.ny, v.nx = r.nx, v.dt = dt, v.dx = dx, v.dy = dy;
  for (int i = 0; i < r.nt; ++i) v.t.push_back(i * dt);
  for (int i = 0; i < r.nx; ++i) v.x.push_back(i * dx);
  for (int i = 0; i < r.ny; ++i) v.y.push_back(i * dy);
  v.eta = r.data;
  Spectrum3d s;
  DirectionalStats peak, all;
  double fp = 0;
  {
    py::gil_scoped_release release;
    o.Check();
    s = WavenumberFrequencySpectrum(v, o);
    // The peak of the shell spectrum (the wave frequencies, not the noise off the shell).
    size_t ip = 1;
    for (size_t i = 1; i < s.S_f_shell.size(); ++i)
      if (s.S_f_shell[i] > s.S_f_shell[ip]) ip = i;
    fp = s.f.size() > 1 ? s.f[ip] : 0;
    peak = ComputeDirectionalStats(s, band_lo * fp, band_hi * fp);
    all = ComputeDirectionalStats(s, s.f.size() > 1 ? s.f[1] : 0, s.f.empty() ? 0 : s.f.back());
  }
  py::dict d;
  d["f"] = ToNumpy(s.f);
  d["theta"] = ToNumpy(s.theta);
  py::array_t<double> stf({py::ssize_t(s.theta.size()), py::ssize_t(s.f.size())});
  std::copy(s.S_theta_f.begin(), s.S_theta_f.end(), stf.mutable_data());
  d["S_theta_f"] = stf;
  d["S_f"] = ToNumpy(s.S_f);
  d["S_f_shell"] = ToNumpy(s.S_f_shell);
  d["variance"] = s.variance;
  d["total"] = s.total;
  d["box"] = py::make_tuple(s.box.ix0, s.box.ix1, s.box.iy0, s.box.iy1);
  auto stats = [](const DirectionalStats& st) {
    py::dict e;
    e["f_lo"] = st.f_lo;
    e["f_hi"] = st.f_hi;
    e["energy"] = st.energy;
    e["mean_direction_deg"] = st.mean_direction * 180 / M_PI;
    e["peak_direction_deg"] = st.peak_direction * 180 / M_PI;
    e["spread_deg"] = st.spread * 180 / M_PI;
    return e;
  };
  d["fp_shell"] = fp;
  d["peak_band"] = stats(peak);
  d["all"] = stats(all);
  return d;
}

py::object Spectrum(const fs::path& eta, const fs::path& out, const py::kwargs& kwargs) {
  SpectrumOptions o;
  Kwargs k(kwargs, "spectrum");
  ApplyKwargs(k, SpectrumOptionTable(), o);
  k.Finish();
  o.eta = eta;
  o.out = out;
  nlohmann::json r;
  {
    py::gil_scoped_release release;
    r = RunSpectrum(o);
  }
  return ToPython(r);
}

// ---- velocity ------------------------------------------------------------------------------

SurfaceVelocityOptions SurfaceOptions(Kwargs& k) {
  SurfaceVelocityOptions o;
  std::string scheme = "spectral", td, sd;
  k.Get("scheme", &scheme);
  k.Get("time_derivative", &td);
  k.Get("space_derivative", &sd);
  o.SetScheme(scheme);
  if (!td.empty()) o.time_derivative = ParseTimeDerivative(td, "time_derivative");
  if (!sd.empty()) o.space_derivative = ParseSpaceDerivative(sd, "space_derivative");
  bool linear = false;
  k.Get("linear", &linear);
  o.nonlinear = !linear;
  k.Get("cutoff_hz", &o.cutoff_hz);
  k.Get("g", &o.g);
  return o;
}

py::dict SurfaceDict(const SurfaceVelocity& s) {
  py::dict d;
  d["ux"] = ToNumpy(s.ux);
  d["uy"] = ToNumpy(s.uy);
  d["uz"] = ToNumpy(s.uz);
  d["cutoff_hz"] = s.cutoff_hz;
  d["peak_hz"] = s.peak_hz;
  return d;
}

py::dict SurfaceVelocityOf(const py::array& eta, double dt, double dx, double dy, const py::kwargs& kwargs) {
  Kwargs k(kwargs, "surface_velocity");
  const SurfaceVelocityOptions o = SurfaceOptions(k);
  k.Finish();
  const GridRecord r = RecordFromNumpy(eta, dt, dx, dy, "surface_velocity: eta");
  SurfaceVelocity s;
  {
    py::gil_scoped_release release;
    o.Check();
    s = ComputeSurfaceVelocity(r, o);
  }
  return SurfaceDict(s);
}

py::dict SubsurfaceVelocityOf(const py::array& eta, double dt, double dx, double dy, const std::vector<double>& depths,
                              const py::kwargs& kwargs) {
  Kwargs k(kwargs, "subsurface_velocity");
  const SurfaceVelocityOptions so = SurfaceOptions(k);
  PotentialSolverOptions po;
  k.Get("solver", &po.solver);
  k.Get("lambda_", &po.lambda);
  k.Get("fit_level", &po.fit_level);
  k.Get("edge_mode", &po.edge_mode);
  k.Get("edge_band", &po.edge_band);
  k.Get("eta_iterations", &po.eta_iterations);
  k.Finish();
  WHVS_CHECK(!depths.empty(), "subsurface_velocity: depths: expected at least one level (m, <= 0)");
  for (double z : depths) WHVS_CHECK(z <= 0 && std::isfinite(z), "subsurface_velocity: depths: expected levels <= 0 m, got ", z);
  const GridRecord r = RecordFromNumpy(eta, dt, dx, dy, "subsurface_velocity: eta");
  const int nz = int(depths.size());
  const size_t cells = r.frame_size();
  py::array_t<float> u({py::ssize_t(r.nt), py::ssize_t(nz), py::ssize_t(r.ny), py::ssize_t(r.nx)});
  py::array_t<float> v(u.request().shape), w(u.request().shape);
  float *pu = u.mutable_data(), *pv = v.mutable_data(), *pw = w.mutable_data();
  SurfaceVelocity s;
  double lambda = 0;
  {
    py::gil_scoped_release release;
    so.Check();
    po.Check();
    s = ComputeSurfaceVelocity(r, so);
    std::unique_ptr<PotentialSolver> solver = PotentialSolver::Create(po);
    solver->Fit(s);
    lambda = solver->lambda();
    std::vector<float> bu, bv, bw;
    for (int t = 0; t < r.nt; ++t) {
      solver->EvaluateFrame(t, depths, &bu, &bv, &bw);
      const size_t off = size_t(t) * nz * cells;
      for (int z = 0; z < nz; ++z)
        for (size_t c = 0; c < cells; ++c) {
          const bool miss = s.missing[size_t(t) * cells + c] != 0;
          const float nan = std::numeric_limits<float>::quiet_NaN();
          pu[off + z * cells + c] = miss ? nan : bu[z * cells + c];
          pv[off + z * cells + c] = miss ? nan : bv[z * cells + c];
          pw[off + z * cells + c] = miss ? nan : bw[z * cells + c];
        }
    }
  }
  py::dict d;
  d["u"] = u;
  d["v"] = v;
  d["w"] = w;
  d["z"] = ToNumpy(depths);
  d["lambda"] = lambda;
  d["surface"] = SurfaceDict(s);
  return d;
}

py::object Velocity(const fs::path& eta, const fs::path& out, const py::kwargs& kwargs) {
  VelocityOptions o;
  Kwargs k(kwargs, "velocity");
  ApplyKwargs(k, VelocityOptionTable(), o);
  bool quiet = true;
  k.Get("quiet", &quiet);
  k.Finish();
  o.eta_file = eta;
  o.out = out;
  nlohmann::json r;
  {
    py::gil_scoped_release release;
    const LogLevel level = GetLogLevel();
    if (quiet) SetLogLevel(LogLevel::kWarning);
    try {
      r = RunVelocity(o);
    } catch (...) {
      SetLogLevel(level);
      throw;
    }
    SetLogLevel(level);
  }
  return ToPython(r);
}

}  // namespace
}  // namespace whvs

PYBIND11_MODULE(_whvs, m) {
  using namespace whvs;
  m.doc() = "WHVS: ocean waves from stereo cameras (C++ core). Import the package `whvs`, not this module.";
  m.attr("__version__") = WHVS_VERSION;

  // whvs.Error: every user error of the C++ code (a bad file, field or option), with its message.
  static py::handle error_type = PyErr_NewExceptionWithDoc(
      "whvs.Error",
      "An error of the WHVS C++ code: bad input (file, field, option) named in the message.\n"
      "Subclass of RuntimeError and ValueError.",
      py::make_tuple(py::handle(PyExc_RuntimeError), py::handle(PyExc_ValueError)).release().ptr(), nullptr);
  m.attr("Error") = error_type;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const whvs::Error& e) {
      PyErr_SetString(error_type.ptr(), e.what());
    } catch (const cv::Exception& e) {
      PyErr_SetString(error_type.ptr(), (std::string("OpenCV: ") + e.what()).c_str());
    }
  });

  // calibration and sequences
  m.def("read_calibration", &ReadCalibration, py::arg("config_dir"), py::arg("width") = py::none(),
        py::arg("height") = py::none(), py::arg("image") = py::none(),
        R"doc(Reads a WASS calibration folder (intrinsics_00/01.xml, distortion_00/01.xml, ext_R.xml, ext_T.xml).

Returns a dict: cam0, cam1 (each {K: 3x3, dist: 5 (k1 k2 p1 p2 k3), width, height}), R (3x3) and
T (3,) with x_cam1 = R x_cam0 + T (None without ext_*.xml), has_extrinsics, baseline (|T|, in T's
unit: m, or 1 for a self-calibrated unit-length T) and, when the image size is known (width and
height, or `image` = any image of the rig), rectification {Kr, cam0_is_left, baseline}.
Raises whvs.Error naming the file for a missing or malformed file.)doc");

  py::class_<PySequence>(m, "Sequence", R"doc(A stereo image sequence on disk (WASS layout input/cam0, input/cam1,
config/; or plain cam0/, cam1/, config/), frames paired and timed as `whvs reconstruct` does.

Sequence(root, fps=0, first=0, count=-1, step=1, config_dir=None, timestamp_unit="auto", max_skew=0.005)
  fps: frame rate when the names carry no timestamps; first/count/step: frame selection;
  config_dir: calibration folder (default ROOT/config).
len(seq) is the number of frames; seq.frames lists them as dicts (index, time in s, cam0, cam1 paths, ...);
seq.read_pair(i) reads pair i as two uint8 arrays (raw; rectified=True: undistorted and rectified,
(left, right) with left the reference camera of the disparity, see cam0_is_left).)doc")
      .def(py::init<const fs::path&, const py::kwargs&>(), py::arg("root"),
           "Opens ROOT; keywords fps, first, count, step, config_dir, timestamp_unit, max_skew (see the class).")
      .def("__len__", &PySequence::size)
      .def_property_readonly("frames", &PySequence::frames, "The frames: list of dicts (index, time s, cam0, cam1, ...).")
      .def_property_readonly("root", &PySequence::root)
      .def_property_readonly("config_dir", &PySequence::config_dir)
      .def_property_readonly("layout", &PySequence::layout, "\"wass\" or \"plain\".")
      .def_property_readonly("timestamp_unit", &PySequence::timestamp_unit,
                             "\"ms\" or \"us\" when the times come from WASS names, else \"\".")
      .def_property_readonly("cam0_is_left", &PySequence::cam0_is_left,
                             "After read_pair(..., rectified=True): True when cam0 is the left (reference) view.")
      .def("read_pair", &PySequence::ReadPair, py::arg("index"), py::arg("rectified") = false,
           "Reads pair `index` (negative: from the end) as (cam0, cam1) uint8 arrays, or rectified (left, right).");

  m.def("read_image", [](const fs::path& p) {
    cv::Mat im;
    {
      py::gil_scoped_release release;
      im = ReadGrayImage(p);
    }
    return ImageToNumpy(im);
  }, py::arg("path"), "Reads an image file as a 2-D uint8 array (grayscale). Raises whvs.Error naming the file.");
  m.def("write_image", [](const fs::path& p, const py::array& image) {
    const cv::Mat im = ImageFromNumpy(image, "write_image: image");
    py::gil_scoped_release release;
    WriteImage(p, im);
  }, py::arg("path"), py::arg("image"), "Writes a 2-D uint8 array as an image file (format from the extension, e.g. PNG).");
  m.def("read_pfm", [](const fs::path& p) {
    cv::Mat im;
    {
      py::gil_scoped_release release;
      im = ReadPfm(p);
    }
    return ImageToNumpy(im);
  }, py::arg("path"), "Reads a PFM file (e.g. a ground-truth or written disparity) as a 2-D float32 array. "
                      "Raises whvs.Error naming the file.");

  // disparity
  m.def("disparity", &Disparity, py::arg("left"), py::arg("right"),
        R"doc(Disparity of a rectified pair: float32 array of the left image, d = u_left - u_right px, NaN = invalid.

left, right: 2-D uint8 arrays of the same shape (rectified, rows = epipolar lines).
Keyword arguments (the options of this build's methods, DisparityOptionTable in stereo/disparity_method.h, and threads):
  method="sgbm" | "bm" (see disparity_methods(); "whvs", the network, when built),
  min_disparity=0, num_disparities=64 (search [min, min + num), rounded up to 16),
  block_size=13, p1=0, p2=0 (0: 2 w^2 and 64 w^2), uniqueness_ratio=1, prefilter_cap=60,
  speckle_window=0, speckle_range=16, disp12_max_diff=-1 (left-right check off),
  full_dp=False (SGBM 8 paths), clahe=False, clahe_clip=2.0, threads=0 (all cores),
  bm_prefilter="normalized" | "xsobel", bm_prefilter_size=9, bm_texture_threshold=10;
  WHVS-Net: model="" (weights file; default $WHVS_MODEL or models/whvsnet.pt), device="cpu", precision="auto" (fp32 | bf16: bfloat16 convolutions on CPU; auto = bf16 with AVX512-BF16),
  plane=(a, b, c) (the sea-plane disparity guess d = a u + b v + c: the right view is warped by it less the model's
  residual margin, and the network finds the waves' residual within 2 x margin; without it the right view is
  shifted by min_disparity), strip_rows=256, strip_overlap=64, parallel="strips" (or "ops"), left_context=True
  (the network's window starts left of the region),
  mask_left, mask_right (2-D uint8 arrays of the images' shape, 0 = occluded: no attention keys there, or, in
  regions holding a disk of key_prior_radius=8 px and with plane and key_prior=True, keys with the sea-plane
  guess as cue; no correlation candidates; stereo/whvs_estimator.h SetMasks; other methods ignore them),
  key_mask_margin=16,
  mask_fill=False (True: the masked pixels prepared as whvs reconstruct --mask-fill does, with
  mask_paint_radius=0, mask_paint_dn=235, mask_cross_fill=False: True needs plane, through which masked
  pixels show the other view's pixel where that one is kept), region=(u0, v0, u1, v1) px (WHVS-Net: only this
  region gets values, NaN elsewhere; the image left of it is the network's context).
Unknown keywords and bad values raise whvs.Error.)doc");
  m.def("disparity_methods", &DisparityEstimator::Methods, "The disparity methods of this build (\"sgbm\", \"bm\", ...).");
  m.def("disparity_range", &DisparityRangeOf, py::arg("left"), py::arg("right"), py::arg("margin") = 0.25,
        R"doc(Disparity search range of a rectified pair from sparse ORB matches along rows.

Returns {min_disparity, num_disparities (multiples of 16), matches, low, high (1st/99th percentile px),
sparse: (n, 3) float32 of (u_left, v_left, d)}. Raises whvs.Error with fewer than 50 matches.)doc");

  // pipeline
  m.def("reconstruct", &Reconstruct, py::arg("input"), py::arg("out"),
        R"doc(Runs `whvs reconstruct`: stereo sequence folder -> OUT/eta.nc, summary.json, config/ (...).

Returns summary.json as a dict (per-stage seconds per frame, per-frame points, valid cells, std(eta), planes,
errors). Keyword arguments: the options of ReconstructOptionTable (pipeline/reconstruct_options.h), the same
as the CLI options:
  overwrite, restart, fps, first, count, step, config_dir, timestamp_unit, max_skew; the disparity keywords of
  disparity() (method, block_size, min_disparity, num_disparities, ..., temporal); plane_prior=True, match_focus=True,
  plane="sequence" | "frame" | "auto", plane_agreement_deg, max_plane_tilt_deg, baseline (m),
  grid_dx=0.1, grid=(x_min, x_max, y_min, y_max), grid_like (an eta.nc), interpolator="mean" | "idw" | "linear",
  region=(u0, v0, u1, v1) px, stride, mask0, mask1 (images), mask_fill (whvs: masked pixels seen as a smooth fill;
  mask_paint_radius=0 px: masked regions that wide painted mask_paint_dn=235 instead; mask_cross_fill=False: True
  shows the other view's pixel through the sea-plane guess where that one is kept), mask_drop_margin=0 (px:
  disparities near wide masked regions dropped too), write_disparity, write_ply, write_rectified,
  wass_compat, fail_on_bad_frame, threads, quiet=True (no progress output); without a CLI flag: fixed_plane=(nx, ny,
  nz, d), the triangulation, outlier, plane fit (plane_fit_*), self-calibration (self_calibration_*) and gridding
  (gridding_*) settings.
Raises whvs.Error (nothing written) on bad input.)doc");

  // spectra
  m.def("welch_psd", &WelchPsdOf, py::arg("x"), py::arg("fs"), py::arg("segment") = 256, py::arg("detrend") = true,
        py::arg("confidence") = 0.95,
        R"doc(Welch PSD of an evenly sampled series x (m) at fs (Hz): Hann window, 50% overlap, line removed per segment.

Returns {f (Hz, 0..fs/2), S (m^2 Hz^-1, one-sided, sum(S) df = variance), segments, df, dof (equivalent
degrees of freedom), ci_lo, ci_hi (multiplicative chi^2 confidence factors at `confidence`)}.)doc");
  m.def("wave_parameters", &WaveParametersOf, py::arg("f"), py::arg("S"), py::arg("fs") = py::none(),
        R"doc(Bulk wave parameters of a one-sided spectrum S(f) (f evenly spaced from 0, m^2 Hz^-1).

Returns {hm0 (m), fp (Hz, parabolic refinement), tp, tm01, tm02, tm_10 (s), fp_weighted (S^4-weighted, Hz),
m0, m1, m2, m_1, equilibrium and saturation tail fits {exponent, f_lo, f_hi, bins, r2, status}}.
fs (Hz) defaults to 2 f[-1]; the tail bands are [1.5, 3] fp and [3, 6] fp clipped at 0.6 fs/2.)doc");
  m.def("fit_power_law", &FitPowerLawOf, py::arg("f"), py::arg("S"), py::arg("f_lo"), py::arg("f_hi"),
        py::arg("min_bins") = 4, "Least-squares fit of log S = log A + p log f over [f_lo, f_hi]: {exponent, amplitude, r2, ...}.");
  m.def("directional_spectrum", &DirectionalSpectrum, py::arg("eta"), py::arg("dt"), py::arg("dx"), py::arg("dy"),
        R"doc(3D spectrum of a record eta(t, y, x) (m; dt s, dx, dy m) and S(theta, f) on the linear dispersion shell.

Over the largest box of the grid with data in >= min_valid_fraction of the frames (x, y from index 0).
Returns {f (Hz), theta (rad, going to, from +x counter-clockwise), S_theta_f (theta, f) in m^2 Hz^-1 rad^-1,
S_f, S_f_shell (m^2 Hz^-1), variance, total (m^2), box (ix0, ix1, iy0, iy1), fp_shell (Hz),
peak_band and all: {mean_direction_deg, peak_direction_deg, spread_deg (Kuik), f_lo, f_hi, energy}}.
Keywords: theta_bins=72, depth=0 (deep), min_valid_fraction=0.9, shell_halfwidth=2, peak_band_lo=0.7, peak_band_hi=1.5.)doc");
  m.def("spectrum", &Spectrum, py::arg("eta"), py::arg("out"),
        R"doc(Runs `whvs spectrum` on an eta NetCDF file: writes OUT (spectrum.json, psd.csv, spectrum.nc, PNGs).

Returns spectrum.json as a dict. Keywords: the options of SpectrumOptionTable (pipeline/spectrum_options.h) by
key: reference (a reference eta.nc), point=(x, y) m, neighbourhood (m), segment=256, confidence=0.95,
spectrum_3d=True, depth (m, 0 = deep), peak_band_lo, peak_band_hi, theta_bins, tail_* (the tail bands),
figures=True, overwrite=False.)doc");

  // velocity
  m.def("surface_velocity", &SurfaceVelocityOf, py::arg("eta"), py::arg("dt"), py::arg("dx"), py::arg("dy"),
        R"doc(Surface velocities at z = eta from a record eta(t, y, x) (m; dt s, dx, dy m): WHVS-Net Eqs. 1-3.

Returns {ux, uy, uz (t, y, x) float32 m s^-1 (NaN where eta is NaN), cutoff_hz (time-integral high-pass),
peak_hz}. Keywords: scheme="spectral" | "paper", time_derivative ("backward3", "central2", "spectral"),
space_derivative ("central2", "central4", "spectral"), linear=False, cutoff_hz=0 (automatic), g=9.81.)doc");
  m.def("subsurface_velocity", &SubsurfaceVelocityOf, py::arg("eta"), py::arg("dt"), py::arg("dx"), py::arg("dy"),
        py::arg("depths"),
        R"doc(Velocities below the surface at `depths` (m, <= 0, z up) by the potential fit of Eqs. 4-5.

Returns {u, v, w (t, z, y, x) float32 m s^-1, z, lambda (Tikhonov weight used), surface (as surface_velocity)}.
Keywords: those of surface_velocity, and solver="direct", lambda_=-1 (GCV), fit_level="eta" | "mean",
edge_mode="potential" | "blend", edge_band=4 (m), eta_iterations=3.)doc");
  m.def("velocity", &Velocity, py::arg("eta"), py::arg("out"),
        R"doc(Runs `whvs velocity` on an eta NetCDF file: writes OUT (velocity.nc, summary.json, figures/, vtk/).

Returns summary.json as a dict. Keywords: the options of VelocityOptionTable (pipeline/velocity_options.h) by
key: depths=[-0.5, -1, -2], scheme, time_derivative, space_derivative, linear, cutoff_hz, denoise, solver,
lambda_, fit_level, edge_mode, edge_band, eta_iterations, net_* (solver="network"), truth (a synth folder),
metrics_margin, vtk, vtk_every, figures=4, frames="A:B", overwrite; and quiet=True.)doc");
}

#include "whvs/io/sequence.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <map>
#include <set>
#include <sstream>
#include <system_error>

#include "whvs/core/error.h"
#include "whvs/core/logging.h"

namespace whvs {
namespace {

namespace fs = std::filesystem;

constexpr int kListedNames = 5;  // how many offending names an error message lists

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool IsImageExtension(const std::string& lower_ext) {
  return lower_ext == ".png" || lower_ext == ".tif" || lower_ext == ".tiff" ||
         lower_ext == ".jpg" || lower_ext == ".jpeg";
}

bool IsDirectory(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

// One image file of a camera folder.
struct ImageFile {
  fs::path path;
  std::string name;  // file name
  std::string stem;  // name without extension
  // WASS fields (valid when wass is true).
  bool wass = false;
  long long frame_number = -1;
  std::string timestamp_digits;
  long long timestamp = 0;
  std::string camera;
};

bool AllDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(),
                                   [](unsigned char c) { return std::isdigit(c) != 0; });
}

// Parses "<frame>_<timestamp>_<camera>"; false if the stem does not have that shape.
bool ParseWassName(ImageFile* f) {
  const std::string& s = f->stem;
  const size_t a = s.find('_');
  if (a == std::string::npos) return false;
  const size_t b = s.find('_', a + 1);
  if (b == std::string::npos || s.find('_', b + 1) != std::string::npos) return false;
  const std::string frame = s.substr(0, a);
  const std::string stamp = s.substr(a + 1, b - a - 1);
  const std::string cam = s.substr(b + 1);
  if (!AllDigits(frame) || !AllDigits(stamp) || !AllDigits(cam)) return false;
  WHVS_CHECK(frame.size() <= 18 && stamp.size() <= 18, f->path.string(),
             ": frame number or timestamp has more than 18 digits");
  f->wass = true;
  f->frame_number = std::stoll(frame);
  f->timestamp_digits = stamp;
  f->timestamp = std::stoll(stamp);
  f->camera = cam;
  return true;
}

std::string ListNames(const std::vector<std::string>& names, size_t total) {
  std::ostringstream os;
  for (size_t i = 0; i < names.size(); ++i) os << (i ? ", " : "") << names[i];
  if (total > names.size()) os << ", ... (" << total << " in all)";
  return os.str();
}

// Lists the image files of one camera folder in natural order; checks extensions.
std::vector<ImageFile> ListImages(const fs::path& dir) {
  std::vector<ImageFile> files;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  WHVS_CHECK(!ec, dir.string(), ": cannot list folder (", ec.message(), ")");
  std::map<std::string, std::string> extensions;  // lower-case extension -> an example name
  for (const fs::directory_entry& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;  // hidden files, macOS "._x.tif"
    std::error_code fec;
    if (!entry.is_regular_file(fec)) continue;
    const std::string ext = Lower(entry.path().extension().string());
    if (!IsImageExtension(ext)) continue;
    // An empty or damaged image is a frame that fails when it is read (a NaN frame of the
    // reconstruction), not the end of the listing.
    extensions.emplace(ext, name);
    ImageFile f;
    f.path = entry.path();
    f.name = name;
    f.stem = entry.path().stem().string();
    files.push_back(std::move(f));
  }
  WHVS_CHECK(!files.empty(), dir.string(),
             ": no images (expected .png, .tif, .tiff, .jpg or .jpeg files)");
  if (extensions.size() > 1) {
    std::ostringstream os;
    bool firstext = true;
    for (const auto& [ext, example] : extensions) {
      os << (firstext ? "" : ", ") << ext << " (e.g. " << example << ")";
      firstext = false;
    }
    WHVS_THROW(dir.string(), ": mixed image extensions: ", os.str(),
               "; a camera folder must hold one image format");
  }
  std::sort(files.begin(), files.end(),
            [](const ImageFile& x, const ImageFile& y) { return NaturalLess(x.name, y.name); });
  return files;
}

struct Pair {
  const ImageFile* c0 = nullptr;  // null: missing partner (SequenceOptions::keep_unpaired)
  const ImageFile* c1 = nullptr;
  const ImageFile& any() const { return c0 ? *c0 : *c1; }
};

// Plain pairing: by identical stems when the stem sets are equal, by position when they are
// disjoint; a partial overlap is an error.
std::vector<Pair> PairByNameOrPosition(const fs::path& dir0, const std::vector<ImageFile>& f0,
                                       const fs::path& dir1, const std::vector<ImageFile>& f1,
                                       bool keep_unpaired) {
  std::map<std::string, const ImageFile*> by_stem1;
  for (const ImageFile& f : f1) {
    const bool fresh = by_stem1.emplace(f.stem, &f).second;
    WHVS_CHECK(fresh, dir1.string(), ": two images with the base name '", f.stem, "'");
  }
  std::set<std::string> stems0;
  for (const ImageFile& f : f0) {
    const bool fresh = stems0.insert(f.stem).second;
    WHVS_CHECK(fresh, dir0.string(), ": two images with the base name '", f.stem, "'");
  }
  size_t common = 0;
  for (const ImageFile& f : f0) common += by_stem1.count(f.stem);

  std::vector<Pair> pairs;
  if (common == f0.size() && common == f1.size()) {
    for (const ImageFile& f : f0) pairs.push_back({&f, by_stem1.at(f.stem)});
    return pairs;
  }
  if (common > 0 && keep_unpaired) {
    // The union of the names, in natural order; a missing partner is a null pointer.
    for (const ImageFile& f : f0) pairs.push_back({&f, by_stem1.count(f.stem) ? by_stem1.at(f.stem) : nullptr});
    for (const ImageFile& f : f1)
      if (!stems0.count(f.stem)) pairs.push_back({nullptr, &f});
    std::stable_sort(pairs.begin(), pairs.end(), [](const Pair& x, const Pair& y) {
      return NaturalLess((x.c0 ? x.c0 : x.c1)->stem, (y.c0 ? y.c0 : y.c1)->stem);
    });
    return pairs;
  }
  if (common > 0) {
    std::vector<std::string> only0, only1;
    size_t n0 = 0, n1 = 0;
    for (const ImageFile& f : f0) {
      if (by_stem1.count(f.stem)) continue;
      if (only0.size() < kListedNames) only0.push_back(f.name);
      ++n0;
    }
    for (const ImageFile& f : f1) {
      if (stems0.count(f.stem)) continue;
      if (only1.size() < kListedNames) only1.push_back(f.name);
      ++n1;
    }
    std::ostringstream os;
    os << dir0.parent_path().string() << ": cam0 (" << f0.size() << " images) and cam1 ("
       << f1.size() << " images) share " << common << " base names but not all";
    if (n0) os << "; only in " << dir0.string() << ": " << ListNames(only0, n0);
    if (n1) os << "; only in " << dir1.string() << ": " << ListNames(only1, n1);
    WHVS_THROW(os.str());
  }
  if (f0.size() != f1.size()) {
    const bool more0 = f0.size() > f1.size();
    const std::vector<ImageFile>& longer = more0 ? f0 : f1;
    const size_t shorter = std::min(f0.size(), f1.size());
    std::vector<std::string> extra;
    for (size_t i = shorter; i < longer.size() && extra.size() < kListedNames; ++i)
      extra.push_back(longer[i].name);
    WHVS_THROW(dir0.parent_path().string(), ": different frame counts: ", dir0.string(),
               " has ", f0.size(), " images, ", dir1.string(), " has ", f1.size(),
               " (names differ, so frames pair by position); unmatched in ",
               (more0 ? dir0 : dir1).string(), ": ",
               ListNames(extra, longer.size() - shorter));
  }
  for (size_t i = 0; i < f0.size(); ++i) pairs.push_back({&f0[i], &f1[i]});
  return pairs;
}

// Pairs WASS-named images by frame number.
std::vector<Pair> PairByFrameNumber(const fs::path& dir0, const std::vector<ImageFile>& f0,
                                    const fs::path& dir1, const std::vector<ImageFile>& f1,
                                    bool keep_unpaired) {
  auto index = [](const fs::path& dir, const std::vector<ImageFile>& files) {
    std::map<long long, const ImageFile*> m;
    for (const ImageFile& f : files) {
      auto [it, fresh] = m.emplace(f.frame_number, &f);
      WHVS_CHECK(fresh, dir.string(), ": frame number ", f.frame_number, " appears twice (",
                 it->second->name, ", ", f.name, ")");
    }
    return m;
  };
  const auto m0 = index(dir0, f0);
  const auto m1 = index(dir1, f1);
  std::vector<std::string> only0, only1;
  size_t n0 = 0, n1 = 0;
  for (const auto& [n, f] : m0) {
    if (m1.count(n)) continue;
    if (only0.size() < kListedNames) only0.push_back(f->name);
    ++n0;
  }
  for (const auto& [n, f] : m1) {
    if (m0.count(n)) continue;
    if (only1.size() < kListedNames) only1.push_back(f->name);
    ++n1;
  }
  if ((n0 || n1) && keep_unpaired) {
    std::map<long long, Pair> all;
    for (const auto& [n, f] : m0) all[n].c0 = f;
    for (const auto& [n, f] : m1) all[n].c1 = f;
    std::vector<Pair> pairs;
    for (const auto& [n, p] : all) pairs.push_back(p);  // ascending frame number
    return pairs;
  }
  if (n0 || n1) {
    std::ostringstream os;
    os << dir0.parent_path().string() << ": cam0 (" << f0.size() << " images) and cam1 ("
       << f1.size() << " images) do not hold the same WASS frame numbers";
    if (n0) os << "; only in " << dir0.string() << ": " << ListNames(only0, n0);
    if (n1) os << "; only in " << dir1.string() << ": " << ListNames(only1, n1);
    WHVS_THROW(os.str());
  }
  std::vector<Pair> pairs;
  for (const auto& [n, f] : m0) pairs.push_back({f, m1.at(n)});  // ascending frame number
  return pairs;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Seconds per timestamp count, per the rules in sequence.h.
double TimestampScale(const std::vector<Pair>& pairs, const SequenceOptions& options,
                      const fs::path& dir0, std::string* unit) {
  if (options.timestamp_unit == "ms") {
    *unit = "ms";
    return 1e-3;
  }
  if (options.timestamp_unit == "us") {
    *unit = "us";
    return 1e-6;
  }
  size_t digits = 0;
  for (const Pair& p : pairs)
    digits = std::max({digits, p.c0 ? p.c0->timestamp_digits.size() : size_t(0),
                       p.c1 ? p.c1->timestamp_digits.size() : size_t(0)});
  const std::string& first_digits = pairs.front().any().timestamp_digits;
  if (digits >= 16) {
    *unit = "us";
    return 1e-6;
  }
  if (digits == 13 && first_digits.size() == 13 && first_digits[0] != '0') {
    *unit = "ms";
    return 1e-3;
  }
  // Zero-padded relative counter: judge by the frame interval.
  std::vector<double> steps;
  for (size_t i = 1; i < pairs.size(); ++i)
    steps.push_back(static_cast<double>(pairs[i].any().timestamp - pairs[i - 1].any().timestamp));
  if (!steps.empty()) {
    const double step = Median(steps);  // counts per frame
    if (step > 0) {
      const double dt_ms = step * 1e-3, dt_us = step * 1e-6;
      if (options.fps > 0) {
        const double want = 1.0 / options.fps;
        const bool use_ms = std::abs(std::log(dt_ms / want)) <= std::abs(std::log(dt_us / want));
        *unit = use_ms ? "ms" : "us";
        return use_ms ? 1e-3 : 1e-6;
      }
      auto plausible = [](double dt) { return dt >= 0.005 && dt <= 10.0; };
      if (plausible(dt_ms) != plausible(dt_us)) {
        const bool use_ms = plausible(dt_ms);
        *unit = use_ms ? "ms" : "us";
        WHVS_LOG_INFO(dir0.string(), ": ", digits, "-digit WASS timestamps step by ", step,
                      " per frame; taken as ", (use_ms ? "milliseconds" : "microseconds"),
                      " (set timestamp_unit to override)");
        return use_ms ? 1e-3 : 1e-6;
      }
    }
  }
  WHVS_LOG_WARN(dir0.string(), ": cannot tell the unit of the ", digits,
                "-digit WASS timestamps; taking milliseconds (set timestamp_unit or fps)");
  *unit = "ms";
  return 1e-3;
}

}  // namespace

bool NaturalLess(const std::string& a, const std::string& b) {
  auto isdig = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  size_t i = 0, j = 0;
  int zeros_tiebreak = 0;  // <0: a has fewer leading zeros in the first differing run
  while (i < a.size() && j < b.size()) {
    if (isdig(a[i]) && isdig(b[j])) {
      size_t ie = i, je = j;
      while (ie < a.size() && isdig(a[ie])) ++ie;
      while (je < b.size() && isdig(b[je])) ++je;
      size_t is = i, js = j;
      while (is < ie && a[is] == '0') ++is;
      while (js < je && b[js] == '0') ++js;
      const size_t la = ie - is, lb = je - js;
      if (la != lb) return la < lb;
      const int c = a.compare(is, la, b, js, lb);
      if (c != 0) return c < 0;
      if (zeros_tiebreak == 0 && (is - i) != (js - j))
        zeros_tiebreak = (is - i) < (js - j) ? -1 : 1;
      i = ie;
      j = je;
    } else {
      const int ca = std::tolower(static_cast<unsigned char>(a[i]));
      const int cb = std::tolower(static_cast<unsigned char>(b[j]));
      if (ca != cb) return ca < cb;
      ++i;
      ++j;
    }
  }
  if ((i < a.size()) != (j < b.size())) return i >= a.size();  // the shorter rest first
  if (zeros_tiebreak != 0) return zeros_tiebreak < 0;
  return a < b;
}

void SequenceOptions::Check() const {
  WHVS_CHECK(std::isfinite(fps) && fps >= 0, "sequence option fps: expected >= 0 (0: from ",
             "timestamps or 1 Hz), got ", fps);
  WHVS_CHECK(first >= 0, "sequence option first: expected >= 0, got ", first);
  WHVS_CHECK(count == -1 || count > 0, "sequence option count: expected > 0 or -1 (all), got ",
             count);
  WHVS_CHECK(step >= 1, "sequence option step: expected >= 1, got ", step);
  WHVS_CHECK(timestamp_unit == "auto" || timestamp_unit == "ms" || timestamp_unit == "us",
             "sequence option timestamp_unit: expected auto, ms or us, got '", timestamp_unit,
             "'");
  WHVS_CHECK(!std::isnan(max_skew), "sequence option max_skew: expected a number of seconds");
}

StereoSequence OpenStereoSequence(const fs::path& root, const SequenceOptions& options) {
  options.Check();
  std::error_code ec;
  WHVS_CHECK(fs::exists(root, ec), root.string(), ": sequence folder does not exist");
  WHVS_CHECK(IsDirectory(root), root.string(), ": not a folder (expected a sequence folder ",
             "with cam0/ and cam1/, or input/cam0/ and input/cam1/)");

  StereoSequence seq;
  seq.root = root;
  fs::path dir0, dir1;
  if (IsDirectory(root / "input" / "cam0") || IsDirectory(root / "input" / "cam1")) {
    seq.layout = "wass";
    dir0 = root / "input" / "cam0";
    dir1 = root / "input" / "cam1";
  } else if (IsDirectory(root / "cam0") || IsDirectory(root / "cam1")) {
    seq.layout = "plain";
    dir0 = root / "cam0";
    dir1 = root / "cam1";
  } else {
    WHVS_THROW(root.string(), ": no camera folders (expected input/cam0 and input/cam1 for ",
               "the WASS layout, or cam0 and cam1)");
  }
  WHVS_CHECK(IsDirectory(dir0), dir0.string(), ": camera folder missing (", dir1.string(),
             " exists)");
  WHVS_CHECK(IsDirectory(dir1), dir1.string(), ": camera folder missing (", dir0.string(),
             " exists)");

  if (!options.config_dir.empty()) {
    WHVS_CHECK(IsDirectory(options.config_dir), options.config_dir.string(),
               ": calibration folder does not exist");
    seq.config_dir = options.config_dir;
  } else {
    seq.config_dir = root / "config";
  }

  std::vector<ImageFile> f0 = ListImages(dir0);
  std::vector<ImageFile> f1 = ListImages(dir1);
  if (Lower(f0.front().path.extension().string()) != Lower(f1.front().path.extension().string()))
    WHVS_LOG_WARN(root.string(), ": cam0 images are ", f0.front().path.extension().string(),
                  " but cam1 images are ", f1.front().path.extension().string());

  // WASS names: all or none of a folder's files must carry the pattern.
  bool timestamps = false;
  if (seq.layout == "wass") {
    auto parse_all = [](const fs::path& dir, std::vector<ImageFile>* files) {
      size_t parsed = 0;
      const ImageFile* odd = nullptr;
      const ImageFile* wass = nullptr;
      for (ImageFile& f : *files) {
        if (ParseWassName(&f)) {
          ++parsed;
          if (!wass) wass = &f;
        } else if (!odd) {
          odd = &f;
        }
      }
      if (parsed > 0 && odd)
        WHVS_THROW(dir.string(), ": mixed file names: ", wass->name,
                   " follows the WASS pattern <frame>_<timestamp>_<camera> but ", odd->name,
                   " does not");
      return parsed > 0;
    };
    const bool w0 = parse_all(dir0, &f0);
    const bool w1 = parse_all(dir1, &f1);
    WHVS_CHECK(w0 == w1, root.string(), ": ", (w0 ? dir0 : dir1).string(),
               " has WASS names (<frame>_<timestamp>_<camera>, e.g. ",
               (w0 ? f0 : f1).front().name, ") but ", (w0 ? dir1 : dir0).string(),
               " does not (e.g. ", (w0 ? f1 : f0).front().name, ")");
    timestamps = w0;
    if (timestamps) {
      // Frames in frame-number order (natural order of the names is the same for fixed widths,
      // but not necessarily for unpadded numbers).
      auto by_number = [](const ImageFile& x, const ImageFile& y) {
        return x.frame_number < y.frame_number;
      };
      std::sort(f0.begin(), f0.end(), by_number);
      std::sort(f1.begin(), f1.end(), by_number);
      if (f0.front().camera == "02" && f1.front().camera == "01")
        WHVS_LOG_WARN(root.string(), ": cam0 images carry camera number 02 and cam1 images 01",
                      " (", f0.front().name, ", ", f1.front().name, "); are the folders swapped?");
    }
  }

  const std::vector<Pair> pairs = timestamps ? PairByFrameNumber(dir0, f0, dir1, f1, options.keep_unpaired)
                                             : PairByNameOrPosition(dir0, f0, dir1, f1, options.keep_unpaired);
  {
    std::vector<std::string> unpaired;
    size_t n_unpaired = 0;
    for (const Pair& p : pairs) {
      if (p.c0 && p.c1) continue;
      if (unpaired.size() < kListedNames) unpaired.push_back(p.any().name + (p.c0 ? " (no cam1)" : " (no cam0)"));
      ++n_unpaired;
    }
    if (n_unpaired)
      WHVS_LOG_WARN(root.string(), ": ", n_unpaired, " frame(s) without a partner image, kept as bad frames: ",
                    ListNames(unpaired, n_unpaired));
  }

  // Times of all source frames.
  std::vector<double> times(pairs.size(), 0.0);
  if (timestamps) {
    const double scale = TimestampScale(pairs, options, dir0, &seq.timestamp_unit);
    const long long t0 = pairs.front().any().timestamp;
    std::vector<std::string> skewed;
    size_t n_skewed = 0;
    for (size_t i = 0; i < pairs.size(); ++i) {
      const ImageFile& a = pairs[i].any();
      if (i > 0) {
        WHVS_CHECK(a.timestamp > pairs[i - 1].any().timestamp, dir0.string(),
                   ": timestamps do not increase with the frame number: ",
                   pairs[i - 1].any().name, " then ", a.name);
      }
      times[i] = static_cast<double>(a.timestamp - t0) * scale;
      if (!pairs[i].c0 || !pairs[i].c1) continue;  // missing partner: no skew to check
      const ImageFile& b = *pairs[i].c1;
      const double skew = std::abs(static_cast<double>(a.timestamp - b.timestamp)) * scale;
      seq.max_camera_skew = std::max(seq.max_camera_skew, skew);
      if (options.max_skew >= 0 && skew > options.max_skew) {
        if (skewed.size() < kListedNames) {
          std::ostringstream os;
          os << a.name << " / " << b.name << " (" << skew * 1e3 << " ms)";
          skewed.push_back(os.str());
        }
        ++n_skewed;
      }
    }
    if (n_skewed > 0)
      WHVS_THROW(root.string(), ": unmatched timestamps between cameras: ", n_skewed,
                 " pair(s) differ by more than max_skew = ", options.max_skew * 1e3,
                 " ms (timestamps in ", seq.timestamp_unit, "): ",
                 ListNames(skewed, n_skewed));
    if (options.fps > 0 && pairs.size() > 1) {
      std::vector<double> steps;
      for (size_t i = 1; i < times.size(); ++i) steps.push_back(times[i] - times[i - 1]);
      const double dt = Median(steps);
      if (std::abs(dt * options.fps - 1.0) > 0.1)
        WHVS_LOG_WARN(root.string(), ": the timestamps give ", 1.0 / dt,
                      " frames/s but fps = ", options.fps, " was given; using the timestamps");
    }
  } else {
    double fps = options.fps;
    if (fps <= 0) {
      WHVS_LOG_WARN(root.string(), ": the image names carry no timestamps and no fps was ",
                    "given; assuming 1 frame/s");
      fps = 1.0;
    }
    for (size_t i = 0; i < pairs.size(); ++i) times[i] = static_cast<double>(i) / fps;
  }

  // Selection.
  const int n = static_cast<int>(pairs.size());
  WHVS_CHECK(options.first < n, root.string(), ": first frame ", options.first,
             " is beyond the end of the sequence (", n, " frames, indices 0..", n - 1, ")");
  for (int i = options.first; i < n; i += options.step) {
    if (options.count >= 0 && static_cast<int>(seq.frames.size()) >= options.count) break;
    StereoFrame fr;
    fr.index = static_cast<int>(seq.frames.size());
    if (pairs[i].c0) fr.cam0 = pairs[i].c0->path;
    if (pairs[i].c1) fr.cam1 = pairs[i].c1->path;
    fr.time = times[i] - times[options.first];
    fr.has_timestamp = timestamps;
    fr.source_index = i;
    fr.frame_number = timestamps ? pairs[i].any().frame_number : -1;
    seq.frames.push_back(std::move(fr));
  }
  if (options.count > 0 && static_cast<int>(seq.frames.size()) < options.count)
    WHVS_LOG_WARN(root.string(), ": ", options.count, " frames requested, ",
                  seq.frames.size(), " available from frame ", options.first, " with step ",
                  options.step);
  return seq;
}

}  // namespace whvs

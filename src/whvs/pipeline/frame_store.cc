#include "whvs/pipeline/frame_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <cinttypes>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "whvs/core/error.h"
#include "whvs/core/fs.h"
#include "whvs/io/image.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'W', 'H', 'V', 'S', 'F', 'R', 'M', '1'};

}  // namespace

FrameBlock SplitFrames(int nframes, int rank, int ranks, int halo) {
  WHVS_CHECK(nframes >= 0 && ranks >= 1 && rank >= 0 && rank < ranks && halo >= 0, "SplitFrames: bad arguments (",
             nframes, " frames, rank ", rank, " of ", ranks, ", halo ", halo, ")");
  const int base = nframes / ranks, extra = nframes % ranks;
  FrameBlock b;
  b.begin = rank * base + std::min(rank, extra);
  b.end = b.begin + base + (rank < extra ? 1 : 0);
  b.read_begin = b.size() > 0 ? std::max(0, b.begin - halo) : b.begin;
  b.read_end = b.size() > 0 ? std::min(nframes, b.end + halo) : b.end;
  return b;
}

const char* FrameFailureName(FrameFailure f) {
  switch (f) {
    case FrameFailure::kNone: return "none";
    case FrameFailure::kUnreadableImage: return "unreadable_image";
    case FrameFailure::kMissingPartner: return "missing_partner";
    case FrameFailure::kDisparity: return "disparity_failed";
    case FrameFailure::kTriangulation: return "triangulation_failed";
    case FrameFailure::kPlaneFit: return "plane_fit_failed";
    case FrameFailure::kNoGridPoints: return "no_grid_points";
    case FrameFailure::kOther: return "other";
    case FrameFailure::kImageSize: return "image_size_mismatch";
  }
  return "other";
}

std::string FrameFailureMeanings() {
  std::string s;
  for (int k = 0; k <= int(FrameFailure::kLast); ++k) s += std::string(k ? " " : "") + FrameFailureName(FrameFailure(k));
  return s;
}

fs::path FrameRecordPath(const fs::path& partial, int position) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.rec", position);
  return partial / "frames" / name;
}

void WriteFrameRecord(const fs::path& path, const FrameRecord& r) {
  RecordWriter w(kMagic);
  w.Put<uint32_t>(4);  // version
  w.Put<int32_t>(r.position);
  const FrameReport& f = r.report;
  w.Put<int32_t>(f.index);
  w.Put<double>(f.time);
  w.Put<uint8_t>(f.ok ? 1 : 0);
  w.Put<uint8_t>(uint8_t(r.failure));
  w.PutString(f.error);
  for (int c = 0; c < 3; ++c) w.Put<double>(f.plane.n[c]);
  w.Put<double>(f.plane.d);
  w.Put<double>(f.plane_rms);
  w.Put<double>(f.inlier_fraction);
  w.Put<uint64_t>(f.points);
  w.Put<uint64_t>(f.off_plane_points);
  w.Put<double>(f.valid_grid_fraction);
  w.Put<double>(f.eta_std);
  const SeaMaskShares& m = f.sea_mask;
  for (double v : {m.user, m.range, m.still, m.off_sea, m.kept}) w.Put<double>(v);
  const DisparityCheckSummary& c = f.check;
  w.Put<int64_t>(c.pixels);
  for (double v : {c.zncc_median, c.zncc_low_fraction, c.sigma_d_median}) w.Put<double>(v);
  const LeftRightSummary& lr = f.left_right;
  w.Put<uint8_t>(f.left_right_checked ? 1 : 0);
  w.Put<int64_t>(lr.pixels);
  w.Put<int64_t>(lr.compared);
  for (double v : {lr.median_abs_px, lr.consistent_fraction, lr.unmatched_fraction}) w.Put<double>(v);
  for (double t : {r.t_rectify, r.t_disparity, r.t_triangulate, r.t_plane, r.t_grid, r.t_left_right}) w.Put<double>(t);
  WHVS_CHECK(r.eta_std.empty() || r.eta_std.size() == r.eta.size(), "frame record: ", r.eta_std.size(),
             " eta_std cells for ", r.eta.size(), " eta cells");
  w.PutFloats(r.eta);
  w.PutFloats(r.eta_std);
  WriteFileDurably(path, w.Seal());
}

const std::string& RecordWriter::Seal() {
  Put<uint64_t>(buf_.size() + kSealSize);  // total length, checksum included
  Put<uint64_t>(Fnv1a64(buf_.data(), buf_.size()));
  return buf_;
}

void WriteFileDurably(const fs::path& path, const std::string& bytes) {
  WriteAtomically(path, [&](const fs::path& tmp) {
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    WHVS_CHECK(fd >= 0, tmp.string(), ": cannot create record file (", std::strerror(errno), ")");
    size_t off = 0;
    while (off < bytes.size()) {
      const ssize_t k = ::write(fd, bytes.data() + off, bytes.size() - off);
      if (k <= 0) {
        const int err = errno;
        ::close(fd);
        WHVS_THROW(tmp.string(), ": write failed (", std::strerror(err), "; disk full?)");
      }
      off += size_t(k);
    }
    const bool synced = ::fsync(fd) == 0;
    ::close(fd);
    WHVS_CHECK(synced, tmp.string(), ": fsync failed (", std::strerror(errno), ")");
  });
}

std::optional<FrameRecord> ReadFrameRecord(const fs::path& path, int expected_position, size_t expected_cells,
                                           std::string* why) {
  auto fail = [&](const std::string& reason) -> std::optional<FrameRecord> {
    if (why) *why = path.string() + ": " + reason;
    return std::nullopt;
  };
  std::string open_why;
  const std::optional<std::string> bytes = OpenSealedRecord(path, kMagic, &open_why);
  if (!bytes) {
    if (why) *why = open_why;
    return std::nullopt;
  }
  const std::string& buf = *bytes;
  const size_t tail = kSealSize;
  RecordReader rd(buf, buf.size() - tail);
  char magic[8];
  for (char& c : magic) rd.Get(&c);
  uint32_t version = 0;
  int32_t position = 0, index = 0;
  uint8_t ok = 0, failure = 0;
  FrameRecord r;
  FrameReport& f = r.report;
  uint64_t points = 0, off_plane = 0, n = 0;
  int64_t check_pixels = 0;
  DisparityCheckSummary& c = f.check;
  LeftRightSummary& lr = f.left_right;
  uint8_t lr_checked = 0;
  int64_t lr_pixels = 0, lr_compared = 0;
  bool good = rd.Get(&version) && version == 4 && rd.Get(&position) && rd.Get(&index) && rd.Get(&f.time) &&
              rd.Get(&ok) && rd.Get(&failure) && rd.GetString(&f.error) && rd.Get(&f.plane.n[0]) &&
              rd.Get(&f.plane.n[1]) && rd.Get(&f.plane.n[2]) && rd.Get(&f.plane.d) && rd.Get(&f.plane_rms) &&
              rd.Get(&f.inlier_fraction) && rd.Get(&points) && rd.Get(&off_plane) &&
              rd.Get(&f.valid_grid_fraction) && rd.Get(&f.eta_std) && rd.Get(&f.sea_mask.user) &&
              rd.Get(&f.sea_mask.range) && rd.Get(&f.sea_mask.still) && rd.Get(&f.sea_mask.off_sea) &&
              rd.Get(&f.sea_mask.kept) && rd.Get(&check_pixels) && rd.Get(&c.zncc_median) &&
              rd.Get(&c.zncc_low_fraction) && rd.Get(&c.sigma_d_median) && rd.Get(&lr_checked) &&
              rd.Get(&lr_pixels) && rd.Get(&lr_compared) && rd.Get(&lr.median_abs_px) &&
              rd.Get(&lr.consistent_fraction) && rd.Get(&lr.unmatched_fraction) && rd.Get(&r.t_rectify) &&
              rd.Get(&r.t_disparity) && rd.Get(&r.t_triangulate) && rd.Get(&r.t_plane) && rd.Get(&r.t_grid) &&
              rd.Get(&r.t_left_right) && rd.Get(&n);
  if (!good) return fail("unreadable fields (version " + std::to_string(version) + ")");
  if (position != expected_position)
    return fail("holds frame " + std::to_string(position) + ", expected " + std::to_string(expected_position));
  if (n > buf.size()) return fail("holds " + std::to_string(n) + " grid cells in " + std::to_string(buf.size()) + " bytes");
  const size_t eta_end = rd.pos() + n * sizeof(float);
  if ((expected_cells != kAnyCellCount && n != expected_cells) || eta_end + sizeof(uint64_t) > buf.size() - tail)
    return fail("holds " + std::to_string(n) + " grid cells, expected " + std::to_string(expected_cells));
  r.eta.resize(size_t(n));
  std::memcpy(r.eta.data(), buf.data() + rd.pos(), size_t(n) * sizeof(float));
  uint64_t n_std = 0;
  std::memcpy(&n_std, buf.data() + eta_end, sizeof(uint64_t));
  if ((n_std != 0 && n_std != n) || n_std > buf.size() || eta_end + sizeof(uint64_t) + n_std * sizeof(float) != buf.size() - tail)
    return fail("holds " + std::to_string(n_std) + " eta_std cells for " + std::to_string(n) + " grid cells");
  r.eta_std.resize(size_t(n_std));
  std::memcpy(r.eta_std.data(), buf.data() + eta_end + sizeof(uint64_t), size_t(n_std) * sizeof(float));
  c.pixels = long(check_pixels);
  f.left_right_checked = lr_checked != 0;
  lr.pixels = long(lr_pixels), lr.compared = long(lr_compared);
  r.position = position;
  f.index = index;
  f.ok = ok != 0;
  r.failure = failure <= uint8_t(FrameFailure::kLast) ? FrameFailure(failure) : FrameFailure::kOther;
  f.points = size_t(points);
  f.off_plane_points = size_t(off_plane);
  return r;
}

std::optional<std::string> OpenSealedRecord(const fs::path& path, const char (&magic)[8], std::string* why) {
  auto fail = [&](const std::string& reason) -> std::optional<std::string> {
    if (why) *why = path.string() + ": " + reason;
    return std::nullopt;
  };
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return fail("no record");
  std::string buf;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) return fail("cannot open");
    buf.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  if (buf.size() < sizeof(magic) + kSealSize || std::memcmp(buf.data(), magic, sizeof(magic)) != 0)
    return fail("not a record of this kind (expected the magic " + std::string(magic, sizeof(magic)) +
                ") or truncated");
  uint64_t length = 0, checksum = 0;
  std::memcpy(&length, buf.data() + buf.size() - kSealSize, sizeof(uint64_t));
  std::memcpy(&checksum, buf.data() + buf.size() - sizeof(uint64_t), sizeof(uint64_t));
  if (length != buf.size())
    return fail("truncated or damaged (" + std::to_string(buf.size()) + " bytes; its trailer does not record that "
                "length)");
  if (Fnv1a64(buf.data(), buf.size() - sizeof(uint64_t)) != checksum) return fail("checksum mismatch (damaged)");
  return buf;
}

bool RecordReader::GetString(std::string* s) {
  uint64_t n = 0;
  if (!Get(&n) || n > end_ - pos_) return false;
  s->assign(buf_.data() + pos_, size_t(n));
  pos_ += size_t(n);
  return true;
}

bool RecordReader::GetFloats(std::vector<float>* v, size_t expected) {
  uint64_t n = 0;
  const size_t start = pos_;
  if (!Get(&n) || n != expected || n > (end_ - pos_) / sizeof(float)) {
    pos_ = start;
    return false;
  }
  v->resize(size_t(n));
  std::memcpy(v->data(), buf_.data() + pos_, size_t(n) * sizeof(float));
  pos_ += size_t(n) * sizeof(float);
  return true;
}

bool RecordReader::Skip(size_t n) {
  if (n > end_ - pos_) return false;
  pos_ += n;
  return true;
}

size_t CountRecords(const fs::path& partial) {
  std::error_code ec;
  size_t n = 0;
  if (fs::is_directory(partial / "frames", ec))
    for (const auto& e : fs::directory_iterator(partial / "frames", ec))
      if (e.path().extension() == ".rec") ++n;
  return n;
}

void RemoveTemporaryFiles(const fs::path& folder) {
  std::error_code ec;
  std::vector<fs::path> stale;
  for (auto it = fs::recursive_directory_iterator(folder, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    if (IsTemporaryPath(it->path()) || IsTemporaryImagePath(it->path())) stale.push_back(it->path());
  for (const auto& p : stale) fs::remove_all(p, ec);
}

std::string ManifestDifference(const fs::path& partial, const nlohmann::json& manifest) {
  std::error_code ec;
  if (!fs::is_regular_file(partial / "manifest.json", ec)) return "no manifest.json";
  try {
    return FirstDifference(ReadJson(partial / "manifest.json"), manifest);
  } catch (const std::exception&) {
    return "a damaged manifest.json";
  }
}

fs::path ProgressFile::PathFor(const fs::path& partial, int rank) {
  char name[32];
  std::snprintf(name, sizeof(name), "rank_%04d.json", rank);
  return partial / "progress" / name;
}

ProgressFile::ProgressFile(const fs::path& partial, int rank, int ranks, const FrameBlock& block,
                           const Progress& progress)
    : rank_(rank), ranks_(ranks), block_(block), progress_(progress), path_(PathFor(partial, rank)) {}

void ProgressFile::Write(long computed, long resumed, bool finished) const {
  const double rate = progress_.Rate();
  WriteJson(path_, {{"rank", rank_}, {"ranks", ranks_}, {"frames", {block_.begin, block_.end}},
                    {"done", progress_.done()}, {"total", block_.size()}, {"resumed", resumed},
                    {"computed", computed}, {"seconds", progress_.ElapsedSeconds()},
                    {"frames_per_hour", 3600 * rate}, {"eta_seconds", progress_.EtaSeconds()},
                    {"finished", finished}});
}

// The shares of the region that each sea-mask cue removed, averaged over the reconstructed frames.
SeaMaskShares MeanSeaMask(const std::vector<FrameReport>& frames) {
  SeaMaskShares m;
  int n = 0;
  for (const auto& f : frames) {
    if (!f.ok) continue;
    ++n;
    m.user += f.sea_mask.user, m.range += f.sea_mask.range, m.still += f.sea_mask.still;
    m.off_sea += f.sea_mask.off_sea, m.kept += f.sea_mask.kept;
  }
  if (n > 0) m.user /= n, m.range /= n, m.still /= n, m.off_sea /= n, m.kept /= n;
  return m;
}

nlohmann::json ExactDouble(double v) {
  uint64_t bits = 0;
  std::memcpy(&bits, &v, sizeof(bits));
  char s[24];
  std::snprintf(s, sizeof(s), "%016" PRIx64, bits);
  return std::string(s);
}

double FromExactDouble(const nlohmann::json& j) {
  WHVS_CHECK(j.is_string() && j.get<std::string>().size() == 16, "setup.json: expected a 16-hex-digit double, got ",
             j.dump());
  const uint64_t bits = std::stoull(j.get<std::string>(), nullptr, 16);
  double v = 0;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

std::string FirstDifference(const nlohmann::json& a, const nlohmann::json& b, const std::string& prefix) {
  if (a == b) return "";
  if (a.is_object() && b.is_object()) {
    for (const auto& [k, v] : a.items()) {
      const std::string key = prefix.empty() ? k : prefix + "." + k;
      if (!b.contains(k)) return key + ": only in the earlier run";
      const std::string d = FirstDifference(v, b[k], key);
      if (!d.empty()) return d;
    }
    for (const auto& [k, v] : b.items())
      if (!a.contains(k)) return (prefix.empty() ? k : prefix + "." + k) + ": only in this run";
    return "";
  }
  std::string da = a.dump(), db = b.dump();
  if (da.size() > 80) da = da.substr(0, 77) + "...";
  if (db.size() > 80) db = db.substr(0, 77) + "...";
  return (prefix.empty() ? "(root)" : prefix) + ": " + da + " (earlier run) vs " + db + " (this run)";
}

void StopAfterFramesHook(long stop_after_frames, long computed) {
  if (stop_after_frames <= 0 || computed < stop_after_frames) return;
  std::fflush(nullptr);
  std::raise(SIGKILL);
}

}  // namespace whvs

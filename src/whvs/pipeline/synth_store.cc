#include "whvs/pipeline/synth_store.h"

#include <cmath>

#include "whvs/core/error.h"
#include "whvs/core/version.h"
#include "whvs/io/image.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/synth_options.h"

namespace whvs {
namespace fs = std::filesystem;

namespace {

constexpr char kSynthMagic[8] = {'W', 'H', 'V', 'S', 'S', 'Y', 'N', '1'};
constexpr uint32_t kSynthRecordVersion = 1;

// The arrays of a record (SynthFrameRecord, const or not) in their order in the file, each with
// its expected length.
template <class Record>
auto ArraysOf(Record& r, const SynthRecordShape& shape) {
  std::vector<std::pair<decltype(&r.eta), size_t>> list;
  if (shape.eta) list.push_back({&r.eta, shape.cells});
  if (shape.velocity) {
    for (auto* level : {&r.u, &r.v, &r.w}) list.push_back({level, shape.levels * shape.cells});
    for (auto* surface : {&r.eta_truth, &r.u_s, &r.v_s, &r.w_s}) list.push_back({surface, shape.cells});
  }
  return list;
}

}  // namespace

void WriteSynthFrameRecord(const fs::path& path, const SynthFrameRecord& record, const SynthRecordShape& shape) {
  RecordWriter w(kSynthMagic);
  w.Put<uint32_t>(kSynthRecordVersion);
  w.Put<int32_t>(record.position);
  for (double v : {record.time, record.sea_fraction, record.valid_fraction, record.disparity_min,
                   record.disparity_max})
    w.Put<double>(v);
  w.Put<uint8_t>(shape.eta ? 1 : 0);
  w.Put<uint8_t>(shape.velocity ? 1 : 0);
  w.Put<uint64_t>(shape.levels);
  w.Put<uint64_t>(shape.cells);
  for (const auto& [array, size] : ArraysOf(record, shape)) {
    WHVS_CHECK(array->size() == size, path.string(), ": frame ", record.position, " has an array of ", array->size(),
               " values, expected ", size);
    w.PutFloats(*array);
  }
  WriteFileDurably(path, w.Seal());
}

std::optional<SynthFrameRecord> ReadSynthFrameRecord(const fs::path& path, int expected_position,
                                                     const SynthRecordShape& shape, std::string* why) {
  auto fail = [&](const std::string& reason) -> std::optional<SynthFrameRecord> {
    if (why) *why = path.string() + ": " + reason;
    return std::nullopt;
  };
  std::string open_why;
  const std::optional<std::string> bytes = OpenSealedRecord(path, kSynthMagic, &open_why);
  if (!bytes) {
    if (why) *why = open_why;
    return std::nullopt;
  }
  RecordReader rd(*bytes, bytes->size() - kSealSize);
  SynthFrameRecord r;
  uint32_t version = 0;
  int32_t position = -1;
  uint8_t eta = 0, velocity = 0;
  uint64_t levels = 0, cells = 0;
  const bool good = rd.Skip(sizeof(kSynthMagic)) && rd.Get(&version) && version == kSynthRecordVersion &&
                    rd.Get(&position) && rd.Get(&r.time) && rd.Get(&r.sea_fraction) && rd.Get(&r.valid_fraction) &&
                    rd.Get(&r.disparity_min) && rd.Get(&r.disparity_max) && rd.Get(&eta) && rd.Get(&velocity) &&
                    rd.Get(&levels) && rd.Get(&cells);
  if (!good) return fail("unreadable fields (version " + std::to_string(version) + ")");
  if (position != expected_position)
    return fail("holds frame " + std::to_string(position) + ", expected " + std::to_string(expected_position));
  if ((eta != 0) != shape.eta || (velocity != 0) != shape.velocity || levels != shape.levels || cells != shape.cells)
    return fail("holds " + std::to_string(cells) + " grid cells, " + std::to_string(levels) +
                " depth levels, eta " + (eta ? "yes" : "no") + ", velocity " + (velocity ? "yes" : "no") +
                "; expected " + std::to_string(shape.cells) + ", " + std::to_string(shape.levels) + ", " +
                (shape.eta ? "yes" : "no") + ", " + (shape.velocity ? "yes" : "no"));
  for (const auto& [array, size] : ArraysOf(r, shape))
    if (!rd.GetFloats(array, size)) return fail("an array is cut short or of the wrong size");
  if (rd.pos() != bytes->size() - kSealSize) return fail("bytes left after the last array");
  r.position = position;
  return r;
}

nlohmann::json SynthManifest(const SynthOptions& o) {
  nlohmann::json m;
  m["software"] = std::string("whvs ") + WHVS_VERSION;
  m["command"] = "synth";
  m["options"] = OptionsJson(SynthOptionTable(), o);
  m["scene"] = SceneToJson(o.scene);
  return m;
}

void WriteSynthSetup(const fs::path& partial, double exposure) {
  WriteJson(partial / "setup.json", {{"exposure", ExactDouble(exposure)}, {"exposure_decimal", exposure}});
}

std::optional<double> ReadSynthExposure(const fs::path& partial) {
  std::error_code ec;
  if (!fs::is_regular_file(partial / "setup.json", ec)) return std::nullopt;
  try {
    const nlohmann::json s = ReadJson(partial / "setup.json");
    const double exact = FromExactDouble(s.at("exposure")), decimal = s.at("exposure_decimal").get<double>();
    if (std::isfinite(exact) && exact == decimal) return exact;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

}  // namespace whvs

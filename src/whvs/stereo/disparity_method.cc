#include "whvs/stereo/disparity_method.h"

#include <algorithm>
#include <type_traits>
#include <variant>

#include "whvs/core/error.h"
#include "whvs/core/hash.h"
#include "whvs/stereo/bm_estimator.h"
#include "whvs/stereo/sgbm_estimator.h"
#ifdef WHVS_HAVE_MODEL
#include "whvs/stereo/whvs_estimator.h"
#endif

namespace whvs {

namespace {

OptionInfo Info(std::string key, std::string flag, std::string help) {
  OptionInfo info;
  info.key = std::move(key), info.flag = std::move(flag), info.help = std::move(help);
  return info;
}

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

// The options of the OpenCV block matchers (sgbm and bm), with the equalization only they use.
OptionTable<DisparityOptions> BlockMatchingTable() {
  OptionTable<DisparityOptions> t;
  t.Add(Info("block_size", "--block-size", "matching window, px"), WHVS_FIELD(block.block_size))
      .Add(Info("disp12_max_diff", "--lr-check",
                "left-right consistency tolerance, px (SGBM/BM disp12MaxDiff; < 0 off)"),
           WHVS_FIELD(block.disp12_max_diff))
      .Add(Info("speckle_window", "--speckle-window", "speckle filter window, px (0 off)"),
           WHVS_FIELD(block.speckle_window))
      .Add(Info("clahe", "--clahe", "contrast-limited histogram equalization before matching"), WHVS_FIELD(clahe))
      .Add(Info("clahe_clip", "", "the CLAHE clip limit (8x8 tiles), > 0"), WHVS_FIELD(clahe_clip))
      .Add(Info("uniqueness_ratio", "", "percent by which the best match's cost must beat the second best's, [0, 100)"),
           WHVS_FIELD(block.uniqueness_ratio))
      .Add(Info("prefilter_cap", "", "the prefiltered image is clipped to [-cap, cap]; [1, 255], BM [1, 63]"),
           WHVS_FIELD(block.prefilter_cap))
      .Add(Info("speckle_range", "", "px: the largest disparity variation within a speckle region"),
           WHVS_FIELD(block.speckle_range));
  return t;
}

DisparityMethod SgbmMethod() {
  DisparityMethod m;
  m.name = "sgbm";
  m.title = "SGBM";
  m.help = "semi-global block matching (OpenCV StereoSGBM, WASS's defaults)";
  m.search = DisparitySearch::kDense;
  m.uncertainty_scale = 4.2;
  m.create = [](const DisparityOptions& o) -> std::unique_ptr<DisparityEstimator> {
    return std::make_unique<SgbmEstimator>(o);
  };
  m.check = [](const DisparityOptions& o) {
    o.block.Check();
    o.sgbm.Check(o.block);
  };
  m.run_identity = [](const DisparityOptions&) { return nlohmann::json::object(); };
  m.options = BlockMatchingTable();
  m.options
      .Add(Info("p1", "",
                "smoothness penalty of a 1 px disparity change between neighbours; 0 = 2 w^2 (w = block size)"),
           WHVS_FIELD(sgbm.p1))
      .Add(Info("p2", "", "smoothness penalty of a larger disparity change; 0 = 64 w^2, > p1"), WHVS_FIELD(sgbm.p2))
      .Add(Info("full_dp", "", "8-path dynamic programming (MODE_HH) instead of 5-path"), WHVS_FIELD(sgbm.full_dp));
  return m;
}

DisparityMethod BmMethod() {
  DisparityMethod m;
  m.name = "bm";
  m.title = "BM";
  m.help = "block matching (OpenCV StereoBM; noisier than SGBM on sea images)";
  m.search = DisparitySearch::kDense;
  m.uncertainty_scale = 4.2;  // not calibrated for BM: SGBM's
  m.create = [](const DisparityOptions& o) -> std::unique_ptr<DisparityEstimator> {
    return std::make_unique<BmEstimator>(o);
  };
  m.check = [](const DisparityOptions& o) {
    o.block.Check();
    o.bm.Check(o.block);
  };
  m.run_identity = [](const DisparityOptions&) { return nlohmann::json::object(); };
  m.options = BlockMatchingTable();
  m.options
      .Add(Info("bm_prefilter", "",
                "prefilter: normalized (local mean removed, divided by the local contrast) or xsobel (OpenCV's "
                "default)"),
           WHVS_FIELD(bm.prefilter))
      .Add(Info("bm_prefilter_size", "", "normalized prefilter window, odd, 5..255"), WHVS_FIELD(bm.prefilter_size))
      .Add(Info("bm_texture_threshold", "", "minimum window texture (OpenCV's units); 0 disables"),
           WHVS_FIELD(bm.texture_threshold));
  return m;
}

#ifdef WHVS_HAVE_MODEL
DisparityMethod WhvsNetMethod() {
  DisparityMethod m;
  m.name = "whvs";
  m.title = "WHVS-Net";
  m.help = "WHVS-Net (the network of src/whvs/model)";
  m.search = DisparitySearch::kGuided;
  m.uncertainty_scale = 3.7;  // the shipped model's; another model needs its own (--uncertainty-scale)
  m.create = [](const DisparityOptions& o) -> std::unique_ptr<DisparityEstimator> {
    return std::make_unique<WhvsEstimator>(o);
  };
  m.check = [](const DisparityOptions& o) { o.whvs.Check(); };
  m.run_identity = [](const DisparityOptions& o) {
    // The weights by content (a model retrained at the same path is another run).
    return nlohmann::json{{"model_fnv1a64", HashHex(HashFile(WhvsEstimator::ResolveModelPath(o.whvs.model)))},
                          {"precision", WhvsEstimator::ResolvePrecision(o)}};
  };
  m.resolve = [](const DisparityOptions& o) {
    DisparityOptions r = o;
    r.whvs.model = WhvsEstimator::ResolveModelPath(o.whvs.model);
    return r;
  };
  m.options
      .Add(Info("model", "--model", "whvs: weights file (default: $WHVS_MODEL or the shipped models/whvsnet.pt)"),
           WHVS_FIELD(whvs.model))
      .Add(Info("device", "--device", "whvs: cpu or cuda"), WHVS_FIELD(whvs.device))
      .Add(Info("precision", "--precision",
                "whvs: convolutions in fp32 or bf16 (bfloat16, CPU); auto = bf16 where the CPU has AVX512-BF16"),
           WHVS_FIELD(whvs.precision))
      .Add(Info("temporal", "!--no-temporal", "whvs: no temporal fusion of t-1, t, t+1 (Eqs. 15-16)"),
           WHVS_FIELD(whvs.temporal))
      .Add(Info("strip_rows", "--strip-rows", "whvs: rows per network pass"), WHVS_FIELD(whvs.strip_rows))
      .Add(Info("parallel", "--parallel",
                "whvs on cpu: strips = a frame's strips on parallel threads, one libtorch thread each (slowed only "
                "in proportion by other processes); ops = libtorch's threads inside one strip at a time (faster on "
                "an idle CPU); auto = strips while other processes kept a quarter core busy during the last frame"),
           WHVS_FIELD(whvs.parallel))
      .Add(Info("left_context", "!--no-left-context",
                "whvs: the network's window starts at the region's left edge, not left of it"),
           WHVS_FIELD(whvs.left_context))
      .Add(Info("key_prior", "!--no-mask-key-prior",
                "whvs with masks: masked pixels are no attention keys, rather than keys with the sea-plane "
                "disparity as cue"),
           WHVS_FIELD(whvs.key_prior))
      .Add(Info("strip_overlap", "--strip-overlap",
                "whvs: rows shared by neighbouring strips (each row is taken from the strip where it is furthest from "
                "an edge)"),
           WHVS_FIELD(whvs.strip_overlap))
      .Add(Info("key_mask_margin", "",
                "whvs with masks: px; the right mask grown by this for the attention keys' matches"),
           WHVS_FIELD(whvs.key_mask_margin))
      .Add(Info("key_prior_radius", "",
                "whvs with masks: px; masked regions holding a disk this wide keep their keys with the sea-plane "
                "disparity as cue (0 = every masked pixel)"),
           WHVS_FIELD(whvs.key_prior_radius));
  return m;
}
#endif

std::vector<DisparityMethod> MakeRegistry() {
  std::vector<DisparityMethod> methods;
  methods.push_back(SgbmMethod());
  methods.push_back(BmMethod());
#ifdef WHVS_HAVE_MODEL
  methods.push_back(WhvsNetMethod());
#endif
  return methods;
}

const std::vector<DisparityMethod>& Registry() {
  static const std::vector<DisparityMethod> methods = MakeRegistry();
  return methods;
}

// Appends option `o` to `table` with `info` (another group).
void AddCopy(OptionTable<DisparityOptions>& table, const Option<DisparityOptions>& o, OptionInfo info) {
  if (o.is_list()) {
    table.AddList(std::move(info), o.list_size, o.get_list, o.set_list);
    return;
  }
  DisparityOptions probe;
  std::visit(
      [&](auto* p) {
        using V = std::decay_t<decltype(*p)>;
        auto ref = o.ref;
        table.Add(info, [ref](DisparityOptions& d) -> V& { return *std::get<V*>(ref(d)); });
      },
      o.ref(probe));
}

OptionTable<DisparityOptions> MakeCommonTable() {
  std::vector<std::string> known;
  for (const DisparityMethod& m : Registry()) known.push_back(m.name + " (" + m.title + ")");
  OptionTable<DisparityOptions> t;
  t.Add(Info("method", "--method", "disparity method: " + Join(known, ", ")), WHVS_FIELD(method))
      .Add(Info("min_disparity", "--min-disparity", "disparity search start, px (with --num-disparities)"),
           WHVS_FIELD(min_disparity))
      .Add(Info("num_disparities", "--num-disparities", "disparity search width, px (default: from sparse matches)"),
           WHVS_FIELD(num_disparities));
  return t;
}

OptionTable<DisparityOptions> MakeOptionTable() {
  OptionTable<DisparityOptions> t;
  for (const Option<DisparityOptions>& o : DisparityCommonOptionTable().options()) AddCopy(t, o, o.info);
  for (const DisparityMethod& m : Registry())
    for (const Option<DisparityOptions>& o : m.options.options()) {
      if (t.Find(o.info.key)) continue;
      std::vector<std::string> titles, names = DisparityMethodsUsing(o.info.key);
      for (const std::string& n : names) titles.push_back(FindDisparityMethod(n).title);
      OptionInfo info = o.info;
      info.group = Join(titles, "/") + " (--method " + Join(names, " or ") + ")";
      AddCopy(t, o, info);
    }
  return t;
}

}  // namespace

const DisparityMethod& FindDisparityMethod(const std::string& name) {
  for (const DisparityMethod& m : Registry())
    if (m.name == name) return m;
  WHVS_THROW("disparity.method: unknown method '", name, "'; known methods: ", Join(DisparityMethodNames(), ", "));
}

std::vector<std::string> DisparityMethodNames() {
  std::vector<std::string> names;
  for (const DisparityMethod& m : Registry()) names.push_back(m.name);
  return names;
}

bool HasDisparityMethod(const std::string& name) {
  for (const DisparityMethod& m : Registry())
    if (m.name == name) return true;
  return false;
}

std::vector<std::string> DisparityMethodsUsing(const std::string& key) {
  std::vector<std::string> names;
  for (const DisparityMethod& m : Registry())
    if (m.options.Find(key)) names.push_back(m.name);
  return names;
}

const OptionTable<DisparityOptions>& DisparityCommonOptionTable() {
  static const OptionTable<DisparityOptions> table = MakeCommonTable();
  return table;
}

const OptionTable<DisparityOptions>& DisparityOptionTable() {
  static const OptionTable<DisparityOptions> table = MakeOptionTable();
  return table;
}

}  // namespace whvs

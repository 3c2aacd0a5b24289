#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "commands.h"
#include "option_cli.h"
#include "whvs/core/logging.h"
#include "whvs/core/parallel.h"
#include "whvs/pipeline/reconstruct.h"
#include "whvs/pipeline/reconstruct_options.h"
#include "whvs/stereo/disparity_method.h"

namespace whvs::cli {

void setup_reconstruct(CLI::App& app, ReconstructCommand& c) {
  AddOptions(app, ReconstructOptionTable(), c.options);
  app.get_option("input")->required();
  app.get_option("--out")->required();
  app.add_flag("--quiet,-q", c.quiet, "no progress output");
  RecordGivenOptions(app, c.given);
}

namespace {

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

// Frames, geometry and grid: each value against its range.
void CheckFramesAndGrid(const ReconstructOptions& o, const GivenOptions& given) {
  if (given("--fps")) CheckValue("--fps", o.sequence.fps, o.sequence.fps > 0, "a finite frame rate > 0 Hz");
  WHVS_CHECK(o.sequence.first >= 0, "--first: must be a frame index >= 0, got ", o.sequence.first);
  WHVS_CHECK(o.sequence.count == -1 || o.sequence.count >= 1, "--count: must be >= 1 (or -1 = all), got ",
             o.sequence.count);
  WHVS_CHECK(o.sequence.step >= 1, "--step: must be >= 1, got ", o.sequence.step);
  if (given("--baseline")) CheckValue("--baseline", o.baseline, o.baseline > 0, "a finite length > 0 m");
  WHVS_CHECK(o.triangulation.stride >= 1, "--stride: must be >= 1 px, got ", o.triangulation.stride);
  if (given("--grid")) {
    const std::vector<double> g = {o.grid_x_min, o.grid_x_max, o.grid_y_min, o.grid_y_max};
    for (double v : g) CheckValue("--grid", v, true, "4 finite extents X_MIN X_MAX Y_MIN Y_MAX");
    WHVS_CHECK(g[0] < g[1] && g[2] < g[3], "--grid: expected X_MIN < X_MAX and Y_MIN < Y_MAX, got ", g[0], " ", g[1],
               " ", g[2], " ", g[3]);
  }
  const bool grid_like = !o.grid_like.empty();
  RefuseUnused(given, "--grid", grid_like, "--grid-like takes the grid (extents and spacing) from its file; give one of them");
  RefuseUnused(given, "--grid-dx", grid_like, "--grid-like takes the grid (extents and spacing) from its file; give one of them");
  const cv::Rect& r = o.triangulation.region;
  if (given("--region") || r != cv::Rect()) {
    const std::string got = std::to_string(r.x) + " " + std::to_string(r.y) + " " + std::to_string(r.x + r.width) +
                            " " + std::to_string(r.y + r.height);
    WHVS_CHECK(r.x >= 0 && r.y >= 0 && r.width > 0 && r.height > 0,
               "--region: expected U0 V0 U1 V1 (px of the rectified reference image) with 0 <= U0 < U1 and "
               "0 <= V0 < V1 (a region of non-zero width and height), got ", got);
  }
  WHVS_CHECK(o.gridding.interpolator == "mean" || o.gridding.interpolator == "idw" || o.gridding.interpolator == "linear",
             "--interpolator: expected mean, idw or linear, got '", o.gridding.interpolator, "'");
}

// The search range.
void CheckSearchRange(const DisparityOptions& d, const GivenOptions& given) {
  if (given("--num-disparities"))
    WHVS_CHECK(d.num_disparities >= 1 && d.num_disparities <= 4096,
               "--num-disparities: must be a search width in [1, 4096] px, got ", d.num_disparities);
  WHVS_CHECK(!given("--min-disparity") || given("--num-disparities"),
             "--min-disparity: needs --num-disparities (the search is [MIN, MIN + NUM) px; without "
             "--num-disparities it is chosen from the images and --min-disparity would do nothing)");
  WHVS_CHECK(std::abs(d.min_disparity) <= 100000, "--min-disparity: must be in [-100000, 100000] px, got ",
             d.min_disparity);
}

// The options of the methods other than the chosen one (their tables in the registry): refused
// naming the flag, as the run would not be what was asked; a --no-X flag of such a method only
// turns off what the chosen method never does: warned of.
void RefuseOtherMethodsOptions(const DisparityMethod& chosen, const GivenOptions& given, bool warn) {
  std::set<std::string> seen;
  for (const std::string& name : DisparityMethodNames()) {
    if (name == chosen.name) continue;
    for (const Option<DisparityOptions>& o : FindDisparityMethod(name).options.options()) {
      if (o.info.flag.empty() || chosen.options.Find(o.info.key) || !seen.insert(o.info.key).second) continue;
      const std::vector<std::string> users = DisparityMethodsUsing(o.info.key);
      std::vector<std::string> titles;
      for (const std::string& u : users) titles.push_back(FindDisparityMethod(u).title);
      const std::string why = Join(titles, "/") + " option, --method " + chosen.name + " does not use it";
      if (o.info.flag[0] == '!') {
        if (warn) WarnUnused(given, OptionFlagName(o.info), true, why);
      } else {
        RefuseUnused(given, OptionFlagName(o.info), true,
                     why + " (leave it out or use --method " + Join(users, " or ") + ")");
      }
    }
  }
}

// The chosen method's own checks (DisparityMethod::check), a field named by its flag
// ("disparity.block_size: ..." -> "--block-size: ...").
void CheckMethodOptions(const DisparityMethod& chosen, const DisparityOptions& d) {
  try {
    chosen.check(d);
  } catch (const Error& e) {
    std::string what = e.what();
    const std::string prefix = "disparity.";
    const size_t colon = what.find(':');
    if (what.compare(0, prefix.size(), prefix) == 0 && colon != std::string::npos) {
      const Option<ReconstructOptions>* o =
          ReconstructOptionTable().Find(what.substr(prefix.size(), colon - prefix.size()));
      if (o && !o->info.flag.empty() && o->info.flag[0] != '!') what = OptionFlagName(o->info) + what.substr(colon);
    }
    throw Error(what);
  }
}

// The command line's values, each against its range (message naming the flag), and the
// options that the other options given make do nothing: value options are refused (the run
// would not be what was asked), --no-X flags of a method that never does X are warned of.
void CheckReconstructCommand(const ReconstructCommand& c, bool warn) {
  const ReconstructOptions& o = c.options;
  const DisparityOptions& d = o.disparity;
  const GivenOptions& given = c.given;
  const std::vector<std::string> methods = DisparityMethodNames();
  WHVS_CHECK(std::find(methods.begin(), methods.end(), d.method) != methods.end(), "--method: expected one of ",
             Join(methods, ", "), " (this build), got '", d.method, "'");
  const DisparityMethod& method = FindDisparityMethod(d.method);

  CheckFramesAndGrid(o, given);
  CheckSearchRange(d, given);
  if (warn)
    WarnUnused(given, "--no-plane-prior", method.search == DisparitySearch::kGuided,
               "--method " + d.method + " never searches about the sea plane");
  RefuseOtherMethodsOptions(method, given, warn);
  if (method.options.Find("strip_rows")) {
    WHVS_CHECK(d.whvs.strip_rows >= 64, "--strip-rows: must be >= 64 rows, got ", d.whvs.strip_rows);
    WHVS_CHECK(d.whvs.strip_overlap >= 0 && 2 * d.whvs.strip_overlap < d.whvs.strip_rows,
               "--strip-overlap: must be >= 0 and less than half of --strip-rows (", d.whvs.strip_rows, "), got ",
               d.whvs.strip_overlap);
  }
  CheckMethodOptions(method, d);

  // Masks.
  // The masked pixels are prepared for the methods that search rows themselves (reconstruct's
  // FrameReconstructor); a dense search about the sea plane drops them instead.
  std::string guided;
  for (const std::string& m : methods)
    if (FindDisparityMethod(m).search == DisparitySearch::kGuided) guided += (guided.empty() ? "" : " or ") + m;
  RefuseUnused(given, "--mask-fill", method.search != DisparitySearch::kGuided,
               "prepares masked pixels for a method that searches rows itself; --method " + d.method +
                   " does not use it" + (guided.empty() ? std::string(" (this build has none)") : " (add --method " + guided + ")"));
  const bool masks = !o.mask.empty() || !o.mask1.empty();
  RefuseUnused(given, "--mask-fill", !masks, "needs a mask (--mask and/or --mask1)");
  RefuseUnused(given, "--mask-drop-margin", !masks, "needs a mask (--mask and/or --mask1)");
  RefuseUnused(given, "--mask-paint-radius", !o.mask_fill, "needs --mask-fill");
  RefuseUnused(given, "--mask-paint-dn", !o.mask_fill, "needs --mask-fill");
}

}  // namespace

int run_reconstruct(ReconstructCommand& c) {
  if (c.quiet) SetLogLevel(LogLevel::kWarning);
  ProcessGroup& group = ProcessGroup::World();
  return RunOnEveryRank(group, [&] {
    CheckReconstructCommand(c, group.rank() == 0);
    const ReconstructSummary s = RunReconstruct(c.options);
    if (group.rank() == 0)
      std::printf("whvs reconstruct: %s -> %s%s\n%s", c.options.input.c_str(), c.options.out.c_str(),
                  MpiRanksNote(group).c_str(), s.Format().c_str());
  });
}

}  // namespace whvs::cli

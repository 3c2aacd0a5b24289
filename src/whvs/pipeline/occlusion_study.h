// `whvs study occlusion` (the driver lives in pipeline/ because it runs synth and reconstruct;
// its metric pieces are eval/occlusion.h): robustness of SV (classical SGBM pipeline) and NN (WHVS-Net) under
// occlusion and in the non-overlapping field of view (paper Fig. 5), on a held-out
// synthetic sequence (a Table 1 preset with sea seed 9001: neither the training sea states
// nor its seeds, see scripts/make-training-data.py).
//
// What it does:
//  1. renders the clean sequence once (`whvs synth`, no occlusion) into the work folder;
//  2. for each pattern (localized, distributed) and ratio, draws one occlusion mask per view
//     (synth/occlusion.h: the occluded fraction of the reconstruction region, the same
//     region in both raw images, seeded per pattern and camera so that the masks of larger
//     ratios contain those of smaller ones), paints it into both raw images of every frame
//     (fill_dn, bright like spray), and reconstructs the painted sequence with each method;
//  3. the non-overlapping field of view (Fig. 5b): both raw images are cropped to the
//     reconstruction region (everything outside it is set to 0), so the left band of the
//     region whose matches lie left of cam1's crop has no correspondence;
//     (the sea plane: each run's own fit by default, see `plane`);
//  4. compares every reconstruction with the SV reconstruction of the clean sequence (the
//     paper's Δη, Fig. 5c) and with the exact surface, over the whole footprint, inside and
//     outside the occluded area;
//  5. writes the table, the error-vs-ratio figure and the per-node error maps of Fig. 5d.
//
// How the methods treat masked pixels:
//  - SV is told the masks (reconstruct --mask / --mask1 with the occluded pixels as "not
//    sea"): no point comes from a masked cam0 pixel or from a cam0 pixel whose match lands on
//    a masked cam1 pixel; the mean-binning grid then has no value in cells without points.
//    For the comparisons the study fills those holes with the harmonic interpolant of the
//    surrounding values (eval/occlusion.h FillHolesHarmonic: interior holes from all sides,
//    edge bands extended from their one side); the table also gives SV's coverage and its
//    errors over the nodes it really measured ("raw"). In the non-overlap case SV is told
//    the crop (masks = the region in both views).
//  - NN with nn_mask = "known" (default) gets the occlusion masks as SV does (`whvs
//    reconstruct --mask --mask1 --mask-fill --mask-cross-fill --mask-drop-margin 8`): a
//    masked pixel whose match by the sea plane the other view keeps shows that view's pixel
//    (nn_mask_cross_fill; stereo/plane_prior.h CrossFillMaskedPixels), the rest a smooth fill
//    (PrepareMaskedPixels; nn_mask_paint_radius > 0: regions that wide painted instead); the
//    attention's value at a masked pixel (or at one whose sea-plane match is masked) is the
//    sea-plane guess (nn_mask_key_prior; without it those pixels are no keys), masked right
//    pixels are no correlation candidates, the encoders' GroupNorm statistics leave them out
//    (stereo/whvs_estimator.h SetMasks); their
//    disparities are dropped, and those within nn_mask_drop_margin px of a masked region that
//    wide too (stereo/photometric.h GrowLargeMaskedRegions), and the holes are filled as SV's
//    (non-overlap: the crop as masks, as SV). With nn_mask = "unknown" it is not told the
//    masks: WHVS-Net sees the painted (or cropped) images and predicts a disparity everywhere;
//    all its points are used (the paper's setting: run on occluded images), and the same hole
//    filling is applied to its grid (it rarely has holes). (The shipped model was trained
//    with painted occluders, train/dataset.h, not on unoccluded data only.)
//
// Areas on the grid (per frame, from the exact surface): a footprint node (gt valid) is
// "occluded" when its exact surface point (x, y, η) projects onto a masked pixel of cam0 or
// of cam1; "visible" is the rest of the footprint. Non-overlap: "band" = footprint nodes
// whose exact point projects outside cam1's crop; "centre" = nodes that project into the
// central centre_fraction (in width and height) of the region in cam0.
//
// Output folder OUT (written as OUT.partial and renamed when complete):
//   study.json           options, the settings (pipeline/occlusion_study_options.h), scene, per
//                        condition and method the masks' ratios and the errors (mean |Δη|
//                        against SV without occlusion, and mean |η − η_true|, RMSE, coverage;
//                        all / occluded / visible), the non-overlap band and centre errors, and
//                        whether the study's goals were met
//   table.csv            the same per (pattern, ratio, method), one row each
//   fig5c_error_vs_ratio.png  mean |Δη| (against SV without occlusion) and mean |η − η_true|
//                        against the ratio: SV-L, SV-D, NN-L, NN-D
//   fig5d_error_maps.png |Δη| of frame 0 for SV and NN: localized and distributed at
//                        map_ratio, and the non-overlapping field of view
//   error_maps.nc        those six maps (m) on the grid (x, y)
//   masks/               the masks (255 = occluded), raw image geometry, per condition and view
//   runs/NAME/           each reconstruction (eta.nc, summary.json, planes.txt)
//   work/                the rendered and painted image sequences (only with keep_work)
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace whvs {

struct OcclusionStudyOptions {
  std::filesystem::path out;                  // output folder (must not exist unless overwrite)
  bool overwrite = false;
  std::string preset = "A1";                  // Table 1 preset of the sea and rig (paper Fig. 5: A1)
  std::filesystem::path scene_file;           // optional scene JSON applied on top of the preset
  long long sea_seed = 9001;                  // sea phases; 9001/9002 are held out from training
  double scale = 1.0;                         // camera resolution factor (focal length, principal
                                              // point and region scaled alike), (0, 1]
  double region_fraction = 1.0;               // the central part of the reconstruction region
                                              // used (width and height), (0, 1]
  int frames = 3;                             // stereo pairs of the sequence
  double fps = 2.0;
  std::vector<std::string> patterns = {"localized", "distributed"};
  std::vector<double> ratios = {0, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30};  // SV; 0 is always added
  std::vector<double> nn_ratios;              // NN, a subset of ratios; empty = ratios
  bool non_overlap = true;                    // the non-overlapping field-of-view case
  // The sea plane of the reconstructions: "fit" = each run fits its own, as `whvs reconstruct`
  // does (occlusions then also bias the plane, as the paper discusses for SV); "clean" = every
  // run uses the plane that SV fitted on the clean sequence (a fixed rig calibrated once on
  // clear images: the occlusions act on the stereo alone); "exact" = the true sea plane.
  std::string plane = "fit";
  bool nn = true;                             // run WHVS-Net (needs libtorch and a model)
  std::string model;                          // WHVS-Net weights; empty = $WHVS_MODEL or models/whvsnet.pt
  bool nn_temporal = true;                    // NN temporal fusion (t-1, t, t+1)
  // What NN knows of the occluders: "known" (default) = the occlusion masks, as SV has them
  // (`whvs reconstruct --mask --mask1 --mask-fill`): the network sees the masked pixels
  // prepared (cross-filled from the other view through the sea plane, the rest a smooth fill),
  // their attention values are the sea-plane guess, they are no correlation candidates and
  // leave the GroupNorm statistics,
  // and their disparities are dropped (with a margin of nn_mask_drop_margin px around wide
  // masked regions), so gridding fills the holes as for SV; "unknown" = the painted images
  // only, as the paper's network.
  std::string nn_mask = "known";
  int nn_mask_paint_radius = 0;               // known: ReconstructOptions::mask_paint_radius
  bool nn_mask_cross_fill = true;             // known: ReconstructOptions::mask_cross_fill
  int nn_mask_drop_margin = 8;                // known: ReconstructOptions::mask_drop_margin
  bool nn_mask_key_prior = true;              // known: DisparityOptions::key_prior
  long long mask_seed = 3;
  double fill_dn = 235;                       // DN painted into occluded pixels
  double map_ratio = 0.15;                    // ratio of the Fig. 5d maps (nearest NN ratio > 0)
  double centre_fraction = 0.5;               // non-overlap "centre": this fraction of the region
  double goal_max_ratio = 0.15;               // the study's goal: NN below SV up to this ratio
  bool keep_work = false;                     // keep the image sequences in OUT/work
  int threads = 0;                            // 0 = all cores
  bool quiet = false;
  void Check() const;                         // throws whvs::Error naming the option
};

// Runs the study; returns study.json's content.
nlohmann::json RunOcclusionStudy(const OcclusionStudyOptions& options);

// A few lines: the table of mean errors per ratio and the non-overlap numbers.
std::string FormatOcclusionStudy(const nlohmann::json& result);

}  // namespace whvs

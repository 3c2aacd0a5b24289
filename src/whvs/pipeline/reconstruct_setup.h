// The setup stage of `whvs reconstruct` (pipeline/reconstruct.h): everything computed once
// before the frame loop, in this order:
//   OpenReconstructInputs   sequence, calibration, image size, reference frame, user masks
//   PrepareRunFolder        OUT.partial fresh or resumed (manifest check), its setup record
//   ResolveExtrinsics       given, rescaled (--baseline) or self-calibrated (rank 0)
//   MakeRectifiedGeometry   rectification, masks in rectified geometry, the region
//   ChooseSearchRange       the disparity search (rank 0; FrameReconstructor rectifies)
//   RunCalibrationPass      planes of up to 12 frames spread through the record (every rank
//                           its share, as pass records)
//   ChooseSeaPlaneAndGrid   mean plane, plane mode, grid (rank 0) -> OUT.partial/setup.json
// Each stage on rank 0 broadcasts its result, so every rank (and every resumed run, from
// setup.json) continues with bit-for-bit the same values.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "whvs/camera/camera.h"
#include "whvs/camera/rectification.h"
#include "whvs/core/parallel.h"
#include "whvs/geometry/gridding.h"
#include "whvs/geometry/plane.h"
#include "whvs/io/sequence.h"
#include "whvs/pipeline/frame_store.h"
#include "whvs/pipeline/reconstruct.h"

namespace whvs {

nlohmann::json PlaneJson(const Plane& p);        // exact (bit patterns)
Plane PlaneFromJson(const nlohmann::json& j);

// ---- inputs --------------------------------------------------------------------------------
struct ReconstructInputs {
  SequenceOptions sequence_options;  // as used: fps from a synth folder's run.json, unpaired kept
  StereoSequence sequence;
  StereoRig rig;                     // the image size set; extrinsics as read (has_extrinsics)
  bool has_extrinsics = false;       // ext_R.xml / ext_T.xml present
  cv::Size image_size;               // the calibration's (SequenceImageSize)
  size_t reference_frame = 0;        // the first frame with both images usable: the disparity search
  cv::Mat user_mask[2];              // cam0, cam1 masks, raw geometry, 0 = not sea (empty: none)
  int frames() const { return int(sequence.frames.size()); }
};
ReconstructInputs OpenReconstructInputs(const ReconstructOptions& o);

// ---- the run folder ------------------------------------------------------------------------
// What the run is: software, input, every recorded option (ReconstructSettingsJson), the
// input frames (paths, sizes, times), the content hashes of the calibration files, masks and
// --grid-like file. A resume needs an equal manifest; the first difference names the option
// ("options.block_size: 13 vs 11").
nlohmann::json ReconstructManifest(const ReconstructOptions& o, const StereoSequence& sequence);
struct RunFolder {
  std::filesystem::path partial;     // OUT.partial
  nlohmann::json manifest;           // what the run is (options, inputs)
  nlohmann::json resumed_setup;      // setup.json of an interrupted run (null: compute)
  bool fresh = false;                // created by this run
};
// Resumes OUT.partial when its manifest equals this run's, else discards it (--restart,
// --overwrite, or a stale folder) or refuses; rank 0 decides, every rank gets the result.
RunFolder PrepareRunFolder(ProcessGroup& group, const ReconstructOptions& o, const ReconstructInputs& in);
// After an error on rank 0: the partial folder goes when no frame was recorded in it (nothing
// to lose), else it stays for a rerun.
void KeepOrRemovePartial(const RunFolder& run, int nframes, int rank);

// ---- extrinsics ----------------------------------------------------------------------------
struct Extrinsics {
  Rigid3 cam1_from_cam0;
  bool self_calibrated = false;
  nlohmann::json record;             // exact, as stored in setup.json
};
Extrinsics ResolveExtrinsics(ProcessGroup& group, const ReconstructOptions& o, const ReconstructInputs& in,
                             const nlohmann::json& resumed_setup);

// ---- rectified geometry --------------------------------------------------------------------
struct RectifiedGeometry {
  Rectification rect;
  bool swap = false;                 // the left (reference) camera is cam1
  cv::Size image_size;
  cv::Mat mask_left, mask_right;     // the user masks as left / right rectified views (empty: none)
  cv::Mat drop_left, drop_right;     // what drops disparities: grown by --mask-drop-margin
  cv::Mat in_view;                   // rectified left pixels that come from inside the raw image
  cv::Mat inside;                    // in_view and the user's mask
  TriangulationOptions triangulation;  // with the region resolved
  cv::Rect band;                     // the region's rows, full width: the plane-prior fits
  // With write_masks: for each raw pixel of the reference (left) camera, its rectified
  // coordinates (cv::remap maps from the rectified left image to the raw one).
  cv::Mat raw_from_rect_x, raw_from_rect_y;
  int left_camera = 0;               // 0 or 1: the reference camera (swap)
};
RectifiedGeometry MakeRectifiedGeometry(const ReconstructOptions& o, const StereoRig& rig,
                                        const ReconstructInputs& in);

// ---- what the setup fixes for the frame loop -----------------------------------------------
struct ReconstructSetup {
  DisparityOptions disparity;        // the search range set
  bool plane_prior = false;          // residual search about the sea plane's disparity
  std::vector<int> pass_frames;      // the calibration pass
  Plane mean_plane;
  double spread_deg = 0;             // per-frame normals from their mean
  std::string mode;                  // "sequence" or "frame"
  GridSpec grid;
  std::vector<double> pass_seconds;  // rectify, disparity, triangulate, plane of the pass
  double focus_sigma0 = 0;           // > 0 right view blurred, < 0 left
  bool cache_all = false;            // the pass kept every frame (record of <= 12 frames)
  nlohmann::json record;             // setup.json as written
};
// The frames of the calibration pass: up to 12 spread through the record.
std::vector<int> CalibrationPassFrames(int nframes);
// The setup of a record (setup.json) as the frame loop uses it.
ReconstructSetup SetupFromRecord(const nlohmann::json& record, const DisparityOptions& disparity, bool plane_prior);
// Writes / reads setup.json with the checksum of its content (a damaged or edited file is refused).
void WriteSetupRecord(const std::filesystem::path& path, nlohmann::json s);
nlohmann::json ReadSetupRecord(const std::filesystem::path& path);

// ---- the stages that reconstruct frames (pipeline/frame_reconstructor.h) -------------------
class FrameReconstructor;
struct FrameData;

// The disparity search range (rank 0, on the reference frame; a resumed run's from its
// setup.json, returned whole). JSON: min_disparity, num_disparities, focus_sigma0; the range
// is set in *disparity. plane_prior: a residual range about the sea plane's disparity;
// guided: the method searches rows itself (a sparse range only); else a full range.
nlohmann::json ChooseSearchRange(ProcessGroup& group, const ReconstructInputs& in, const RunFolder& run,
                                 const RectifiedGeometry& geometry, bool plane_prior, bool guided,
                                 FrameReconstructor& frames, DisparityOptions* disparity);
// This rank's share of the calibration pass as records in OUT.partial/pass; the frames it
// computed are kept in `cache` (when it is sized to the record) for the frame loop.
void RunCalibrationPass(const ReconstructOptions& o, const RunFolder& run, const std::vector<int>& pass_frames,
                        int rank, int ranks, int nframes, FrameReconstructor& frames, std::vector<FrameData>* cache);
// From the pass records (rank 0): the mean plane and plane mode, the grid; writes setup.json.
nlohmann::json ChooseSeaPlaneAndGrid(const ReconstructOptions& o, const RunFolder& run, const nlohmann::json& range,
                                     const Extrinsics& extrinsics, const std::vector<int>& pass_frames,
                                     const DisparityOptions& disparity, bool cache_all);

}  // namespace whvs

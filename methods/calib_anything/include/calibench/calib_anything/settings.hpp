#pragma once
// Settings of Calib-Anything (Luo, Yan, Li 2023; public code OpenCalib/CalibAnything).
//
// The in-class defaults below are the only defaults: YAML only overrides them. Every length is
// in metres and every angle in degrees at this edge (they are converted to radians inside).
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace calibench::calib_anything {

/// Where the image masks come from.
enum class MaskSource {
  kBuiltin,      ///< OpenCV graph-based segmentation (the default when no SAM masks are given)
  kSam,          ///< Segment Anything automatic masks read from a folder (see masks.hpp)
  kGroundTruth,  ///< Frame::instance_mask from the renderer (synthetic data only)
};

/// Built-in segmenter: Felzenszwalb-Huttenlocher graph segmentation (OpenCV ximgproc) on a
/// smoothed image, then small regions merged into their most similar neighbour. Tuned on
/// KITTI-sized images (1242x375) to give a few dozen object-level regions, as SAM does.
/// The built-in segmenter's over-segmentation before the colour merging.
enum class SegmenterAlgorithm {
  kGraph,  ///< Felzenszwalb-Huttenlocher graph segmentation (ximgproc), sigma / k / min_size
  kSlic,   ///< SLIC superpixels (ximgproc, SLICO variant) of region_size pixels
  kSeeds,  ///< SEEDS superpixels (ximgproc), W*H / region_size^2 of them
  kLsc,    ///< LSC superpixels (ximgproc) of region_size pixels
};

struct SegmenterSettings {
  SegmenterAlgorithm algorithm = SegmenterAlgorithm::kGraph;
  int region_size = 25;  ///< superpixel size (slic, seeds, lsc), pixels
  /// A hierarchy: for each k listed, one more graph segmentation (same sigma, min_size and
  /// merging) whose regions are added as overlapping masks (a pixel keeps up to four).
  std::vector<double> hierarchy_k;
  double sigma = 0.8;                ///< Gaussian pre-smoothing of the graph segmentation (pixels)
  double k = 150.0;                  ///< scale parameter: larger gives larger regions
  int min_size = 400;                ///< minimum region size inside the graph segmentation (pixels)
  double min_area_fraction = 0.001;  ///< regions smaller than this share of the image merge
  double merge_color_distance = 8.0;  ///< merge neighbours whose mean Lab colours are closer
  int max_masks = 255;                ///< as the public code: at most 255 masks
  /// Cut large regions to a band along their edges, as the public code's processed_mask.py
  /// does to SAM masks (see cut_large_masks_to_edge_band).
  bool edge_band = true;
};

/// Point-cloud preprocessing (paper section 3.2, public code ProcessPointcloud/Segment_pc).
struct PreprocessSettings {
  double voxel_leaf_m = 0.1;          ///< voxel grid leaf (paper: 0.1 m)
  int normal_k = 40;                  ///< k nearest neighbours for PCL normals (paper: 40)
  double crop_margin_px = 20.0;       ///< extra image margin for the search-range crop
  double min_depth_m = 0.5;           ///< points nearer than this to the camera are dropped
  double plane_distance_m = 0.2;      ///< RANSAC inlier distance (public code: 0.2)
  double plane_normal_weight = 0.2;   ///< SACMODEL_NORMAL_PLANE normal weight (public code)
  int plane_max_iterations = 3000;    ///< RANSAC iterations per plane (public code)
  int min_plane_points = 1000;        ///< stop extracting planes below this many inliers
  int max_planes = 12;                ///< hard cap on planes (the public code has none)
  double cluster_tolerance_m = 0.25;  ///< Euclidean clustering distance (KITTI example)
  int min_cluster_points = 50;        ///< smallest cluster (public code: 50)
  int max_cluster_points = 10000;     ///< largest cluster (public code: 10000)
  int min_points = 200;               ///< fewer points after the crop: recorded failure
};

/// Which consistency objective.
enum class ScoreForm {
  kPaper,  ///< maximise w_n N + w_i I + w_s S (paper, eq. 4)
  kCode,   ///< minimise 2 - w_n N - w_i I - w_s S - w_m #masks (public code, CalScore)
  /// calibench's: maximise w_n N + w_i I + w_s S + w_c C, masks weighted by `mask_weight`
  /// (not by their point count), C the cluster-to-mask consistency (see README, "Score").
  kBalanced,
};

/// How masks are weighted in the mean over masks (form: balanced only; the paper and the
/// public code weight by point count).
enum class MaskWeight {
  kPoints,  ///< by point count (paper)
  kSqrt,    ///< by the square root of the point count: large masks weigh less
  kEqual,   ///< every scored mask the same
};

/// How the segment term S is measured (issue 26).
enum class SegmentTerm {
  /// The paper's: per mask, sum_k c_k 0.5^k / sum_k c_k over its sorted 3D-segment counts,
  /// averaged over masks. It is 1 whenever each mask holds one segment, also when one plane
  /// fills every mask.
  kPaper,
  /// Normalised mutual information between the mask and the 3D segment of the points in scored
  /// masks, I(M; S) / sqrt(H(M) H(S)): 1 when masks and segments determine each other, 0 when
  /// one segment fills all the masks.
  kNmi,
};

/// How the normal consistency of a mask is measured.
enum class NormalTerm {
  /// mean over all point pairs of (n_i . n_j)^2 = ||sum n n^T||_F^2 / N^2: exact in O(N) from
  /// each mask's normal scatter matrix (calibench's default, see README).
  kSquared,
  /// mean over all point pairs of |n_i . n_j| as the public code: O(N^2) per mask, kept for
  /// faithfulness checks only (the fast evaluator falls back to the direct one).
  kAbsolute,
};

struct ScoreWeights {
  double normal = 0.3;
  double intensity = 0.3;
  double segment = 0.4;
  double mask_count = 0.0;  ///< per scored mask (only the code form uses one)
  /// Cluster-to-mask consistency C (form: balanced only): per PCL Euclidean cluster, the
  /// segment-consistency formula over the masks its points fall in (one mask: 1).
  double cluster = 0.0;
};

struct ScoreSettings {
  ScoreForm form = ScoreForm::kPaper;
  NormalTerm normal_term = NormalTerm::kSquared;
  SegmentTerm segment_term = SegmentTerm::kNmi;  ///< profile paper: kPaper
  ScoreWeights paper_weights{0.3, 0.3, 0.4, 0.0};    ///< paper: 0.3 N + 0.3 I + 0.4 S
  ScoreWeights code_weights{0.3, 0.2, 0.5, 0.0001};  ///< public code's CalScore
  ScoreWeights balanced_weights{0.3, 0.3, 0.4, 0.0, 0.3};  ///< form: balanced
  MaskWeight mask_weight = MaskWeight::kSqrt;             ///< form: balanced
  /// Masks with fewer pixels are ignored: min(H*W / min_mask_pixels_divisor, 2000) (code).
  double min_mask_pixels_divisor = 1200.0;
  int min_mask_pixels_cap = 2000;
  int min_points_per_mask = 10;  ///< a mask needs this many points to be scored (code)
  double min_mask_fill = 0.1;    ///< ... and this share of its expected points (code)
  /// Rows used to estimate the points per pixel at T_init, as shares of the image height.
  double point_range_top = 0.0;
  double point_range_bottom = 1.0;
  /// Early rejection: the 10% band of rows above point_range_bottom must hold this share of
  /// the points expected there at T_init (the public code's n_bottom test), else the pose is
  /// rejected before any mask statistics are gathered.
  double bottom_band_min_ratio = 0.1;
  /// Early rejection: a pose projecting fewer points than this share of T_init's is rejected.
  double min_projected_ratio = 0.6;
  /// Rejection: a pose whose scored masks hold fewer than this share of the points T_init's
  /// scored masks hold is rejected (0: off). Without it a pose far off can win by letting
  /// most masks fail the fill test, the few left being consistent (see README).
  double min_scored_ratio = 0.0;
  /// Coverage (issue 26; 0: off, the paper's score): a frame's weighted score is multiplied by
  /// min(1, scored / (coverage_tolerance * scored at T_init))^coverage_exponent, where
  /// "scored" counts the points in scored masks. A pose that keeps its masks consistent by
  /// losing points from them (out of the image, or masks that fail the fill test) pays for
  /// the points it lost instead of passing or failing a hard cut.
  double coverage_exponent = 1.0;  ///< profile paper: 0
  double coverage_tolerance = 0.85;
};

enum class Schedule {
  kPaper,         ///< rotation grid, finer rotation grid, random refinement of all six
  kRandomRounds,  ///< public code: random rounds whose range shrinks (rot / 2, trans / 1.5)
  /// calibench's: a coarse rotation grid wide enough for 10 deg starts, the best few distinct
  /// hypotheses each refined (translation grid, rotation grid, shrinking random rounds), the
  /// best refined one kept (see README, "Search").
  kCoarseToFine,
};

struct SearchSettings {
  Schedule schedule = Schedule::kCoarseToFine;  ///< profile paper: kPaper
  /// Search half-ranges when the context does not give the decalibration range.
  double rotation_range_deg = 5.0;
  double translation_range_m = 0.5;
  /// Paper stage 1: rotation grid of +-range with this many steps per side (5 deg / 0.5 deg).
  int coarse_half_steps = 10;
  /// Paper stage 2: +-fine_half_width x coarse step in steps of fine_step x coarse step
  /// (0.9 deg and 0.15 deg for a 0.5 deg coarse step).
  double fine_half_width = 1.8;
  double fine_step = 0.3;
  /// Paper stage 3: random samples of all six parameters. Translation rounds start at the
  /// translation range and halve down to random_translation_m; rotation is +-random_rotation
  /// (in coarse steps: 0.3 deg for a 0.5 deg coarse step).
  int random_samples = 1000;
  double random_rotation = 0.6;
  double random_translation_m = 0.1;
  /// ... after which rotation and translation ranges halve together down to this.
  double random_min_translation_m = 0.025;
  /// Paper stage 3 is followed by one more fine rotation grid at the refined translation.
  bool final_rotation_grid = true;
  /// Public code's schedule: samples per round, start ranges (range + 0.5 deg, + 0.05 m),
  /// shrink factors, and the rotation range at which it stops (0.3 deg).
  int rounds_samples = 4000;
  double rounds_rotation_shrink = 2.0;
  double rounds_translation_shrink = 1.5;
  double rounds_stop_rotation_deg = 0.3;
  /// Optional coarse-to-fine pyramid for the grid stages: score every pose on every
  /// pyramid_stride-th point, keep the best pyramid_keep poses, rescore those on all points.
  /// 1 turns it off (identical scores to the direct evaluation).
  int pyramid_stride = 1;
  int pyramid_keep = 64;
  /// A stage moves to its best candidate only when that beats the current pose's objective by
  /// more than this divided by the number of frames scored jointly (0: any gain, as the
  /// paper). On a single real frame the score is nearly flat along some directions
  /// (translation along the optical axis: < 0.001 over 0.3 m) and gains below ~0.003 are
  /// noise; without the margin the random rounds drift along them (see README, "Real frames").
  double min_improvement = 0.003;
  /// schedule: coarse-to-fine. Stage 1: rotation grid of +-c2f_rotation_range_deg in
  /// c2f_rotation_step_deg steps at the initial translation (scored on every
  /// c2f_stride-th point), the best c2f_keep poses at least c2f_min_separation_deg apart kept.
  /// Each is refined: translation grid +-translation range in c2f_translation_step_m steps,
  /// rotation grid +-c2f_rotation_step_deg in its thirds, then c2f_rounds random rounds of
  /// c2f_samples samples whose ranges halve. The refined hypothesis that scores best wins.
  double c2f_rotation_range_deg = 12.0;
  double c2f_rotation_step_deg = 2.0;
  int c2f_stride = 4;
  int c2f_keep = 6;
  double c2f_min_separation_deg = 3.0;
  double c2f_translation_step_m = 0.25;
  int c2f_rounds = 5;
  int c2f_samples = 400;
  /// Polish of the winning hypothesis (0: off): a translation grid of +-c2f_polish_half_steps
  /// steps of c2f_polish_step_m, a rotation grid +-3 steps of c2f_rotation_step_deg / 9, and
  /// two random rounds. Without it the winner's translation rests where the 0.25 m grid and
  /// the halving rounds left it, 10-30 cm off along the optical axis on sim (issue 26).
  double c2f_polish_step_m = 0.05;
  int c2f_polish_half_steps = 5;
  int threads = 0;  ///< OpenMP threads (0: all cores)
};

/// Edge refinement after the search (issue 26; calibench's addition, see edge_refine.hpp): the
/// scan's depth edges against the image's Canny edges, maximised over rotation and the
/// translation across the optical axis, from the search's result.
struct EdgeRefineSettings {
  bool enabled = false;
  double blur_px = 1.0;                      ///< Gaussian blur sigma before Canny (0: none)
  double canny_low = 50.0, canny_high = 150.0;
  double sigma_px = 3.0;                     ///< width of the edge field G
  double jump_m = 0.5;                       ///< depth edge: a ring neighbour this much farther
  double jump_rel = 0.1;                     ///< ... and this share of the near range farther
  std::vector<double> ring_elevations_deg;   ///< the LiDAR's beams (empty: the HDL-64E's)
  double firings_per_revolution = 2083.0;    ///< azimuth step of the rings (HDL-64E)
  /// Depth edges that continue on their near side for this many ring neighbours without
  /// another jump (core's DepthEdgeSettings::min_smooth_run; 0: every jump, foliage included).
  int min_smooth_run = 3;
  int sample_stride = 8;                     ///< every k-th point for the contrast's baseline
  double rotation_range_deg = 3.0;           ///< first round's half-range
  double translation_range_m = 0.3;
  bool hold_optical_axis = true;             ///< z of the correction held at 0
  int rounds = 2;                            ///< ranges halve every round
  int samples = 400;                         ///< per round
  int min_edge_points = 50;                  ///< per frame, in the image
  double min_improvement = 0.002;            ///< contrast units
};

/// Which defaults the settings start from (issue 26). `calibench` (the default): the segment
/// term as mutual information, the coverage factor and the coarse-to-fine schedule, which beat
/// the paper's score and schedule on sim and on real frames from 10 deg / 0.5 m (README,
/// "Issue 26"). `paper`: the paper's score (segment term, no coverage factor) and its schedule.
/// Any setting given explicitly overrides the profile's.
enum class Profile {
  kCalibench,
  kPaper,
};

struct CalibAnythingSettings {
  Profile profile = Profile::kCalibench;
  MaskSource masks = MaskSource::kBuiltin;
  std::string sam_dir;         ///< folder of SAM masks (masks: sam), one sub-folder per frame id
  bool sam_edge_band = false;  ///< apply processed_mask.py's edge band to raw SAM masks
  SegmenterSettings segmenter;
  PreprocessSettings preprocess;
  ScoreSettings score;
  SearchSettings search;
  EdgeRefineSettings edge_refine;
};

/// The paper's score and schedule (profile: paper), other settings at their defaults.
CalibAnythingSettings paper_settings();

/// Overrides the defaults (those of `profile:`, when given) from a YAML map. Unknown keys and bad values throw ConfigError
/// naming the key.
CalibAnythingSettings settings_from_yaml(const YAML::Node& node);
/// Every setting, for provenance (round-trips through settings_from_yaml).
YAML::Node settings_to_yaml(const CalibAnythingSettings& settings);

std::string to_string(MaskSource source);
std::string to_string(SegmenterAlgorithm algorithm);
std::string to_string(ScoreForm form);
std::string to_string(NormalTerm term);
std::string to_string(MaskWeight weight);
std::string to_string(SegmentTerm term);
std::string to_string(Profile profile);
std::string to_string(Schedule schedule);

}  // namespace calibench::calib_anything

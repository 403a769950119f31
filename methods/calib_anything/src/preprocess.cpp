#include "calibench/calib_anything/preprocess.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <pcl/common/common.h>
#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
#include <pcl/segmentation/sac_segmentation.h>

namespace calibench::calib_anything {

std::vector<std::size_t> crop_to_search_range(const PointCloud& cloud, const CameraModel& camera,
                                              const SE3& T_init, double rotation_range_rad,
                                              double translation_range_m, double margin_px,
                                              double min_depth_m) {
  // A pose within the range turns a camera-frame direction by at most the rotation plus
  // asin(t / |q|) for the translation. The per-axis view angles are bounded with a 1.5 safety
  // factor (they are not exactly geodesic), plus a pixel margin.
  const double ax_lo = std::atan2(-0.5 - margin_px - camera.cx, camera.fx);
  const double ax_hi = std::atan2(camera.width - 0.5 + margin_px - camera.cx, camera.fx);
  const double ay_lo = std::atan2(-0.5 - margin_px - camera.cy, camera.fy);
  const double ay_hi = std::atan2(camera.height - 0.5 + margin_px - camera.cy, camera.fy);
  const Mat3 R = T_init.linear();
  const Vec3 t = T_init.translation() + camera.offset;
  std::vector<std::size_t> keep;
  keep.reserve(cloud.size() / 3);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const LidarPoint& p = cloud.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    const Vec3 q = R * Vec3(p.x, p.y, p.z) + t;
    const double r = q.norm();
    if (r < min_depth_m + translation_range_m) continue;
    const double margin =
        1.5 * (rotation_range_rad + std::asin(std::min(1.0, translation_range_m / r)));
    const double ax = std::atan2(q.x(), q.z());
    const double ay = std::atan2(q.y(), q.z());
    if (ax >= ax_lo - margin && ax <= ax_hi + margin && ay >= ay_lo - margin &&
        ay <= ay_hi + margin && q.z() > -translation_range_m) {
      keep.push_back(i);
    }
  }
  return keep;
}

namespace {

using Cloud = pcl::PointCloud<pcl::PointXYZI>;
using Normals = pcl::PointCloud<pcl::Normal>;

// The kept points, intensity normalised by its maximum over them (paper; public code).
Cloud::Ptr normalised_points(const PointCloud& cloud, const std::vector<std::size_t>& kept) {
  float max_intensity = 0.0f;
  for (std::size_t i : kept) max_intensity = std::max(max_intensity, cloud.points[i].intensity);
  const float scale = max_intensity > 0.0f ? 1.0f / max_intensity : 1.0f;
  Cloud::Ptr cropped(new Cloud);
  cropped->reserve(kept.size());
  for (std::size_t i : kept) {
    const LidarPoint& p = cloud.points[i];
    pcl::PointXYZI q;
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    q.intensity = std::isfinite(p.intensity) ? std::clamp(p.intensity * scale, 0.0f, 1.0f) : 0.0f;
    cropped->push_back(q);
  }
  return cropped;
}

// Voxel grid of leaf `leaf_m` into `voxels`; false where the grid would overflow. PCL's
// VoxelGrid silently returns the input when the grid would overflow its 32-bit voxel index;
// the crop keeps the extent small, and this check makes it explicit.
bool voxel_downsample(const Cloud::Ptr& cropped, double leaf_m, Cloud& voxels) {
  pcl::PointXYZI lo, hi;
  pcl::getMinMax3D(*cropped, lo, hi);
  const double cells = (std::floor((hi.x - lo.x) / leaf_m) + 1) *
                       (std::floor((hi.y - lo.y) / leaf_m) + 1) *
                       (std::floor((hi.z - lo.z) / leaf_m) + 1);
  if (!(cells < 2.0e9)) return false;
  pcl::VoxelGrid<pcl::PointXYZI> grid;
  const float leaf = static_cast<float>(leaf_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setInputCloud(cropped);
  grid.filter(voxels);
  return true;
}

// Normals from k nearest neighbours; points whose neighbourhood is degenerate (NaN normal)
// are dropped rather than passed to RANSAC. The points with a normal go to `pts`, `nrm`.
void points_with_normals(const Cloud::Ptr& voxels, int normal_k, Cloud& pts, Normals& nrm) {
  pcl::search::KdTree<pcl::PointXYZI>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZI>);
  Normals::Ptr normals(new Normals);
  pcl::NormalEstimationOMP<pcl::PointXYZI, pcl::Normal> estimator;
  estimator.setSearchMethod(tree);
  estimator.setKSearch(normal_k);
  estimator.setInputCloud(voxels);
  estimator.compute(*normals);
  for (std::size_t i = 0; i < voxels->size(); ++i) {
    const pcl::Normal& n = (*normals)[i];
    if (!std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) || !std::isfinite(n.normal_z))
      continue;
    pts.push_back((*voxels)[i]);
    nrm.push_back(n);
  }
}

// Repeated RANSAC planes (normal-weighted), largest first, while they have enough inliers:
// plane k's points get segment k. Returns the points in no plane.
pcl::IndicesPtr segment_planes(const Cloud::Ptr& pts, const Normals::Ptr& nrm,
                               const PreprocessSettings& s, std::vector<int>& segment,
                               int& n_planes) {
  pcl::SACSegmentationFromNormals<pcl::PointXYZI, pcl::Normal> sac;
  sac.setOptimizeCoefficients(true);
  sac.setModelType(pcl::SACMODEL_NORMAL_PLANE);
  sac.setNormalDistanceWeight(s.plane_normal_weight);
  sac.setMethodType(pcl::SAC_RANSAC);
  sac.setMaxIterations(s.plane_max_iterations);
  sac.setDistanceThreshold(s.plane_distance_m);
  sac.setInputCloud(pts);
  sac.setInputNormals(nrm);
  pcl::IndicesPtr remaining(new pcl::Indices(pts->size()));
  for (std::size_t i = 0; i < pts->size(); ++i) (*remaining)[i] = static_cast<int>(i);
  for (int plane = 0; plane < s.max_planes; ++plane) {
    if (remaining->size() < static_cast<std::size_t>(std::max(3, s.min_plane_points))) break;
    pcl::PointIndices inliers;
    pcl::ModelCoefficients coefficients;
    sac.setIndices(remaining);
    sac.segment(inliers, coefficients);
    if (inliers.indices.size() < static_cast<std::size_t>(s.min_plane_points)) break;
    for (int idx : inliers.indices) segment[idx] = n_planes;
    ++n_planes;
    pcl::IndicesPtr rest(new pcl::Indices);
    rest->reserve(remaining->size() - inliers.indices.size());
    for (int idx : *remaining)
      if (segment[idx] < 0) rest->push_back(idx);
    remaining = rest;
  }
  return remaining;
}

// Euclidean clustering of the points in no plane: cluster k gets segment first_id + k.
void segment_clusters(const Cloud::Ptr& pts, const pcl::IndicesPtr& remaining,
                      const PreprocessSettings& s, int first_id, std::vector<int>& segment,
                      int& n_clusters) {
  if (remaining->size() < static_cast<std::size_t>(s.min_cluster_points)) return;
  pcl::search::KdTree<pcl::PointXYZI>::Ptr ctree(new pcl::search::KdTree<pcl::PointXYZI>);
  ctree->setInputCloud(pts);
  pcl::EuclideanClusterExtraction<pcl::PointXYZI> ec;
  ec.setClusterTolerance(s.cluster_tolerance_m);
  ec.setMinClusterSize(s.min_cluster_points);
  ec.setMaxClusterSize(s.max_cluster_points);
  ec.setSearchMethod(ctree);
  ec.setInputCloud(pts);
  ec.setIndices(remaining);
  std::vector<pcl::PointIndices> clusters;
  ec.extract(clusters);
  for (const auto& c : clusters) {
    const int id = first_id + n_clusters;
    for (int idx : c.indices) segment[idx] = id;
    ++n_clusters;
  }
}

}  // namespace

PreparedCloud preprocess_cloud(const PointCloud& cloud, const CameraModel& camera,
                               const SE3& T_init, double rotation_range_rad,
                               double translation_range_m, const PreprocessSettings& s) {
  PreparedCloud out;
  out.n_input = cloud.size();
  const std::vector<std::size_t> kept =
      crop_to_search_range(cloud, camera, T_init, rotation_range_rad, translation_range_m,
                           s.crop_margin_px, s.min_depth_m);
  out.n_cropped = kept.size();
  if (kept.size() < static_cast<std::size_t>(std::max(s.min_points, s.normal_k + 1))) {
    out.failure = fmt::format(
        "only {} of {} LiDAR points can project into the image over the search range (need {})",
        kept.size(), cloud.size(), std::max(s.min_points, s.normal_k + 1));
    return out;
  }
  const Cloud::Ptr cropped = normalised_points(cloud, kept);
  Cloud::Ptr voxels(new Cloud);
  if (!voxel_downsample(cropped, s.voxel_leaf_m, *voxels)) {
    out.failure = fmt::format("point cloud extent too large for a {} m voxel grid", s.voxel_leaf_m);
    return out;
  }
  out.n_voxels = voxels->size();
  if (voxels->size() < static_cast<std::size_t>(std::max(s.min_points, s.normal_k + 1))) {
    out.failure =
        fmt::format("only {} points left after {} m voxel downsampling (need {})", voxels->size(),
                    s.voxel_leaf_m, std::max(s.min_points, s.normal_k + 1));
    return out;
  }
  Cloud::Ptr pts(new Cloud);
  Normals::Ptr nrm(new Normals);
  points_with_normals(voxels, s.normal_k, *pts, *nrm);
  if (pts->size() < static_cast<std::size_t>(s.min_points)) {
    out.failure =
        fmt::format("only {} points have a valid normal (need {})", pts->size(), s.min_points);
    return out;
  }

  std::vector<int> segment(pts->size(), -1);
  const pcl::IndicesPtr remaining = segment_planes(pts, nrm, s, segment, out.n_planes);
  segment_clusters(pts, remaining, s, out.n_planes, segment, out.n_clusters);

  out.points.resize(pts->size());
  for (std::size_t i = 0; i < pts->size(); ++i) {
    const auto& p = (*pts)[i];
    const auto& n = (*nrm)[i];
    out.points[i] = {p.x, p.y, p.z, n.normal_x, n.normal_y, n.normal_z, p.intensity, segment[i]};
  }
  if (out.n_segments() == 0) {
    out.failure = "3D segmentation found no plane and no cluster (degenerate point cloud)";
  }
  return out;
}

}  // namespace calibench::calib_anything

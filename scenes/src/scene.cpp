#include "calibench/scenes/scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <fmt/format.h>

#include "calibench/core/error.hpp"

namespace calibench::scenes {

namespace {

struct ClassName {
  SemanticClass c;
  const char* name;
};
constexpr std::array<ClassName, 14> kClassNames{{
    {SemanticClass::kUnlabeled, "unlabeled"},
    {SemanticClass::kCar, "car"},
    {SemanticClass::kRoad, "road"},
    {SemanticClass::kParking, "parking"},
    {SemanticClass::kSidewalk, "sidewalk"},
    {SemanticClass::kOtherGround, "other-ground"},
    {SemanticClass::kBuilding, "building"},
    {SemanticClass::kFence, "fence"},
    {SemanticClass::kLaneMarking, "lane-marking"},
    {SemanticClass::kVegetation, "vegetation"},
    {SemanticClass::kTrunk, "trunk"},
    {SemanticClass::kTerrain, "terrain"},
    {SemanticClass::kPole, "pole"},
    {SemanticClass::kTrafficSign, "traffic-sign"},
}};

}  // namespace

std::string class_name(SemanticClass c) {
  for (const ClassName& entry : kClassNames)
    if (entry.c == c) return entry.name;
  return "unlabeled";
}

SemanticClass parse_class(const std::string& name) {
  std::string valid;
  for (const ClassName& entry : kClassNames) {
    if (name == entry.name) return entry.c;
    valid += (valid.empty() ? "" : ", ") + std::string(entry.name);
  }
  throw ConfigError(fmt::format("unknown semantic class '{}'; expected one of: {}", name, valid));
}

void Mesh::append(const Mesh& other) {
  const bool keep_normals = (normals.size() == vertices.size() || vertices.empty()) &&
                            other.normals.size() == other.vertices.size();
  const bool keep_uvs = (uvs.size() == vertices.size() || vertices.empty()) &&
                        other.uvs.size() == other.vertices.size();
  const auto offset = static_cast<std::uint32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  if (keep_normals)
    normals.insert(normals.end(), other.normals.begin(), other.normals.end());
  else
    normals.clear();
  if (keep_uvs)
    uvs.insert(uvs.end(), other.uvs.begin(), other.uvs.end());
  else
    uvs.clear();
  triangles.reserve(triangles.size() + other.triangles.size());
  for (const auto& tri : other.triangles)
    triangles.emplace_back(tri[0] + offset, tri[1] + offset, tri[2] + offset);
}

void Mesh::transform(const SE3& T, double scale) {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Vec3f t = T.translation().cast<float>();
  const auto s = static_cast<float>(scale);
  for (Vec3f& v : vertices) v = R * (s * v) + t;
  for (Vec3f& n : normals) n = (R * n).normalized();
}

// ---- Trajectory ------------------------------------------------------------------------------

Trajectory Trajectory::stationary(const SE3& T_world_vehicle) {
  Trajectory trajectory;
  trajectory.keyframes_ = {StampedPose{0.0, T_world_vehicle}};
  return trajectory;
}

Trajectory Trajectory::from_poses(std::vector<StampedPose> poses) {
  if (poses.empty()) throw ConfigError("trajectory: at least one pose is needed");
  for (std::size_t i = 1; i < poses.size(); ++i)
    if (!(poses[i].time > poses[i - 1].time))
      throw ConfigError(fmt::format(
          "trajectory: pose times must strictly increase (pose {} at {} s follows {} s)", i,
          poses[i].time, poses[i - 1].time));
  Trajectory trajectory;
  trajectory.keyframes_ = std::move(poses);
  return trajectory;
}

namespace {

// Uniform Catmull-Rom segment between p1 and p2 at u in [0, 1], and its derivative.
Vec3 catmull_rom(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, double u) {
  const double u2 = u * u, u3 = u2 * u;
  return 0.5 * ((2.0 * p1) + (-p0 + p2) * u + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u2 +
                (-p0 + 3.0 * p1 - 3.0 * p2 + p3) * u3);
}

constexpr int kSamplesPerSegment = 64;

}  // namespace

Trajectory Trajectory::from_spline(std::vector<Vec3> control_points, double speed_mps,
                                   double start_time) {
  if (control_points.size() < 2)
    throw ConfigError("trajectory: a spline needs at least two control points");
  if (!(speed_mps > 0.0))
    throw ConfigError(fmt::format("trajectory: speed_mps must be > 0, got {}", speed_mps));
  for (std::size_t i = 1; i < control_points.size(); ++i)
    if ((control_points[i] - control_points[i - 1]).norm() < 1e-6)
      throw ConfigError(fmt::format("trajectory: control points {} and {} coincide", i - 1, i));
  Trajectory trajectory;
  trajectory.keyframes_.clear();
  trajectory.control_points_ = std::move(control_points);
  trajectory.speed_mps_ = speed_mps;
  trajectory.start_time_ = start_time;
  const auto& p = trajectory.control_points_;
  const std::size_t n = p.size();
  // Phantom end points continue the first and last segments straight, so a two-point spline
  // is a straight line traversed at constant speed.
  auto point = [&](long i) -> Vec3 {
    if (i < 0) return 2.0 * p[0] - p[1];
    if (i >= static_cast<long>(n)) return 2.0 * p[n - 1] - p[n - 2];
    return p[static_cast<std::size_t>(i)];
  };
  trajectory.samples_.push_back(p[0]);
  trajectory.arc_length_.push_back(0.0);
  for (std::size_t seg = 0; seg + 1 < n; ++seg) {
    const long i = static_cast<long>(seg);
    for (int k = 1; k <= kSamplesPerSegment; ++k) {
      const Vec3 q = catmull_rom(point(i - 1), point(i), point(i + 1), point(i + 2),
                                 static_cast<double>(k) / kSamplesPerSegment);
      trajectory.arc_length_.push_back(trajectory.arc_length_.back() +
                                       (q - trajectory.samples_.back()).norm());
      trajectory.samples_.push_back(q);
    }
  }
  return trajectory;
}

Vec3 Trajectory::spline_point(double s) const {
  s = std::clamp(s, 0.0, arc_length_.back());
  const auto it = std::upper_bound(arc_length_.begin(), arc_length_.end(), s);
  const std::size_t hi = std::min<std::size_t>(
      static_cast<std::size_t>(std::max<std::ptrdiff_t>(it - arc_length_.begin(), 1)),
      arc_length_.size() - 1);
  const std::size_t lo = hi - 1;
  const double span = arc_length_[hi] - arc_length_[lo];
  const double w = span > 0.0 ? (s - arc_length_[lo]) / span : 0.0;
  return (1.0 - w) * samples_[lo] + w * samples_[hi];
}

SE3 Trajectory::pose_at(double t) const {
  if (is_spline()) {
    const double length = arc_length_.back();
    const double s = std::clamp((t - start_time_) * speed_mps_, 0.0, length);
    const Vec3 position = spline_point(s);
    // Heading from a central difference over 0.5 m (one-sided at the ends).
    const double h = std::min(0.25, 0.5 * length);
    const double a = std::clamp(s - h, 0.0, length), b = std::clamp(s + h, 0.0, length);
    Vec3 tangent = spline_point(b) - spline_point(a);
    if (tangent.norm() < 1e-9) tangent = Vec3::UnitX();
    tangent.normalize();
    const double yaw = std::atan2(tangent.y(), tangent.x());
    const double pitch = -std::asin(std::clamp(tangent.z(), -1.0, 1.0));
    SE3 T = SE3::Identity();
    T.linear() = rotation_from_euler(0.0, pitch, yaw);
    T.translation() = position;
    return T;
  }
  if (keyframes_.size() == 1 || t <= keyframes_.front().time)
    return keyframes_.front().T_world_vehicle;
  if (t >= keyframes_.back().time) return keyframes_.back().T_world_vehicle;
  const auto it =
      std::upper_bound(keyframes_.begin(), keyframes_.end(), t,
                       [](double value, const StampedPose& p) { return value < p.time; });
  const StampedPose& b = *it;
  const StampedPose& a = *(it - 1);
  const double w = (t - a.time) / (b.time - a.time);
  const Eigen::Quaterniond qa(a.T_world_vehicle.linear()), qb(b.T_world_vehicle.linear());
  SE3 T = SE3::Identity();
  T.linear() = qa.slerp(w, qb).toRotationMatrix();
  T.translation() =
      (1.0 - w) * a.T_world_vehicle.translation() + w * b.T_world_vehicle.translation();
  return T;
}

double Trajectory::start_time() const {
  return is_spline() ? start_time_ : keyframes_.front().time;
}

double Trajectory::end_time() const {
  return is_spline() ? start_time_ + arc_length_.back() / speed_mps_ : keyframes_.back().time;
}

// ---- Rig and scene -----------------------------------------------------------------------------

SE3 SensorRig::default_T_cam_lidar() {
  Mat3 R;
  R << 7.533745e-03, -9.999714e-01, -6.166020e-04, 1.480249e-02, 7.280733e-04, -9.998902e-01,
      9.998621e-01, 7.523790e-03, 1.480755e-02;
  return make_transform(nearest_rotation(R), Vec3(-4.069766e-03, -7.631618e-02, -2.717806e-01));
}

SE3 SensorRig::default_T_vehicle_lidar() {
  return make_transform(Mat3(Mat3::Identity()), Vec3(0.0, 0.0, 1.73));
}

std::size_t Scene::triangle_count() const {
  std::size_t n = 0;
  for (const Object& object : objects) n += object.mesh.triangle_count();
  return n;
}

int Scene::find_material(const std::string& material_name) const {
  for (std::size_t i = 0; i < materials.size(); ++i)
    if (materials[i].name == material_name) return static_cast<int>(i);
  return -1;
}

int Scene::find_texture(const std::string& texture_name) const {
  for (std::size_t i = 0; i < textures.size(); ++i)
    if (textures[i].name == texture_name) return static_cast<int>(i);
  return -1;
}

int Scene::add_material(const Material& material) {
  const int existing = find_material(material.name);
  if (existing >= 0) return existing;
  materials.push_back(material);
  return static_cast<int>(materials.size()) - 1;
}

std::pair<Vec3f, Vec3f> Scene::bounds() const {
  Vec3f lo = Vec3f::Constant(std::numeric_limits<float>::infinity());
  Vec3f hi = -lo;
  bool any = false;
  for (const Object& object : objects)
    for (const Vec3f& v : object.mesh.vertices) {
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
      any = true;
    }
  if (!any) return {Vec3f::Zero(), Vec3f::Zero()};
  return {lo, hi};
}

}  // namespace calibench::scenes

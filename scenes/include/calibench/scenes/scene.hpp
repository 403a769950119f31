#pragma once
// The in-memory scene shared by the LiDAR simulator and the camera renderer: triangle meshes
// in the world frame, each object with one material, a semantic class and an instance id;
// textures, sun and sky, the ego trajectory and the sensor rig.
//
// World frame: z up, metres. The vehicle frame is x forward, y left, z up, its origin on the
// ground below the rear axle; `Trajectory::pose_at(t)` gives T_world_vehicle.
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calibench/core/transform.hpp"

namespace calibench::scenes {

namespace fs = std::filesystem;

using Vec3f = Eigen::Vector3f;
using Vec2f = Eigen::Vector2f;

/// Semantic classes, numbered as SemanticKITTI labels so that tools for that dataset read ours.
enum class SemanticClass : std::uint16_t {
  kUnlabeled = 0,
  kCar = 10,
  kRoad = 40,
  kParking = 44,
  kSidewalk = 48,
  kOtherGround = 49,  ///< kerbs
  kBuilding = 50,
  kFence = 51,
  kLaneMarking = 60,
  kVegetation = 70,  ///< tree crowns, hedges
  kTrunk = 71,
  kTerrain = 72,
  kPole = 80,
  kTrafficSign = 81,
};
/// "road", "lane-marking", ... (SemanticKITTI's names); "unlabeled" for unknown values.
std::string class_name(SemanticClass c);
/// Inverse of class_name; throws ConfigError listing the valid names.
SemanticClass parse_class(const std::string& name);

/// How a surface looks to the camera and to the LiDAR.
struct Material {
  std::string name;
  Vec3f albedo{0.5f, 0.5f, 0.5f};  ///< linear RGB in [0, 1], used when there is no texture
  int texture = -1;                ///< index into Scene::textures, or -1 for plain albedo
  float reflectivity = 0.2f;       ///< LiDAR reflectivity at 905 nm, in [0, 1]
  bool retro_reflective = false;   ///< returns light towards the source (signs, lane paint)
  float roughness = 0.8f;          ///< 0 = mirror-like highlight, 1 = Lambertian (camera only)
};

/// An image texture, addressed by UV coordinates in [0, 1] (repeating outside).
struct Texture {
  std::string name;
  cv::Mat image;  ///< CV_8UC3, BGR as OpenCV loads it, sRGB-encoded
};

/// A triangle list in the world frame. `normals` and `uvs` are per vertex and optional
/// (empty, or one per vertex).
struct Mesh {
  std::vector<Vec3f> vertices;
  std::vector<Eigen::Matrix<std::uint32_t, 3, 1>> triangles;  ///< counter-clockwise = front
  std::vector<Vec3f> normals;                                 ///< shading normals (optional)
  std::vector<Vec2f> uvs;                                     ///< texture coordinates (optional)

  std::size_t triangle_count() const { return triangles.size(); }
  bool empty() const { return triangles.empty(); }
  /// Append another mesh (indices shifted). Optional channels are kept only if both have them.
  void append(const Mesh& other);
  /// Apply a rigid transform (and optional uniform scale) to vertices and normals.
  void transform(const SE3& T, double scale = 1.0);
};

/// One scene object: geometry plus what it is. Several objects may share an instance id
/// (a car's body and its windows).
struct Object {
  std::string name;
  Mesh mesh;
  int material = 0;  ///< index into Scene::materials
  SemanticClass semantic = SemanticClass::kUnlabeled;
  std::uint32_t instance = 0;  ///< 0 = "stuff" (road, sidewalk); things get ids from 1
};

struct Sun {
  Vec3 direction{0.4, 0.3, 0.87};  ///< unit vector from the scene towards the sun (world frame)
  Vec3f color{1.0f, 0.96f, 0.9f};  ///< linear RGB
  float intensity = 3.0f;          ///< radiance scale of direct sunlight
};

struct Sky {
  Vec3f zenith{0.25f, 0.45f, 0.85f};  ///< linear RGB straight up
  Vec3f horizon{0.75f, 0.82f, 0.9f};  ///< linear RGB at the horizon
  float intensity = 1.0f;             ///< scale of the ambient sky light
};

/// A time-stamped pose of the vehicle in the world.
struct StampedPose {
  double time = 0.0;  ///< seconds
  SE3 T_world_vehicle = SE3::Identity();
};

/// The ego trajectory. Either keyframe poses (interpolated linearly in translation and by
/// slerp in rotation), or a Catmull-Rom spline through control points driven at constant speed
/// with the vehicle's x axis along the tangent. Times before the start or after the end clamp.
class Trajectory {
 public:
  Trajectory() = default;
  /// A vehicle standing still at `T_world_vehicle`.
  static Trajectory stationary(const SE3& T_world_vehicle);
  /// Keyframes; throws ConfigError unless there is at least one and times strictly increase.
  static Trajectory from_poses(std::vector<StampedPose> poses);
  /// At least two control points (world frame, z = height of the vehicle origin), speed in m/s
  /// (> 0); the spline starts at time `start_time`.
  static Trajectory from_spline(std::vector<Vec3> control_points, double speed_mps,
                                double start_time = 0.0);

  /// T_world_vehicle at time t (seconds).
  SE3 pose_at(double t) const;
  double start_time() const;
  double end_time() const;
  bool is_spline() const { return !control_points_.empty(); }
  const std::vector<StampedPose>& keyframes() const { return keyframes_; }
  const std::vector<Vec3>& control_points() const { return control_points_; }
  double speed_mps() const { return speed_mps_; }

 private:
  Vec3 spline_point(double s) const;  // position at arc length s

  std::vector<StampedPose> keyframes_{StampedPose{}};
  std::vector<Vec3> control_points_;
  std::vector<double> arc_length_;  // cumulative arc length at spline samples
  std::vector<Vec3> samples_;       // densely sampled spline positions
  double speed_mps_ = 0.0;
  double start_time_ = 0.0;
};

/// Which sensors the vehicle carries and where. T_cam_lidar maps LiDAR points into the
/// (rectified camera-0) camera frame, KITTI's Tr; T_vehicle_lidar places the LiDAR on the car.
struct SensorRig {
  std::string lidar = "hdl64e";  ///< LiDAR preset name or path of a beam-table YAML file
  std::string camera = "kitti";  ///< camera preset name (resolved by the renderer)
  SE3 T_cam_lidar = default_T_cam_lidar();
  SE3 T_vehicle_lidar = default_T_vehicle_lidar();

  /// T_vehicle_cam = T_vehicle_lidar * T_cam_lidar^-1.
  SE3 T_vehicle_cam() const { return T_vehicle_lidar * T_cam_lidar.inverse(); }
  /// KITTI 2011_09_26 calib_velo_to_cam (R, T).
  static SE3 default_T_cam_lidar();
  /// The KITTI car's Velodyne: 1.73 m above the ground, above the vehicle origin.
  static SE3 default_T_vehicle_lidar();
};

/// Everything the simulators need. Object index i is also Embree's geometry id i.
struct Scene {
  std::string name;
  fs::path source;  ///< file it was loaded from, if any
  std::uint64_t seed = 0;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Object> objects;
  Sun sun;
  Sky sky;
  Trajectory trajectory;
  SensorRig rig;

  std::size_t triangle_count() const;
  /// Index of a material / texture by name, or -1.
  int find_material(const std::string& name) const;
  int find_texture(const std::string& name) const;
  /// Add a material (or return the index of one with the same name) and return its index.
  int add_material(const Material& material);
  /// Axis-aligned bounds of all geometry (min, max); zeros for an empty scene.
  std::pair<Vec3f, Vec3f> bounds() const;
};

}  // namespace calibench::scenes

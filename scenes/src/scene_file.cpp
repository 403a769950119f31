// Scene files: YAML in, Scene out. Every key is checked against the keys its section allows,
// and every error names the file, the line and the key.
#include "calibench/scenes/scene_file.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <assimp/Importer.hpp>
#include <opencv2/imgcodecs.hpp>

#include "calibench/core/error.hpp"
#include "calibench/core/io_util.hpp"
#include "calibench/core/yaml_reader.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/street.hpp"

#ifndef CALIBENCH_SCENES_PRESETS_DIR
#define CALIBENCH_SCENES_PRESETS_DIR ""
#endif

namespace calibench::scenes {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

/// The core YAML reader (DataError(file, line, key, ...)) plus the scene file's own value
/// kinds: vectors, colours, transforms and paths relative to the file.
class Reader : public YamlReader {
 public:
  explicit Reader(fs::path file)
      : YamlReader(file.string(), Errors::kData), file_(std::move(file)) {}

  std::vector<double> numbers(const YAML::Node& v, const std::string& key, std::size_t n) const {
    return as_numbers(v, key, n);
  }
  Vec3 vec3(const YAML::Node& map, const std::string& key, const Vec3& fallback) const {
    const YAML::Node v = map[key];
    if (!v) return fallback;
    const auto x = numbers(v, key, 3);
    return {x[0], x[1], x[2]};
  }
  Vec3f colour(const YAML::Node& map, const std::string& key, const Vec3f& fallback) const {
    const Vec3 c = vec3(map, key, fallback.cast<double>());
    if (c.minCoeff() < 0.0 || c.maxCoeff() > 1.0)
      fail(map[key], key, "expected three numbers in [0, 1] (linear RGB)");
    return c.cast<float>();
  }
  /// {translation: [x, y, z], rotation_deg: [roll, pitch, yaw]} or {matrix: 12 numbers, 3x4
  /// row-major, as KITTI writes it}.
  SE3 transform(const YAML::Node& v, const std::string& key) const {
    check_keys(v, key, {"translation", "rotation_deg", "matrix"});
    if (v["matrix"]) {
      if (v["translation"] || v["rotation_deg"])
        fail(v, key, "give either matrix or translation/rotation_deg, not both");
      const auto m = numbers(v["matrix"], key + ".matrix", 12);
      Eigen::Matrix<double, 3, 4> M;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) M(r, c) = m[static_cast<std::size_t>(4 * r + c)];
      const Mat3 R = M.leftCols<3>();
      if ((R * R.transpose() - Mat3::Identity()).norm() > 1e-3)
        fail(v["matrix"], key + ".matrix", "the 3x3 part is not a rotation");
      return make_transform(nearest_rotation(R), Vec3(M.col(3)));
    }
    const Vec3 t = vec3(v, "translation", Vec3::Zero());
    const Vec3 rpy = vec3(v, "rotation_deg", Vec3::Zero()) * kDeg;
    return make_transform(rotation_from_euler(rpy.x(), rpy.y(), rpy.z()), t);
  }
  fs::path relative_path(const std::string& p) const {
    const fs::path path(p);
    return path.is_absolute() ? path : file_.parent_path() / path;
  }
  const fs::path& file() const { return file_; }

 private:
  fs::path file_;
};

void read_materials(const Reader& r, const YAML::Node& list, Scene& scene) {
  if (!list.IsSequence()) r.fail(list, "materials", "expected a list of materials");
  for (const YAML::Node& m : list) {
    r.check_keys(m, "materials",
                 {"name", "albedo", "texture", "reflectivity", "retro_reflective", "roughness"});
    Material material;
    material.name = r.required_string(m, "name");
    if (scene.find_material(material.name) >= 0)
      r.fail(m["name"], "name", fmt::format("material '{}' is defined twice", material.name));
    material.albedo = r.colour(m, "albedo", material.albedo);
    material.reflectivity =
        static_cast<float>(r.in_range(m, "reflectivity", material.reflectivity, 0.0, 1.0));
    material.retro_reflective = r.boolean(m, "retro_reflective", material.retro_reflective);
    material.roughness =
        static_cast<float>(r.in_range(m, "roughness", material.roughness, 0.0, 1.0));
    if (m["texture"]) {
      const std::string name = r.string(m, "texture", "");
      material.texture = scene.find_texture(name);
      if (material.texture < 0)
        r.fail(m["texture"], "texture",
               fmt::format("no texture named '{}' (define it under textures)", name));
    }
    scene.materials.push_back(material);
  }
}

void read_textures(const Reader& r, const YAML::Node& list, Scene& scene) {
  if (!list.IsSequence()) r.fail(list, "textures", "expected a list of textures");
  for (const YAML::Node& t : list) {
    r.check_keys(t, "textures", {"name", "file"});
    Texture texture;
    texture.name = r.required_string(t, "name");
    const fs::path path = r.relative_path(r.required_string(t, "file"));
    texture.image = cv::imread(path.string(), cv::IMREAD_COLOR);
    if (texture.image.empty())
      r.fail(t["file"], "file", fmt::format("cannot read texture image '{}'", path.string()));
    scene.textures.push_back(std::move(texture));
  }
}

StreetSettings read_street(const Reader& r, const YAML::Node& n) {
  r.check_keys(n, "street",
               {"length_m",
                "road_width_m",
                "sidewalk_width_m",
                "kerb_height_m",
                "density",
                "variety",
                "building_height_min_m",
                "building_height_max_m",
                "building_setback_m",
                "parked_car_spacing_m",
                "tree_spacing_m",
                "pole_spacing_m",
                "sign_spacing_m",
                "fences",
                "buildings",
                "facade_detail",
                "curve_segments",
                "crown_segments",
                "tessellation_m",
                "parking_lane_width_m",
                "crosswalk",
                "crown_clusters",
                "hedge_coverage",
                "railing_coverage",
                "bollard_spacing_m",
                "overhead_wires"});
  StreetSettings s;
  s.length_m = r.positive(n, "length_m", s.length_m);
  s.road_width_m = r.positive(n, "road_width_m", s.road_width_m);
  s.sidewalk_width_m = r.positive(n, "sidewalk_width_m", s.sidewalk_width_m);
  s.kerb_height_m = r.in_range(n, "kerb_height_m", s.kerb_height_m, 0.0, 0.5);
  s.density = r.in_range(n, "density", s.density, 0.0, 3.0);
  s.variety = r.in_range(n, "variety", s.variety, 0.0, 1.0);
  s.building_height_min_m = r.positive(n, "building_height_min_m", s.building_height_min_m);
  s.building_height_max_m = r.positive(n, "building_height_max_m", s.building_height_max_m);
  s.building_setback_m = r.in_range(n, "building_setback_m", s.building_setback_m, 0.0, 50.0);
  s.parked_car_spacing_m = r.positive(n, "parked_car_spacing_m", s.parked_car_spacing_m);
  s.tree_spacing_m = r.positive(n, "tree_spacing_m", s.tree_spacing_m);
  s.pole_spacing_m = r.positive(n, "pole_spacing_m", s.pole_spacing_m);
  s.sign_spacing_m = r.positive(n, "sign_spacing_m", s.sign_spacing_m);
  s.fences = r.boolean(n, "fences", s.fences);
  s.buildings = r.boolean(n, "buildings", s.buildings);
  s.facade_detail = static_cast<int>(r.in_range(n, "facade_detail", s.facade_detail, 0, 2));
  s.curve_segments = static_cast<int>(r.in_range(n, "curve_segments", s.curve_segments, 3, 256));
  s.crown_segments = static_cast<int>(r.in_range(n, "crown_segments", s.crown_segments, 4, 256));
  s.tessellation_m = r.in_range(n, "tessellation_m", s.tessellation_m, 0.0, 100.0);
  s.parking_lane_width_m = r.in_range(n, "parking_lane_width_m", s.parking_lane_width_m, 0.0, 5.0);
  s.crosswalk = r.boolean(n, "crosswalk", s.crosswalk);
  s.crown_clusters = r.integer(n, "crown_clusters", s.crown_clusters);
  if (s.crown_clusters < 0 || s.crown_clusters > 64)
    r.fail(n["crown_clusters"], "crown_clusters",
           "expected an integer in [0, 64] (0: solid crowns)");
  s.hedge_coverage = r.in_range(n, "hedge_coverage", s.hedge_coverage, 0.0, 1.0);
  s.railing_coverage = r.in_range(n, "railing_coverage", s.railing_coverage, 0.0, 1.0);
  s.bollard_spacing_m = r.in_range(n, "bollard_spacing_m", s.bollard_spacing_m, 0.0, 1000.0);
  if (s.bollard_spacing_m > 0.0 && s.bollard_spacing_m < 1.0)
    r.fail(n["bollard_spacing_m"], "bollard_spacing_m", "expected 0 (no bollards) or >= 1 m");
  s.overhead_wires = r.boolean(n, "overhead_wires", s.overhead_wires);
  return s;
}

Mesh read_primitive(const Reader& r, const YAML::Node& p) {
  r.check_keys(
      p, "primitive",
      {"type", "size", "radius", "radius_top", "height", "segments", "rings", "semi_axes"});
  const std::string type = r.required_string(p, "type");
  const int segments = static_cast<int>(r.in_range(p, "segments", 24, 3, 1024));
  const int rings = static_cast<int>(r.in_range(p, "rings", 12, 2, 1024));
  if (type == "box") {
    if (!p["size"]) r.fail(p, "size", "a box needs size: [x, y, z]");
    const Vec3 s = r.vec3(p, "size", Vec3::Ones());
    if (s.minCoeff() <= 0.0) r.fail(p["size"], "size", "sizes must be positive");
    return make_box(s.cast<float>());
  }
  if (type == "plane") {
    if (!p["size"]) r.fail(p, "size", "a plane needs size: [x, y]");
    const auto s = r.numbers(p["size"], "size", 2);
    if (s[0] <= 0.0 || s[1] <= 0.0) r.fail(p["size"], "size", "sizes must be positive");
    return make_plane(static_cast<float>(s[0]), static_cast<float>(s[1]));
  }
  if (type == "sphere")
    return make_sphere(static_cast<float>(r.positive(p, "radius", 1.0)), segments, rings);
  if (type == "ellipsoid") {
    const Vec3 a = r.vec3(p, "semi_axes", Vec3::Ones());
    if (a.minCoeff() <= 0.0) r.fail(p["semi_axes"], "semi_axes", "semi-axes must be positive");
    return make_ellipsoid(a.cast<float>(), segments, rings);
  }
  if (type == "cylinder")
    return make_cylinder(static_cast<float>(r.positive(p, "radius", 0.5)),
                         static_cast<float>(r.positive(p, "height", 1.0)), segments);
  if (type == "cone" || type == "frustum") {
    const double r0 = r.positive(p, "radius", 0.5);
    const double r1 = r.in_range(p, "radius_top", 0.0, 0.0, 1e6);
    return make_frustum(static_cast<float>(r0), static_cast<float>(r1),
                        static_cast<float>(r.positive(p, "height", 1.0)), segments);
  }
  r.fail(p["type"], "type",
         fmt::format("unknown primitive '{}'; expected box, plane, sphere, ellipsoid, cylinder, "
                     "cone or frustum",
                     type));
}

void read_objects(const Reader& r, const YAML::Node& list, Scene& scene) {
  if (!list.IsSequence()) r.fail(list, "objects", "expected a list of objects");
  std::uint32_t next_instance = 1;
  for (const Object& o : scene.objects) next_instance = std::max(next_instance, o.instance + 1);
  for (const YAML::Node& n : list) {
    r.check_keys(n, "objects",
                 {"name", "mesh", "up_axis", "primitive", "material", "class", "instance",
                  "position", "rotation_deg", "scale"});
    Object object;
    object.name = r.string(n, "name", fmt::format("object-{}", scene.objects.size()));
    if (n["mesh"] && n["primitive"]) r.fail(n, "mesh", "give either mesh or primitive, not both");
    if (n["mesh"]) {
      const fs::path path = r.relative_path(r.string(n, "mesh", ""));
      if (!fs::exists(path))
        r.fail(n["mesh"], "mesh", fmt::format("mesh file '{}' does not exist", path.string()));
      object.mesh = load_mesh_file(path);
      std::string ext = path.extension().string();
      for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      const std::string up = r.string(n, "up_axis", ext == ".gltf" || ext == ".glb" ? "y" : "z");
      if (up == "y") {
        // y-up assets (glTF's convention): turn +y into +z.
        object.mesh.transform(make_transform(Vec3(M_PI / 2, 0, 0), Vec3::Zero()));
      } else if (up != "z") {
        r.fail(n["up_axis"], "up_axis", fmt::format("expected y or z, got '{}'", up));
      }
    } else if (n["primitive"]) {
      object.mesh = read_primitive(r, n["primitive"]);
    } else {
      r.fail(n, "mesh", "an object needs a mesh file or a primitive");
    }
    if (n["up_axis"] && !n["mesh"])
      r.fail(n["up_axis"], "up_axis", "up_axis applies to mesh files only");
    const double scale = r.positive(n, "scale", 1.0);
    const Vec3 position = r.vec3(n, "position", Vec3::Zero());
    const Vec3 rpy = r.vec3(n, "rotation_deg", Vec3::Zero()) * kDeg;
    object.mesh.transform(make_transform(rotation_from_euler(rpy.x(), rpy.y(), rpy.z()), position),
                          scale);
    const std::string material = r.required_string(n, "material");
    object.material = scene.find_material(material);
    if (object.material < 0)
      r.fail(n["material"], "material",
             fmt::format("no material named '{}' (define it under materials)", material));
    try {
      object.semantic = parse_class(r.string(n, "class", "unlabeled"));
    } catch (const ConfigError& e) {
      r.fail(n["class"], "class", e.what());
    }
    const int instance = r.integer(n, "instance", -1);
    if (n["instance"] && instance < 0) r.fail(n["instance"], "instance", "expected an id >= 0");
    object.instance = instance >= 0 ? static_cast<std::uint32_t>(instance) : next_instance;
    next_instance = std::max(next_instance, object.instance + 1);
    if (object.mesh.empty()) r.fail(n, object.name, "the object has no triangles");
    scene.objects.push_back(std::move(object));
  }
}

void read_sun(const Reader& r, const YAML::Node& n, Sun& sun) {
  r.check_keys(n, "sun", {"direction", "azimuth_deg", "elevation_deg", "color", "intensity"});
  if (n["direction"]) {
    if (n["azimuth_deg"] || n["elevation_deg"])
      r.fail(n, "direction", "give either direction or azimuth_deg/elevation_deg");
    const Vec3 d = r.vec3(n, "direction", sun.direction);
    if (d.norm() < 1e-9) r.fail(n["direction"], "direction", "must not be zero");
    sun.direction = d.normalized();
  } else if (n["azimuth_deg"] || n["elevation_deg"]) {
    const double az = r.number(n, "azimuth_deg", 0.0) * kDeg;
    const double el = r.in_range(n, "elevation_deg", 45.0, -90.0, 90.0) * kDeg;
    sun.direction = Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  }
  sun.color = r.colour(n, "color", sun.color);
  sun.intensity = static_cast<float>(r.in_range(n, "intensity", sun.intensity, 0.0, 1e6));
}

void read_sky(const Reader& r, const YAML::Node& n, Sky& sky) {
  r.check_keys(n, "sky", {"zenith", "horizon", "intensity"});
  sky.zenith = r.colour(n, "zenith", sky.zenith);
  sky.horizon = r.colour(n, "horizon", sky.horizon);
  sky.intensity = static_cast<float>(r.in_range(n, "intensity", sky.intensity, 0.0, 1e6));
}

Trajectory read_trajectory(const Reader& r, const YAML::Node& n) {
  r.check_keys(n, "trajectory",
               {"type", "speed_mps", "start_time", "points", "poses", "position", "rotation_deg"});
  const std::string type = r.required_string(n, "type");
  try {
    if (type == "spline") {
      const YAML::Node points = n["points"];
      if (!points || !points.IsSequence()) r.fail(n, "points", "a spline needs a list of points");
      std::vector<Vec3> control;
      for (const YAML::Node& p : points) {
        const auto x = r.numbers(p, "points", 3);
        control.emplace_back(x[0], x[1], x[2]);
      }
      if (!n["speed_mps"]) r.fail(n, "speed_mps", "a spline needs speed_mps");
      return Trajectory::from_spline(control, r.positive(n, "speed_mps", 1.0),
                                     r.number(n, "start_time", 0.0));
    }
    if (type == "poses") {
      const YAML::Node poses = n["poses"];
      if (!poses || !poses.IsSequence()) r.fail(n, "poses", "expected a list of poses");
      std::vector<StampedPose> keyframes;
      for (const YAML::Node& p : poses) {
        r.check_keys(p, "poses", {"time", "position", "rotation_deg"});
        if (!p["time"]) r.fail(p, "time", "every pose needs a time");
        const Vec3 rpy = r.vec3(p, "rotation_deg", Vec3::Zero()) * kDeg;
        keyframes.push_back({r.number(p, "time", 0.0),
                             make_transform(rotation_from_euler(rpy.x(), rpy.y(), rpy.z()),
                                            r.vec3(p, "position", Vec3::Zero()))});
      }
      return Trajectory::from_poses(keyframes);
    }
    if (type == "stationary") {
      const Vec3 rpy = r.vec3(n, "rotation_deg", Vec3::Zero()) * kDeg;
      return Trajectory::stationary(make_transform(rotation_from_euler(rpy.x(), rpy.y(), rpy.z()),
                                                   r.vec3(n, "position", Vec3::Zero())));
    }
  } catch (const ConfigError& e) {
    r.fail(n, "trajectory", e.what());
  }
  r.fail(n["type"], "type",
         fmt::format("unknown trajectory type '{}'; expected spline, poses or stationary", type));
}

void read_rig(const Reader& r, const YAML::Node& n, SensorRig& rig) {
  r.check_keys(n, "rig", {"lidar", "camera", "T_cam_lidar", "T_vehicle_lidar"});
  rig.lidar = r.string(n, "lidar", rig.lidar);
  rig.camera = r.string(n, "camera", rig.camera);
  if (n["T_cam_lidar"]) rig.T_cam_lidar = r.transform(n["T_cam_lidar"], "T_cam_lidar");
  if (n["T_vehicle_lidar"])
    rig.T_vehicle_lidar = r.transform(n["T_vehicle_lidar"], "T_vehicle_lidar");
}

}  // namespace

Scene parse_scene(const std::string& yaml_text, const fs::path& source,
                  std::uint64_t seed_override) {
  SceneOverrides overrides;
  overrides.seed = seed_override;
  return parse_scene(yaml_text, source, overrides);
}

Scene parse_scene(const std::string& yaml_text, const fs::path& source,
                  const SceneOverrides& overrides) {
  const std::uint64_t seed_override = overrides.seed;
  const Reader r(source);
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::ParserException& e) {
    throw DataError(source.string(), e.mark.line + 1, "yaml", "malformed YAML: " + e.msg);
  }
  if (!root.IsMap()) throw DataError(source.string(), "a scene file must be a YAML mapping");
  r.check_keys(root, "the scene",
               {"name", "seed", "textures", "materials", "street", "objects", "sun", "sky",
                "trajectory", "rig"});
  Scene scene;
  scene.source = source;
  scene.name = r.string(root, "name", source.stem().string());
  const int seed = r.integer(root, "seed", 1);
  if (seed < 0) r.fail(root["seed"], "seed", "expected a seed >= 0");
  scene.seed = seed_override != 0 ? seed_override : static_cast<std::uint64_t>(seed);
  if (root["textures"]) read_textures(r, root["textures"], scene);
  if (root["materials"]) read_materials(r, root["materials"], scene);
  if (root["street"]) {
    StreetSettings street = read_street(r, root["street"]);
    if (overrides.street_density) {
      const double d = *overrides.street_density;
      if (!std::isfinite(d) || d < 0.0 || d > 3.0)
        throw ConfigError(
            fmt::format("{}: street density override {} must be in [0, 3]", source.string(), d));
      street.density = d;
    }
    try {
      generate_street(scene, street, scene.seed);
    } catch (const ConfigError& e) {
      r.fail(root["street"], "street", e.what());
    }
  } else if (overrides.street_density)
    throw ConfigError(fmt::format(
        "{}: a street density override needs a procedural 'street:' block, which this scene "
        "lacks",
        source.string()));
  if (root["objects"]) read_objects(r, root["objects"], scene);
  if (root["sun"]) read_sun(r, root["sun"], scene.sun);
  if (root["sky"]) read_sky(r, root["sky"], scene.sky);
  if (root["trajectory"]) scene.trajectory = read_trajectory(r, root["trajectory"]);
  if (root["rig"]) read_rig(r, root["rig"], scene.rig);
  if (scene.objects.empty())
    throw DataError(source.string(), "the scene has no geometry (no street and no objects)");
  return scene;
}

Scene load_scene(const fs::path& path, std::uint64_t seed_override) {
  SceneOverrides overrides;
  overrides.seed = seed_override;
  return load_scene(path, overrides);
}

Scene load_scene(const fs::path& path, const SceneOverrides& overrides) {
  if (!fs::exists(path)) throw DataError(path.string(), "scene file does not exist");
  return parse_scene(read_file(path), path, overrides);
}

fs::path presets_dir() {
  return fs::path(CALIBENCH_SCENES_PRESETS_DIR);
}

fs::path resolve_scene_path(const std::string& name_or_path) {
  if (fs::exists(name_or_path) && fs::is_regular_file(name_or_path)) return name_or_path;
  const fs::path preset = presets_dir() / (name_or_path + ".yaml");
  if (fs::exists(preset)) return preset;
  std::string names;
  if (fs::is_directory(presets_dir()))
    for (const auto& entry : fs::directory_iterator(presets_dir()))
      if (entry.path().extension() == ".yaml")
        names += (names.empty() ? "" : ", ") + entry.path().stem().string();
  throw ConfigError(
      fmt::format("scene '{}' is neither a file nor a preset (presets: {})", name_or_path, names));
}

Mesh load_mesh_file(const fs::path& path) {
  if (!fs::exists(path)) throw DataError(path.string(), "mesh file does not exist");
  Assimp::Importer importer;
  const aiScene* ai =
      importer.ReadFile(path.string(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                           aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (ai == nullptr || ai->mRootNode == nullptr)
    throw DataError(path.string(), std::string("cannot read mesh: ") + importer.GetErrorString());
  Mesh out;
  bool all_normals = true, all_uvs = true;
  for (unsigned m = 0; m < ai->mNumMeshes; ++m) {
    const aiMesh* mesh = ai->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    all_normals = all_normals && mesh->HasNormals();
    all_uvs = all_uvs && mesh->HasTextureCoords(0);
  }
  for (unsigned m = 0; m < ai->mNumMeshes; ++m) {
    const aiMesh* mesh = ai->mMeshes[m];
    if (!(mesh->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const auto base = static_cast<std::uint32_t>(out.vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      out.vertices.emplace_back(p.x, p.y, p.z);
      if (all_normals) {
        const aiVector3D& n = mesh->mNormals[v];
        Vec3f nf(n.x, n.y, n.z);
        out.normals.push_back(nf.norm() > 0 ? nf.normalized() : Vec3f::UnitZ());
      }
      if (all_uvs) out.uvs.emplace_back(mesh->mTextureCoords[0][v].x, mesh->mTextureCoords[0][v].y);
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;
      out.triangles.emplace_back(base + face.mIndices[0], base + face.mIndices[1],
                                 base + face.mIndices[2]);
    }
  }
  if (out.empty()) throw DataError(path.string(), "the mesh file holds no triangles");
  return out;
}

}  // namespace calibench::scenes

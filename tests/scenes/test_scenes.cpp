// Scenes: scene files (strict keys, errors naming file, line and key), mesh files through
// Assimp, primitives, trajectories and the procedural street.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "calibench/core/error.hpp"
#include "calibench/scenes/primitives.hpp"
#include "calibench/scenes/scene_file.hpp"
#include "calibench/scenes/street.hpp"

namespace calibench::scenes {
namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       ("calibench_test_scenes_" + name + "_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

void write(const fs::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

// The message of the error a scene text raises (empty if none).
std::string scene_error(const std::string& text, const fs::path& file = "bad.yaml") {
  try {
    parse_scene(text, file);
  } catch (const DataError& e) {
    return e.what();
  }
  return {};
}

const char* kMinimal = R"(materials:
  - name: grey
    albedo: [0.5, 0.5, 0.5]
objects:
  - primitive: {type: box, size: [1, 1, 1]}
    material: grey
)";

TEST(SceneFile, MinimalSceneLoads) {
  const Scene scene = parse_scene(kMinimal, "minimal.yaml");
  ASSERT_EQ(scene.objects.size(), 1u);
  EXPECT_EQ(scene.triangle_count(), 12u);
  EXPECT_EQ(scene.objects[0].instance, 1u);
  EXPECT_EQ(scene.rig.lidar, "hdl64e");
}

TEST(SceneFile, MalformedYamlNamesFileAndLine) {
  const std::string msg = scene_error("materials:\n  - name: [unclosed\n", "broken.yaml");
  EXPECT_NE(msg.find("broken.yaml:"), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed YAML"), std::string::npos) << msg;
}

TEST(SceneFile, UnknownKeyNamesFileLineAndKey) {
  std::string text = kMinimal;
  text += "    colour: red\n";  // line 7
  const std::string msg = scene_error(text, "typo.yaml");
  EXPECT_NE(msg.find("typo.yaml:7: 'colour': unknown key"), std::string::npos) << msg;
  const std::string top = scene_error(std::string(kMinimal) + "lightning: true\n", "top.yaml");
  EXPECT_NE(top.find("top.yaml:7: 'lightning': unknown key"), std::string::npos) << top;
}

TEST(SceneFile, BadValueNamesKey) {
  const std::string msg = scene_error(R"(materials:
  - name: grey
    reflectivity: 1.5
objects:
  - primitive: {type: box, size: [1, 1, 1]}
    material: grey
)",
                                      "value.yaml");
  EXPECT_NE(msg.find("value.yaml:3: 'reflectivity'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[0, 1]"), std::string::npos) << msg;
  const std::string nan = scene_error(R"(materials:
  - name: grey
    albedo: [0.5, red, 0.5]
objects:
  - primitive: {type: box, size: [1, 1, 1]}
    material: grey
)",
                                      "value.yaml");
  EXPECT_NE(nan.find("value.yaml:3: 'albedo': expected a number, got 'red'"), std::string::npos)
      << nan;
  const std::string cls = scene_error(std::string(kMinimal) + "    class: spaceship\n");
  EXPECT_NE(cls.find("'class': unknown semantic class 'spaceship'"), std::string::npos) << cls;
  const std::string mat = scene_error(R"(objects:
  - primitive: {type: box, size: [1, 1, 1]}
    material: gold
)");
  EXPECT_NE(mat.find("bad.yaml:3: 'material': no material named 'gold'"), std::string::npos) << mat;
}

TEST(SceneFile, MissingMeshNamesThePath) {
  const fs::path dir = temp_dir("missing");
  const std::string msg = scene_error(R"(materials:
  - name: grey
objects:
  - mesh: meshes/statue.obj
    material: grey
)",
                                      dir / "scene.yaml");
  EXPECT_NE(msg.find("scene.yaml:4: 'mesh': mesh file"), std::string::npos) << msg;
  EXPECT_NE(msg.find("meshes/statue.obj' does not exist"), std::string::npos) << msg;
  fs::remove_all(dir);
}

TEST(SceneFile, MeshesThroughAssimp) {
  const fs::path dir = temp_dir("meshes");
  // A unit square (two triangles) in OBJ, an ASCII PLY triangle and a glTF triangle.
  write(dir / "quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n");
  write(dir / "tri.ply",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n2 0 0\n0 2 0\n3 0 1 2\n");
  // glTF: three float3 positions (0,0,0) (1,0,0) (0,3,0) (y up), no indices.
  write(dir / "tri.gltf", R"({"asset": {"version": "2.0"},
 "scenes": [{"nodes": [0]}], "scene": 0, "nodes": [{"mesh": 0}],
 "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
 "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAQEAAAAAA"}],
 "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}],
 "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                "min": [0, 0, 0], "max": [1, 3, 0]}]})");
  write(dir / "scene.yaml", R"(materials:
  - name: grey
objects:
  - mesh: quad.obj
    material: grey
    position: [10, 0, 0]
  - mesh: tri.ply
    material: grey
    scale: 2
  - mesh: tri.gltf
    material: grey
    class: building
    instance: 42
)");
  const Scene scene = load_scene(dir / "scene.yaml");
  ASSERT_EQ(scene.objects.size(), 3u);
  EXPECT_EQ(scene.objects[0].mesh.triangle_count(), 2u);
  EXPECT_EQ(scene.objects[1].mesh.triangle_count(), 1u);
  EXPECT_EQ(scene.objects[2].mesh.triangle_count(), 1u);
  float max_x = -1e9f, max_z = -1e9f;
  for (const Vec3f& v : scene.objects[0].mesh.vertices) max_x = std::max(max_x, v.x());
  EXPECT_FLOAT_EQ(max_x, 11.0f);  // translated by 10
  float max_y = -1e9f;
  for (const Vec3f& v : scene.objects[1].mesh.vertices) max_y = std::max(max_y, v.y());
  EXPECT_FLOAT_EQ(max_y, 4.0f);  // 2 scaled by 2
  for (const Vec3f& v : scene.objects[2].mesh.vertices) max_z = std::max(max_z, v.z());
  EXPECT_NEAR(max_z, 3.0f, 1e-5f);  // glTF's y up became z up
  EXPECT_EQ(scene.objects[2].semantic, SemanticClass::kBuilding);
  EXPECT_EQ(scene.objects[2].instance, 42u);
  EXPECT_EQ(scene.objects[0].instance, 1u);
  fs::remove_all(dir);
}

TEST(SceneFile, RigTrajectorySunAndSky) {
  const Scene scene =
      parse_scene(std::string(kMinimal) + R"(sun: {azimuth_deg: 90, elevation_deg: 30}
sky: {zenith: [0.1, 0.2, 0.9]}
trajectory:
  type: poses
  poses:
    - {time: 0, position: [0, 0, 0]}
    - {time: 2, position: [10, 0, 0], rotation_deg: [0, 0, 90]}
rig:
  lidar: vlp16
  T_vehicle_lidar: {translation: [0.5, 0, 1.8], rotation_deg: [0, 0, 180]}
)",
                  "rig.yaml");
  EXPECT_NEAR(scene.sun.direction.y(), std::cos(30 * M_PI / 180), 1e-9);
  EXPECT_NEAR(scene.sun.direction.z(), 0.5, 1e-9);
  EXPECT_FLOAT_EQ(scene.sky.zenith.z(), 0.9f);
  EXPECT_EQ(scene.rig.lidar, "vlp16");
  EXPECT_NEAR(scene.rig.T_vehicle_lidar.translation().z(), 1.8, 1e-12);
  const SE3 mid = scene.trajectory.pose_at(1.0);
  EXPECT_NEAR(mid.translation().x(), 5.0, 1e-9);
  EXPECT_NEAR(euler_from_rotation(mid.linear()).z(), M_PI / 4, 1e-9);
  EXPECT_NEAR(scene.trajectory.pose_at(5.0).translation().x(), 10.0, 1e-9);  // clamps
  // The default T_cam_lidar is KITTI's and maps the LiDAR's forward axis to the camera's z.
  EXPECT_NEAR((scene.rig.T_cam_lidar.linear() * Vec3::UnitX()).z(), 0.99986, 1e-4);
}

TEST(Trajectory, StraightSplineIsConstantVelocity) {
  const Trajectory t = Trajectory::from_spline({{0, 0, 0}, {100, 0, 0}}, 10.0, 2.0);
  EXPECT_DOUBLE_EQ(t.start_time(), 2.0);
  EXPECT_NEAR(t.end_time(), 12.0, 1e-9);
  for (double time : {2.0, 2.05, 3.3, 7.77, 11.9}) {
    const SE3 T = t.pose_at(time);
    EXPECT_NEAR(T.translation().x(), 10.0 * (time - 2.0), 1e-9);
    EXPECT_NEAR(T.translation().y(), 0.0, 1e-12);
    EXPECT_NEAR(rotation_angle(T.linear()), 0.0, 1e-12);
  }
}

TEST(Trajectory, CurvedSplineHeadsAlongTheTangent) {
  const Trajectory t = Trajectory::from_spline({{0, 0, 0}, {20, 0, 0}, {20, 20, 0}}, 5.0);
  // Speed along the arc is constant: 0.1 s apart gives 0.5 m apart everywhere.
  for (double time = 0.0; time < 0.9 * t.end_time(); time += 0.37) {
    const double d = (t.pose_at(time + 0.1).translation() - t.pose_at(time).translation()).norm();
    EXPECT_NEAR(d, 0.5, 0.01);
    const Vec3 heading = t.pose_at(time).linear() * Vec3::UnitX();
    const Vec3 motion =
        (t.pose_at(time + 0.01).translation() - t.pose_at(time - 0.01).translation()).normalized();
    if (time > 0.02) {
      EXPECT_GT(heading.dot(motion), 0.999);
    }
  }
  EXPECT_NEAR((t.pose_at(1e9).translation() - Vec3(20, 20, 0)).norm(), 0.0, 1e-9);
}

TEST(Primitives, ClosedAndOutwardFacing) {
  for (const Mesh& mesh : {make_box({1, 2, 3}), make_sphere(2.0f, 24, 12),
                           make_cylinder(0.5f, 2.0f, 16), make_ellipsoid({1, 2, 3}, 16, 8)}) {
    // Divergence theorem: the signed volume is positive when every face points outwards.
    double volume = 0.0;
    for (const auto& t : mesh.triangles)
      volume += mesh.vertices[t[0]].cast<double>().dot(
                    mesh.vertices[t[1]].cast<double>().cross(mesh.vertices[t[2]].cast<double>())) /
                6.0;
    EXPECT_GT(volume, 0.0);
  }
  double box = 0.0;
  const Mesh b = make_box({1, 2, 3});
  for (const auto& t : b.triangles)
    box += b.vertices[t[0]].cast<double>().dot(
               b.vertices[t[1]].cast<double>().cross(b.vertices[t[2]].cast<double>())) /
           6.0;
  EXPECT_NEAR(box, 6.0, 1e-5);
  EXPECT_EQ(b.triangle_count(), 12u);
}

TEST(Street, SeededAndReproducible) {
  Scene a, b, c;
  generate_street(a, {}, 5);
  generate_street(b, {}, 5);
  generate_street(c, {}, 6);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  ASSERT_EQ(a.triangle_count(), b.triangle_count());
  for (std::size_t i = 0; i < a.objects.size(); ++i)
    ASSERT_EQ(a.objects[i].mesh.vertices, b.objects[i].mesh.vertices) << a.objects[i].name;
  EXPECT_NE(a.triangle_count(), c.triangle_count());
}

TEST(Street, HasEveryFeature) {
  Scene scene;
  generate_street(scene, {}, 7);
  std::set<SemanticClass> classes;
  std::set<std::uint32_t> instances;
  bool retro_sign = false, retro_paint = false, textured_facade = false;
  for (const Object& o : scene.objects) {
    classes.insert(o.semantic);
    if (o.instance) instances.insert(o.instance);
    const Material& m = scene.materials[static_cast<std::size_t>(o.material)];
    if (o.semantic == SemanticClass::kTrafficSign && m.retro_reflective) retro_sign = true;
    if (o.semantic == SemanticClass::kLaneMarking && m.retro_reflective) retro_paint = true;
    if (o.semantic == SemanticClass::kBuilding && m.texture >= 0) textured_facade = true;
  }
  for (SemanticClass c :
       {SemanticClass::kRoad, SemanticClass::kLaneMarking, SemanticClass::kSidewalk,
        SemanticClass::kOtherGround, SemanticClass::kBuilding, SemanticClass::kCar,
        SemanticClass::kPole, SemanticClass::kTrafficSign, SemanticClass::kTrunk,
        SemanticClass::kVegetation, SemanticClass::kFence, SemanticClass::kTerrain})
    EXPECT_TRUE(classes.count(c)) << class_name(c);
  EXPECT_TRUE(retro_sign);
  EXPECT_TRUE(retro_paint);
  EXPECT_TRUE(textured_facade);
  EXPECT_GT(instances.size(), 60u);
  // Density scales the things; zero density leaves only road, buildings and fences.
  Scene sparse;
  StreetSettings s;
  s.density = 0.0;
  generate_street(sparse, s, 7);
  for (const Object& o : sparse.objects) {
    EXPECT_NE(o.semantic, SemanticClass::kCar);
    EXPECT_NE(o.semantic, SemanticClass::kVegetation);
  }
}

// The edge content in geometry (issue #27): street settings with every feature on.
StreetSettings with_clutter() {
  StreetSettings s;
  s.building_setback_m = 4.0;  // hedges need a front garden
  s.crown_clusters = 12;
  s.hedge_coverage = 0.8;
  s.railing_coverage = 0.5;
  s.bollard_spacing_m = 6.0;
  s.overhead_wires = true;
  return s;
}

bool starts_with(const std::string& s, const std::string& prefix) {
  return s.rfind(prefix, 0) == 0;
}

TEST(Street, EdgeClutterAppearsWhenAskedWithItsClassesAndNewInstances) {
  Scene plain, rich;
  StreetSettings base;
  base.building_setback_m = 4.0;
  generate_street(plain, base, 7);
  generate_street(rich, with_clutter(), 7);
  // By default none of it: no such objects, no such materials.
  for (const Object& o : plain.objects)
    for (const char* kind : {"hedge-", "railing-", "bollard-", "wire-"})
      EXPECT_FALSE(starts_with(o.name, kind)) << o.name;
  for (const char* m :
       {"street/leaves-hedge", "street/railing-metal", "street/bollard", "street/wire"})
    EXPECT_LT(plain.find_material(m), 0) << m;
  // The street's other objects keep their draws: the same objects, in the same order, with
  // the same meshes, except the tree crowns, which are now leaf clusters.
  std::size_t k = 0;
  for (; k < plain.objects.size(); ++k) {
    const Object &a = plain.objects[k], &b = rich.objects[k];
    ASSERT_EQ(a.name, b.name);
    EXPECT_EQ(a.instance, b.instance);
    const bool crown = starts_with(a.name, "tree-") && a.semantic == SemanticClass::kVegetation;
    if (crown) {
      // 12 clusters per blob in place of the blob: more triangles, about the same place.
      EXPECT_GT(b.mesh.triangles.size(), a.mesh.triangles.size()) << a.name;
      Vec3f lo_a = a.mesh.vertices[0], hi_a = lo_a, lo_b = b.mesh.vertices[0], hi_b = lo_b;
      for (const Vec3f& v : a.mesh.vertices) {
        lo_a = lo_a.cwiseMin(v);
        hi_a = hi_a.cwiseMax(v);
      }
      for (const Vec3f& v : b.mesh.vertices) {
        lo_b = lo_b.cwiseMin(v);
        hi_b = hi_b.cwiseMax(v);
      }
      EXPECT_LT((0.5f * (lo_a + hi_a) - 0.5f * (lo_b + hi_b)).norm(), 1.5f) << a.name;
      EXPECT_LT((hi_b - lo_b).maxCoeff(), 1.5f * (hi_a - lo_a).maxCoeff()) << a.name;
    } else {
      EXPECT_EQ(a.mesh.vertices, b.mesh.vertices) << a.name;
    }
  }
  // The new objects come after, each kind with its class; instance ids new and one per thing
  // (a bollard and its band share one).
  std::set<std::uint32_t> old_ids;
  for (const Object& o : plain.objects) old_ids.insert(o.instance);
  std::map<std::string, std::size_t> count;
  std::map<std::uint32_t, std::string> owner;
  const float half_road = static_cast<float>(0.5 * base.road_width_m);
  for (; k < rich.objects.size(); ++k) {
    const Object& o = rich.objects[k];
    const std::string kind = o.name.substr(0, o.name.find('-'));
    ++count[kind];
    EXPECT_EQ(old_ids.count(o.instance), 0u) << o.name;
    const std::string thing = o.name.substr(0, o.name.find('/'));
    const auto [it, fresh] = owner.emplace(o.instance, thing);
    EXPECT_TRUE(fresh || it->second == thing) << o.name << " shares " << o.instance;
    const SemanticClass want = kind == "hedge"     ? SemanticClass::kVegetation
                               : kind == "railing" ? SemanticClass::kFence
                                                   : SemanticClass::kPole;
    EXPECT_EQ(o.semantic, want) << o.name;
    float lo_z = 1e9f, lo_y = 1e9f, hi_y = -1e9f;
    for (const Vec3f& v : o.mesh.vertices) {
      lo_z = std::min(lo_z, v.z());
      lo_y = std::min(lo_y, std::abs(v.y()));
      hi_y = std::max(hi_y, std::abs(v.y()));
    }
    if (kind == "wire") {
      EXPECT_GT(lo_z, 4.0f) << o.name;  // overhead, above any truck
    }
    if (kind == "bollard" || kind == "railing") {  // on the sidewalk, just behind the kerb
      EXPECT_GT(lo_y, half_road + 0.15f - 1e-3f) << o.name;
      EXPECT_LT(hi_y, half_road + 0.15f + 0.5f) << o.name;
    }
    if (kind == "hedge") {  // in the front garden, behind the sidewalk
      EXPECT_GT(lo_y, half_road + 0.15f + static_cast<float>(base.sidewalk_width_m) - 0.3f);
    }
  }
  for (const char* kind : {"hedge", "railing", "bollard", "wire"})
    EXPECT_GT(count[kind], 3u) << kind;
  // Seeded: the same street again.
  Scene again;
  generate_street(again, with_clutter(), 7);
  ASSERT_EQ(again.objects.size(), rich.objects.size());
  for (std::size_t i = 0; i < rich.objects.size(); ++i)
    ASSERT_EQ(again.objects[i].mesh.vertices, rich.objects[i].mesh.vertices);
}

TEST(Street, BadEdgeClutterSettingsNameTheKey) {
  struct Bad {
    const char* key;
    void (*set)(StreetSettings&);
  };
  const Bad bad[] = {
      {"crown_clusters", [](StreetSettings& s) { s.crown_clusters = -1; }},
      {"crown_clusters", [](StreetSettings& s) { s.crown_clusters = 65; }},
      {"hedge_coverage", [](StreetSettings& s) { s.hedge_coverage = 1.5; }},
      {"railing_coverage", [](StreetSettings& s) { s.railing_coverage = -0.1; }},
      {"bollard_spacing_m", [](StreetSettings& s) { s.bollard_spacing_m = 0.5; }},
      {"bollard_spacing_m", [](StreetSettings& s) { s.bollard_spacing_m = -2.0; }},
  };
  for (const Bad& b : bad) {
    StreetSettings s;
    b.set(s);
    Scene scene;
    try {
      generate_street(scene, s, 1);
      ADD_FAILURE() << "accepted a bad " << b.key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(b.key), std::string::npos) << e.what();
    }
  }
  // In a scene file: the file, the line and the key.
  for (const char* text :
       {"street:\n  hedge_coverage: 2\n", "street:\n  crown_clusters: 2.5\n",
        "street:\n  bollard_spacing_m: 0.5\n", "street:\n  overhead_wires: maybe\n"}) {
    const std::string msg = scene_error(text, "clutter.yaml");
    const std::string line = text;
    const std::string key = line.substr(10, line.find(':', 10) - 10);
    EXPECT_NE(msg.find("clutter.yaml:2: '" + key + "'"), std::string::npos) << msg;
  }
  // Read from a scene file: the keys reach the street.
  const Scene scene = parse_scene(
      "street:\n  crown_clusters: 8\n  railing_coverage: 1\n  bollard_spacing_m: 5\n"
      "  overhead_wires: true\n  hedge_coverage: 1\n  building_setback_m: 3\n",
      "clutter.yaml");
  std::set<std::string> kinds;
  for (const Object& o : scene.objects) kinds.insert(o.name.substr(0, o.name.find('-')));
  for (const char* kind : {"hedge", "railing", "bollard", "wire"}) EXPECT_TRUE(kinds.count(kind));
}

TEST(Street, PresetsLoad) {
  for (const char* name : {"street", "canyon", "suburban"}) {
    const Scene scene = load_scene(resolve_scene_path(name));
    EXPECT_GT(scene.triangle_count(), 20000u) << name;
    EXPECT_TRUE(scene.trajectory.is_spline()) << name;
  }
  const Scene dense = load_scene(resolve_scene_path("street-1m"));
  EXPECT_GT(dense.triangle_count(), 800000u);
  EXPECT_LT(dense.triangle_count(), 1300000u);
  EXPECT_THROW(resolve_scene_path("no-such-preset"), ConfigError);
  // The seed override changes the layout.
  EXPECT_NE(load_scene(resolve_scene_path("street"), 99).triangle_count(),
            load_scene(resolve_scene_path("street")).triangle_count());
}

}  // namespace
}  // namespace calibench::scenes

// Hostile environments (issue #23): a full disk, a read-only output folder, an input file that
// disappears mid-run and an output folder that holds another run's data each give a clear error
// that names the path, a non-zero exit, and no partial output under a final name. The disk
// cases need root (a size-limited or read-only tmpfs); elsewhere they are skipped with a message.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;

namespace {

const fs::path kExe = fs::path(CALIBENCH_BINARY_DIR) / "bin" / "calibench";
const fs::path kKitti = fs::path(CALIBENCH_SHARED_DATA) / "kitti-object";

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Outcome {
  int rc = -1;
  std::string err;
};

Outcome run(const std::string& args, const fs::path& work) {
  const std::string cmd = kExe.string() + " " + args + " > /dev/null 2> " +
                          (work / "err.txt").string() + " < /dev/null";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(work / "err.txt")};
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("calibench-hostile-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path write_spec(const fs::path& dir, const fs::path& data, int trials) {
  std::ofstream spec(dir / "spec.yaml");
  spec << "seed: 1\ntrials_per_frame: " << trials
       << "\nranges: [5deg/0.2m]\ndatasets: [{label: d, domain: real, path: " << data.string()
       << "}]\nmethods: [identity, perturbed-oracle]\n";
  return dir / "spec.yaml";
}

// Every line of records.jsonl is whole JSON.
void expect_whole_records(const fs::path& file) {
  const std::string text = slurp(file);
  if (text.empty()) return;
  EXPECT_EQ(text.back(), '\n') << file << " ends in a torn line";
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);)
    EXPECT_FALSE(nlohmann::json::parse(line, nullptr, false).is_discarded()) << file << ": " << line;
}

// A tmpfs of `size` at `dir` (read-only with `ro`); false where this process may not mount.
bool mount_tmpfs(const fs::path& dir, const std::string& options) {
  fs::create_directories(dir);
  return ::mount("tmpfs", dir.c_str(), "tmpfs", 0, options.c_str()) == 0;
}

}  // namespace

TEST(HostileEnvironment, AFullDiskIsAnErrorNamingTheFileAndLeavesNoTornRecord) {
  ASSERT_TRUE(fs::exists(kKitti)) << "missing the shared KITTI samples " << kKitti;
  const fs::path dir = fresh_dir("full");
  const fs::path spec = write_spec(dir, kKitti, 40);
  if (!mount_tmpfs(dir / "disk", "size=48k"))
    GTEST_SKIP() << "cannot mount a size-limited tmpfs here (needs root): " << std::strerror(errno);
  const Outcome o = run("sweep " + spec.string() + " --out " + (dir / "disk" / "out").string() +
                            " --quiet",
                        dir);
  EXPECT_EQ(o.rc, 1) << o.err;
  EXPECT_NE(o.err.find((dir / "disk" / "out").string()), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("No space left on device"), std::string::npos) << o.err;
  expect_whole_records(dir / "disk" / "out" / "records.jsonl");
  ::umount(dir.string().append("/disk").c_str());
  fs::remove_all(dir);
}

TEST(HostileEnvironment, AReadOnlyOutputFolderIsAnErrorNamingIt) {
  ASSERT_TRUE(fs::exists(kKitti)) << "missing the shared KITTI samples " << kKitti;
  const fs::path dir = fresh_dir("ro");
  const fs::path spec = write_spec(dir, kKitti, 2);
  if (!mount_tmpfs(dir / "ro", "ro,size=64k"))
    GTEST_SKIP() << "cannot mount a read-only tmpfs here (needs root): " << std::strerror(errno);
  for (const std::string& cmd :
       {"sweep " + spec.string() + " --out " + (dir / "ro" / "out").string() + " --quiet",
        "generate --preset fixture --frames 2 --quiet --out " + (dir / "ro" / "seq").string()}) {
    const Outcome o = run(cmd, dir);
    EXPECT_EQ(o.rc, 1) << cmd << "\n" << o.err;
    EXPECT_NE(o.err.find((dir / "ro").string()), std::string::npos) << o.err;
    EXPECT_NE(o.err.find("Read-only file system"), std::string::npos) << o.err;
  }
  ::umount(dir.string().append("/ro").c_str());
  fs::remove_all(dir);
}

TEST(HostileEnvironment, AFileGoneWhenItsFrameIsReadIsAnErrorNamingIt) {
  ASSERT_TRUE(fs::exists(kKitti)) << "missing the shared KITTI samples " << kKitti;
  const fs::path dir = fresh_dir("deleted");
  // A copy of the shared frames whose last image is gone: the folder still lists the frame
  // (by its scan), so the sweep starts, runs the first frames and fails when it reads this one,
  // as when a file is deleted under a running sweep.
  fs::copy(kKitti, dir / "data", fs::copy_options::recursive);
  const fs::path spec = write_spec(dir, dir / "data", 5);
  const fs::path victim = dir / "data" / "image_2" / "000008.png";
  ASSERT_TRUE(fs::remove(victim));
  const Outcome o =
      run("sweep " + spec.string() + " --out " + (dir / "out").string() + " --quiet", dir);
  EXPECT_EQ(o.rc, 1) << o.err;
  EXPECT_NE(o.err.find(victim.string()), std::string::npos) << o.err;
  expect_whole_records(dir / "out" / "records.jsonl");
  // Once the file is back, the run resumes and completes: 3 frames x 5 trials x 2 methods.
  fs::copy_file(kKitti / "image_2" / "000008.png", victim);
  EXPECT_EQ(run("sweep " + spec.string() + " --out " + (dir / "out").string() + " --quiet", dir).rc,
            0);
  std::size_t lines = 0;
  std::istringstream in(slurp(dir / "out" / "records.jsonl"));
  for (std::string line; std::getline(in, line);) lines += line.empty() ? 0 : 1;
  EXPECT_EQ(lines, 30u);
  fs::remove_all(dir);
}

TEST(HostileEnvironment, AnOutputFolderOfAnotherRunIsRefusedAndLeftAsItWas) {
  ASSERT_TRUE(fs::exists(kKitti)) << "missing the shared KITTI samples " << kKitti;
  const fs::path dir = fresh_dir("other");
  const fs::path spec = write_spec(dir, kKitti, 2);
  ASSERT_EQ(run("sweep " + spec.string() + " --out " + (dir / "out").string() + " --quiet", dir).rc,
            0);
  const std::string records = slurp(dir / "out" / "records.jsonl");
  const std::string manifest = slurp(dir / "out" / "manifest.json");
  // Another spec into the same folder: refused, naming it; nothing there changes.
  const fs::path other = dir / "other";
  fs::create_directories(other);
  const fs::path spec2 = write_spec(other, kKitti, 3);
  const Outcome o = run("sweep " + spec2.string() + " --out " + (dir / "out").string() + " --quiet", dir);
  EXPECT_EQ(o.rc, 1) << o.err;
  EXPECT_NE(o.err.find((dir / "out").string()), std::string::npos) << o.err;
  EXPECT_NE(o.err.find("different spec"), std::string::npos) << o.err;
  EXPECT_EQ(slurp(dir / "out" / "records.jsonl"), records);
  EXPECT_EQ(slurp(dir / "out" / "manifest.json"), manifest);
  // A generated sequence into a folder that holds something else: refused unless --force.
  fs::create_directories(dir / "seq");
  { std::ofstream(dir / "seq" / "notes.txt") << "someone's notes\n"; }
  const Outcome g = run("generate --preset fixture --frames 2 --quiet --out " + (dir / "seq").string(), dir);
  EXPECT_EQ(g.rc, 1) << g.err;
  EXPECT_NE(g.err.find((dir / "seq").string()), std::string::npos) << g.err;
  EXPECT_EQ(slurp(dir / "seq" / "notes.txt"), "someone's notes\n");
  fs::remove_all(dir);
}

// The `blort` command line as a user meets it: runs the built executable as a subprocess
// (posix_spawn, no shell) and checks exit codes, stderr and the files it writes.
//
// Bad input must give a non-zero exit status and exactly one line on stderr that names the
// offending file or option — never a crash or a signal. The positive cases run the whole job on
// small generated sequences: CSV format, overlay video, the three ways to give the initial pose,
// and texture capture onto an untextured model.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "blort/core/mesh.h"
#include "blort/core/pose_io.h"
#include "blort/tracker/tracker.h"

#ifndef BLORT_CLI_PATH
#error "BLORT_CLI_PATH (the built blort executable) must be defined by tests/CMakeLists.txt"
#endif

extern char** environ;

namespace fs = std::filesystem;
using namespace blort;

namespace {

/// How a `blort` run ended.
struct RunResult {
  bool exited = false;  ///< false: killed by a signal (crash) or by the watchdog
  int code = -1;        ///< exit status when exited
  int signal = 0;       ///< terminating signal otherwise
  std::string out, err;
};

std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void writeFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> result;
  std::stringstream ss(text);
  for (std::string line; std::getline(ss, line);) result.push_back(line);
  return result;
}

/// Runs `blort args...`; stdout/stderr go to files in `dir` (no pipes to deadlock on). A
/// watchdog kills a run that takes longer than timeout_s.
RunResult runBlort(const std::vector<std::string>& args, const fs::path& dir, int timeout_s = 240) {
  static int counter = 0;
  const std::string tag = std::to_string(counter++);
  const fs::path out_path = dir / ("stdout_" + tag + ".txt");
  const fs::path err_path = dir / ("stderr_" + tag + ".txt");
  std::vector<std::string> argv_storage = {BLORT_CLI_PATH};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_path.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  // The child inherits the environment, except that its ASan leak check is off (inert without
  // BLORT_SANITIZE): Mesa and the GStreamer plugins OpenCV probes leak from modules that are
  // dlclose()d before exit, which no suppression can name. ASan/UBSan errors still abort it.
  std::vector<std::string> env_storage;
  bool asan_options_seen = false;
  for (char** e = environ; *e; ++e) {
    std::string entry = *e;
    if (entry.rfind("ASAN_OPTIONS=", 0) == 0) {
      entry += ":detect_leaks=0";
      asan_options_seen = true;
    }
    env_storage.push_back(entry);
  }
  if (!asan_options_seen) env_storage.push_back("ASAN_OPTIONS=detect_leaks=0");
  std::vector<char*> envp;
  for (std::string& e : env_storage) envp.push_back(e.data());
  envp.push_back(nullptr);

  pid_t pid = 0;
  const int spawn_error = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&actions);
  RunResult result;
  if (spawn_error != 0) {
    result.err = std::string("posix_spawn failed: ") + std::strerror(spawn_error);
    return result;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  int status = 0;
  for (;;) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (done < 0 && errno != EINTR) {
      result.err = "waitpid failed";
      return result;
    }
    if (std::chrono::steady_clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      result.err = "timed out after " + std::to_string(timeout_s) + " s";
      return result;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  result.exited = WIFEXITED(status);
  result.code = result.exited ? WEXITSTATUS(status) : -1;
  result.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  result.out = readFile(out_path);
  result.err = readFile(err_path);
  return result;
}

std::string describe(const std::vector<std::string>& args, const RunResult& r) {
  std::string cmd = "blort";
  for (const std::string& a : args) cmd += " '" + a + "'";
  return cmd + "\n  exited=" + std::to_string(r.exited) + " code=" + std::to_string(r.code) +
         " signal=" + std::to_string(r.signal) + "\n  stderr: " + r.err + "\n  stdout: " + r.out;
}

/// A generated sequence on disk (`blort generate`): frames, camera, ground truth, model.
struct GeneratedSequence {
  fs::path dir;
  std::string frames() const { return (dir / "frames" / "%04d.png").string(); }
  std::string camera() const { return (dir / "camera.yaml").string(); }
  std::string groundtruth() const { return (dir / "groundtruth.csv").string(); }
  std::string model() const { return (dir / "model.obj").string(); }
};

class cli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("blort_test_cli_" + std::string(info->test_suite_name()) +
                                        "_" + info->name() + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    if (!HasFailure()) fs::remove_all(dir_, ec);  // keep the evidence of a failure
  }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  RunResult run(const std::vector<std::string>& args, int timeout_s = 240) {
    return runBlort(args, dir_, timeout_s);
  }

  /// Runs blort and expects a clean success.
  RunResult runOk(const std::vector<std::string>& args, int timeout_s = 240) {
    RunResult r = run(args, timeout_s);
    EXPECT_TRUE(r.exited && r.code == 0) << describe(args, r);
    return r;
  }

  /// Runs blort and expects bad-input handling: a normal exit with a non-zero code (exactly
  /// `code` when given), and exactly one stderr line that contains every string of `mentions`.
  void expectRejected(const std::vector<std::string>& args,
                      const std::vector<std::string>& mentions, int code = -1) {
    const RunResult r = run(args, 120);
    EXPECT_TRUE(r.exited) << "crashed or hung: " << describe(args, r);
    if (!r.exited) return;
    if (code >= 0)
      EXPECT_EQ(r.code, code) << describe(args, r);
    else
      EXPECT_NE(r.code, 0) << describe(args, r);
    const auto err = lines(r.err);
    EXPECT_EQ(err.size(), 1u) << "expected exactly one line on stderr: " << describe(args, r);
    for (const std::string& m : mentions)
      EXPECT_NE(r.err.find(m), std::string::npos)
          << "stderr does not mention '" << m << "': " << describe(args, r);
  }

  /// `blort generate --frames N --out DIR/name`.
  GeneratedSequence generate(int frames, const std::string& name = "seq") {
    GeneratedSequence seq{dir_ / name};
    runOk({"generate", "--frames", std::to_string(frames), "--out", seq.dir.string()});
    return seq;
  }

  fs::path dir_;
};

/// Bad input: small hand-made files, all valid except the one a test breaks. The job reads the
/// video, then the camera, then the model, so every input in front of the broken one is valid.
class cliBadInput : public cli {
 protected:
  void SetUp() override {
    cli::SetUp();
    fs::create_directories(dir_ / "frames");
    cv::Mat frame(48, 64, CV_8UC3, cv::Scalar(40, 90, 160));
    cv::rectangle(frame, cv::Rect(20, 12, 24, 20), cv::Scalar(220, 220, 220), cv::FILLED);
    for (int i = 0; i < 3; ++i) {
      char name[32];
      std::snprintf(name, sizeof(name), "%04d.png", i);
      ASSERT_TRUE(cv::imwrite((dir_ / "frames" / name).string(), frame));
    }
    frames_ = (dir_ / "frames" / "%04d.png").string();
    camera_ = path("camera.yaml");
    writeCamera(camera_, 64, 48);
    // A 4 cm textured cube (OBJ + MTL + PNG).
    model_ = path("cube.obj");
    writeFile(model_,
              "mtllib cube.mtl\nusemtl tex\n"
              "v -0.02 -0.02 -0.02\nv 0.02 -0.02 -0.02\nv 0.02 0.02 -0.02\nv -0.02 0.02 -0.02\n"
              "v -0.02 -0.02 0.02\nv 0.02 -0.02 0.02\nv 0.02 0.02 0.02\nv -0.02 0.02 0.02\n"
              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
              "f 1/1 4/4 3/3 2/2\nf 5/1 6/2 7/3 8/4\nf 1/1 2/2 6/3 5/4\n"
              "f 2/1 3/2 7/3 6/4\nf 3/1 4/2 8/3 7/4\nf 4/1 1/2 5/3 8/4\n");
    writeFile(path("cube.mtl"), "newmtl tex\nKd 1 1 1\nmap_Kd cube.png\n");
    ASSERT_TRUE(cv::imwrite(path("cube.png"), cv::Mat(16, 16, CV_8UC3, cv::Scalar(10, 200, 90))));
    init_ = path("init.csv");
    writeFile(init_, "frame,tx,ty,tz,qx,qy,qz,qw\n0,0,0,0.5,0,0,0,1\n");
  }

  static void writeCamera(const std::string& file, int width, int height) {
    writeFile(file, "%YAML:1.0\n---\nimage_width: " + std::to_string(width) +
                        "\nimage_height: " + std::to_string(height) +
                        "\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                        "   data: [ 60., 0., 31.5, 0., 60., 23.5, 0., 0., 1. ]\n");
  }

  static void writeRandomBytes(const std::string& file, size_t size, unsigned seed) {
    std::mt19937 rng(seed);
    std::string bytes(size, '\0');
    for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
    writeFile(file, bytes);
  }

  /// `blort track` on the valid inputs with the given replacements/extra options.
  std::vector<std::string> track(const std::vector<std::string>& overrides) const {
    std::vector<std::string> args = {"track"};
    auto has = [&](const std::string& key) {
      for (const std::string& o : overrides)
        if (o == key) return true;
      return false;
    };
    const bool custom_init = has("--init") || has("--init-pose") || has("--init-visp");
    if (!has("--model")) args.insert(args.end(), {"--model", model_});
    if (!has("--camera")) args.insert(args.end(), {"--camera", camera_});
    if (!has("--video")) args.insert(args.end(), {"--video", frames_});
    if (!custom_init) args.insert(args.end(), {"--init", init_});
    if (!has("--out")) args.insert(args.end(), {"--out", path("poses.csv")});
    args.insert(args.end(), overrides.begin(), overrides.end());
    return args;
  }

  std::string frames_, camera_, model_, init_;
};

/// Positive runs over generated sequences.
class cliTrack : public cli {};

/// Reads a track CSV and checks its format: exact header, one row per frame numbered from 0,
/// ten columns, a known state. Returns the rows.
std::vector<std::vector<std::string>> readTrackCsv(const std::string& file, size_t frames) {
  const auto text = lines(readFile(file));
  EXPECT_FALSE(text.empty()) << file << " is empty";
  if (text.empty()) return {};
  EXPECT_EQ(text[0], "frame,tx,ty,tz,qx,qy,qz,qw,confidence,state");
  EXPECT_EQ(text.size(), frames + 1) << file;
  const std::set<std::string> states = {toString(TrackState::Ok), toString(TrackState::Occluded),
                                        toString(TrackState::Lost)};
  std::vector<std::vector<std::string>> rows;
  for (size_t i = 1; i < text.size(); ++i) {
    std::vector<std::string> fields;
    std::stringstream ss(text[i]);
    for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
    EXPECT_EQ(fields.size(), 10u) << text[i];
    if (fields.size() != 10) continue;
    EXPECT_EQ(fields[0], std::to_string(i - 1)) << "rows must be numbered from 0: " << text[i];
    for (int c = 1; c <= 8; ++c) EXPECT_TRUE(std::isfinite(std::stod(fields[c]))) << text[i];
    EXPECT_TRUE(states.count(fields[9])) << "unknown state in " << text[i];
    rows.push_back(fields);
  }
  return rows;
}

/// All estimates within max_m of the ground truth's translation (a loose sanity bound: the
/// runs start on the true pose and last a few frames).
void expectNearTruth(const std::string& poses_csv, const std::string& truth_csv, double max_m) {
  const auto estimates = readPoseCsv(poses_csv);
  const auto truth = readPoseCsv(truth_csv);
  ASSERT_LE(estimates.size(), truth.size());
  for (size_t i = 0; i < estimates.size(); ++i) {
    const Eigen::Vector3d delta =
        estimates[i].camera_T_object.translation() - truth[i].camera_T_object.translation();
    const double d = delta.norm();
    EXPECT_LT(d, max_m) << poses_csv << " frame " << i;
  }
}

// ---------------------------------------------------------------------------------------------
// Help and dispatch
// ---------------------------------------------------------------------------------------------

TEST_F(cli, TopLevelHelpExitsZero) {
  for (const std::string flag : {"--help", "-h", "help"}) {
    const RunResult r = runOk({flag});
    EXPECT_NE(r.out.find("usage: blort <command>"), std::string::npos) << r.out;
    for (const char* command : {"track", "demo", "generate", "bench"})
      EXPECT_NE(r.out.find(command), std::string::npos) << command;
  }
}

TEST_F(cli, EachSubcommandHelpExitsZero) {
  for (const std::string command : {"track", "demo", "generate", "bench"}) {
    const RunResult r = runOk({command, "--help"});
    EXPECT_NE(r.out.find("usage: blort " + command), std::string::npos) << r.out;
  }
  // --help wins over other (even invalid) options.
  const RunResult r = runOk({"track", "--model", "missing.obj", "--help"});
  EXPECT_NE(r.out.find("--init-visp"), std::string::npos);
}

TEST_F(cli, BenchReportsTrackingAndRecognitionTimes) {
  // A small bench: Table II, the per-stage breakdown and recognition time per object; the box
  // is learned from rendered views and must be recognised in most of its frames.
  const RunResult r = runOk({"bench", "--objects", "box", "--budgets", "2x50", "--frames", "12",
                             "--recognition-frames", "3"},
                            600);
  EXPECT_NE(r.out.find("### Table II"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| box | 6 |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("| box | 2x50 |"), std::string::npos) << r.out;
  const size_t row = r.out.find("| box | 18 | ");
  ASSERT_NE(row, std::string::npos) << r.out;
  // | box | 18 | F -> E | frames | found | exact | ...
  std::vector<std::string> cells;
  std::stringstream line(r.out.substr(row, r.out.find('\n', row) - row));
  for (std::string cell; std::getline(line, cell, '|');) cells.push_back(cell);
  ASSERT_GE(cells.size(), 7u) << r.out;
  EXPECT_EQ(std::stoi(cells[4]), 3);
  EXPECT_GE(std::stoi(cells[5]), 2) << "box recognised in fewer than 2 of 3 frames";
}

// track --write-config writes every key of the configuration in effect, which --config reads
// back unchanged; it needs no model, camera or video.
TEST_F(cli, TrackWritesItsConfigurationAsATemplate) {
  const std::string first = path("first.yaml"), second = path("second.yaml");
  runOk({"track", "--write-config", first, "--particles", "3x100", "--backend", "cpu"});
  const std::string text = readFile(first);
  for (const char* line : {"filter_iterations: 3", "filter_particles: 100", "backend: cpu",
                           "camera_edges_spread_levels: 4", "quality_lost_frames: 8"})
    EXPECT_NE(text.find(line), std::string::npos) << line << " not in\n" << text;
  runOk({"track", "--config", first, "--write-config", second});
  EXPECT_EQ(readFile(second), text);
  expectRejected({"track", "--write-config", path("no_such_dir/cfg.yaml")},
                 {"no_such_dir/cfg.yaml"});
}

TEST_F(cli, NoArgumentsPrintsUsageAndExitsTwo) {
  const RunResult r = run({});
  EXPECT_TRUE(r.exited);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("usage: blort"), std::string::npos);
}

TEST_F(cli, UnknownSubcommandExitsTwo) {
  const RunResult r = run({"frobnicate", "--out", "x"});
  EXPECT_TRUE(r.exited);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(lines(r.err).size(), 1u) << r.err;
  EXPECT_NE(r.err.find("frobnicate"), std::string::npos) << r.err;
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

TEST_F(cliBadInput, UnknownOption) {
  expectRejected(track({"--frobnicate", "3"}), {"--frobnicate"});
  expectRejected({"generate", "--out", path("g"), "--bogus"}, {"--bogus"});
  expectRejected(track({"stray"}), {"stray"});
  expectRejected(track({"--particles"}), {"--particles", "value"});
}

TEST_F(cliBadInput, MissingModel) {
  const std::string missing = path("no_such_model.obj");
  expectRejected(track({"--model", missing}), {"no_such_model.obj", "not found"});
}

TEST_F(cliBadInput, CorruptObjModel) {
  const std::string bad = path("garbage.obj");
  writeRandomBytes(bad, 4096, 1);
  expectRejected(track({"--model", bad}), {"garbage.obj"});
}

TEST_F(cliBadInput, EmptyGlbModel) {
  const std::string empty = path("empty.glb");
  writeFile(empty, "");
  expectRejected(track({"--model", empty}), {"empty.glb"});
}

TEST_F(cliBadInput, MissingTextureInMtl) {
  writeFile(path("cube.mtl"), "newmtl tex\nKd 1 1 1\nmap_Kd no_such_texture.png\n");
  expectRejected(track({}), {"no_such_texture.png", "not found"});
}

TEST_F(cliBadInput, CorruptTextureInMtl) {
  writeRandomBytes(path("cube.png"), 2048, 2);
  expectRejected(track({}), {"cube.png"});
}

TEST_F(cliBadInput, MissingVideo) {
  expectRejected(track({"--video", path("no_such_video.mp4")}), {"no_such_video.mp4", "not found"});
}

TEST_F(cliBadInput, CorruptVideo) {
  const std::string bad = path("garbage.mp4");
  writeRandomBytes(bad, 8192, 3);
  expectRejected(track({"--video", bad}), {"garbage.mp4"});
}

TEST_F(cliBadInput, ImagePatternMatchingNoFiles) {
  const std::string pattern = (dir_ / "frames" / "img_%04d.jpg").string();
  expectRejected(track({"--video", pattern}), {"img_%04d.jpg"});
}

TEST_F(cliBadInput, MissingCameraFile) {
  expectRejected(track({"--camera", path("no_such_camera.yaml")}),
                 {"no_such_camera.yaml", "not found"});
}

TEST_F(cliBadInput, CorruptCameraYaml) {
  const std::string bad = path("broken_camera.yaml");
  writeFile(bad, "%YAML:1.0\n---\nimage_width: [ 640,\n  camera_matrix: {{{ :\n");
  expectRejected(track({"--camera", bad}), {"broken_camera.yaml"});
  const std::string noise = path("noise_camera.yaml");
  writeRandomBytes(noise, 1024, 4);
  expectRejected(track({"--camera", noise}), {"noise_camera.yaml"});
}

TEST_F(cliBadInput, CameraYamlLackingCameraMatrix) {
  const std::string partial = path("partial_camera.yaml");
  writeFile(partial, "%YAML:1.0\n---\nimage_width: 64\nimage_height: 48\n");
  expectRejected(track({"--camera", partial}), {"partial_camera.yaml", "camera_matrix"});
}

TEST_F(cliBadInput, InitPoseWithNaN) {
  expectRejected(track({"--init-pose", "nan,0,0.5,0,0,0,1"}), {"nan,0,0.5,0,0,0,1"});
}

TEST_F(cliBadInput, InitPoseWithZeroQuaternion) {
  expectRejected(track({"--init-pose", "0,0,0.5,0,0,0,0"}), {"0,0,0.5,0,0,0,0", "quaternion"});
}

TEST_F(cliBadInput, InitPoseMalformed) {
  expectRejected(track({"--init-pose", "0,0,0.5"}), {"0,0,0.5"});
  expectRejected(track({"--init-pose", "0,0,0.5,0,0,x,1"}), {"'x'"});
}

TEST_F(cliBadInput, InitCsvWithBadHeader) {
  const std::string bad = path("bad_header.csv");
  writeFile(bad, "frame,x,y,z,a,b,c,d\n0,0,0,0.5,0,0,0,1\n");
  expectRejected(track({"--init", bad}), {"bad_header.csv", "header"});
}

TEST_F(cliBadInput, InitFilesMissingOrBroken) {
  expectRejected(track({"--init", path("no_such_init.csv")}), {"no_such_init.csv"});
  expectRejected(track({"--init-visp", path("no_such.pos")}), {"no_such.pos"});
  const std::string short_pos = path("short.pos");
  writeFile(short_pos, "0 0 0.5\n");
  expectRejected(track({"--init-visp", short_pos}), {"short.pos"});
  expectRejected(track({"--init", init_, "--init-pose", "0,0,0.5,0,0,0,1"}), {"--init"});
}

TEST_F(cliBadInput, MalformedParticleBudget) {
  expectRejected(track({"--particles", "3x"}), {"3x"});
  expectRejected(track({"--particles", "x100"}), {"x100"});
  expectRejected(track({"--particles", "0x0"}), {"0x0"});
}

TEST_F(cliBadInput, MalformedNumbers) {
  expectRejected(track({"--max-frames", "abc"}), {"--max-frames", "abc"});
  expectRejected(track({"--max-frames", "1e20"}), {"--max-frames"});
  expectRejected(track({"--max-frames", "nan"}), {"--max-frames"});
  expectRejected(track({"--scale", "0"}), {"--scale"});
  expectRejected(track({"--scale", "-1"}), {"--scale"});
  expectRejected(track({"--capture-texture-at", "first"}), {"first"});
  expectRejected({"generate", "--out", path("g"), "--frames", "2.5"}, {"--frames"});
  expectRejected({"generate", "--out", path("g"), "--frames", "0"}, {"frames"});
}

TEST_F(cliBadInput, UnwritableOutputs) {
  const std::string nowhere = path("no_such_dir/poses.csv");
  expectRejected(track({"--out", nowhere}), {"no_such_dir/poses.csv"});
  const std::string overlay = path("no_such_dir/overlay.avi");
  expectRejected(track({"--overlay", overlay}), {"no_such_dir/overlay.avi"});
  // Checked before tracking starts, not after the whole video.
  const std::string model = path("no_such_dir/model.obj");
  expectRejected(track({"--save-model", model}), {"no_such_dir/model.obj"});
}

TEST_F(cliBadInput, MissingTrackerConfig) {
  expectRejected(track({"--config", path("no_such_config.yaml")}), {"no_such_config.yaml"});
}

TEST_F(cliBadInput, MisspeltConfigKey) {
  // A key the configuration does not have is named, not ignored.
  const std::string typo = path("typo_config.yaml");
  writeFile(typo, "%YAML:1.0\n---\nfilter_particles: 150\nfilter_iteratoins: 3\n");
  expectRejected(track({"--config", typo}),
                 {"typo_config.yaml", "unknown key 'filter_iteratoins'"});
}

TEST_F(cliBadInput, FramesOfDifferentSizeThanCamera) {
  const GeneratedSequence seq = generate(3);
  const std::string small = path("camera_320x240.yaml");
  writeCamera(small, 320, 240);
  expectRejected({"track", "--model", seq.model(), "--camera", small, "--video", seq.frames(),
                  "--init", seq.groundtruth(), "--out", path("poses.csv")},
                 {"camera_320x240.yaml", "640x480", "320x240"});
}

// ---------------------------------------------------------------------------------------------
// Full runs
// ---------------------------------------------------------------------------------------------

TEST_F(cliTrack, GenerateThenTrackWritesCsvAndOverlay) {
  const GeneratedSequence seq = generate(5);
  ASSERT_TRUE(fs::exists(seq.groundtruth()));
  const std::string poses = path("poses.csv");
  const std::string overlay = path("overlay.avi");
  runOk({"track", "--model", seq.model(), "--camera", seq.camera(), "--video", seq.frames(),
         "--init", seq.groundtruth(), "--out", poses, "--overlay", overlay});
  readTrackCsv(poses, 5);
  expectNearTruth(poses, seq.groundtruth(), 0.03);

  ASSERT_TRUE(fs::exists(overlay));
  EXPECT_GT(fs::file_size(overlay), 0u);
  cv::VideoCapture video(overlay);
  ASSERT_TRUE(video.isOpened()) << overlay;
  int frames = 0;
  for (cv::Mat frame; video.read(frame); ++frames) {
    EXPECT_EQ(frame.cols, 640);
    EXPECT_EQ(frame.rows, 480);
  }
  EXPECT_EQ(frames, 5);
}

TEST_F(cliTrack, InitPoseAndInitVisp) {
  const GeneratedSequence seq = generate(3);
  const Isometry3d truth0 = readPoseCsv(seq.groundtruth()).front().camera_T_object;

  const std::string from_pose = path("from_pose.csv");
  runOk({"track", "--model", seq.model(), "--camera", seq.camera(), "--video", seq.frames(),
         "--init-pose", formatPose(truth0), "--out", from_pose, "--max-frames", "2", "--quiet"});
  readTrackCsv(from_pose, 2);
  expectNearTruth(from_pose, seq.groundtruth(), 0.03);

  // ViSP .pos: translation and theta-u (axis times angle) of the same pose.
  const Eigen::AngleAxisd aa(truth0.linear());
  const Eigen::Vector3d tu = aa.angle() * aa.axis();
  const Eigen::Vector3d t = truth0.translation();
  char text[256];
  std::snprintf(text, sizeof(text), "%.9g %.9g %.9g %.9g %.9g %.9g\n", t.x(), t.y(), t.z(), tu.x(),
                tu.y(), tu.z());
  const std::string pos = path("init.pos");
  writeFile(pos, text);
  const std::string from_visp = path("from_visp.csv");
  runOk({"track", "--model", seq.model(), "--camera", seq.camera(), "--video", seq.frames(),
         "--init-visp", pos, "--out", from_visp, "--max-frames", "2", "--quiet"});
  readTrackCsv(from_visp, 2);
  expectNearTruth(from_visp, seq.groundtruth(), 0.03);
}

TEST_F(cliTrack, UntexturedModelCapturesAndSavesTexture) {
  const GeneratedSequence seq = generate(3);
  // The generated box without materials or UVs: keep `v` lines, faces by vertex index only.
  std::string obj = "# untextured box\n";
  for (const std::string& line : lines(readFile(seq.model()))) {
    if (line.rfind("v ", 0) == 0) obj += line + "\n";
    if (line.rfind("f ", 0) == 0) {
      std::stringstream ss(line.substr(2));
      obj += "f";
      for (std::string corner; ss >> corner;) obj += " " + corner.substr(0, corner.find('/'));
      obj += "\n";
    }
  }
  const std::string plain = path("plain_box.obj");
  writeFile(plain, obj);
  const Mesh input = loadMesh(plain);
  ASSERT_GT(input.triangles.size(), 0u);
  for (bool textured : input.face_textured) ASSERT_FALSE(textured);

  const std::string saved = path("captured/box.obj");
  fs::create_directories(dir_ / "captured");
  runOk({"track", "--model", plain, "--camera", seq.camera(), "--video", seq.frames(), "--init",
         seq.groundtruth(), "--out", path("poses.csv"), "--capture-texture-at", "0", "--save-model",
         saved, "--quiet"});
  readTrackCsv(path("poses.csv"), 3);
  ASSERT_TRUE(fs::exists(saved));
  const Mesh output = loadMesh(saved);
  ASSERT_FALSE(output.texture.empty()) << saved << " has no texture";
  int textured_faces = 0;
  for (bool textured : output.face_textured) textured_faces += textured;
  EXPECT_GT(textured_faces, 0);
  cv::Scalar mean, stddev;
  cv::meanStdDev(output.texture, mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 3.0) << "captured texture is flat";
}

}  // namespace

#include "blort/recognizer/object_model.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/core/persistence.hpp>

#include "blort/core/error.h"
#include "blort/core/pose_io.h"

namespace blort {
namespace {

namespace fs = std::filesystem;
constexpr char kMagic[8] = {'B', 'L', 'O', 'R', 'T', 'C', 'B', '\0'};
constexpr uint32_t kCodebookVersion = 1;

/// FNV-1a 64-bit: detects truncation and bit rot of codebook.bin.
struct Fnv1a {
  uint64_t h = 1469598103934665603ull;
  void add(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  }
};

class Writer {
 public:
  explicit Writer(const std::string& path) : path_(path), out_(path, std::ios::binary) {
    if (!out_) throw Error(path + ": cannot write");
  }
  void raw(const void* data, size_t n) {
    out_.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
    hash_.add(data, n);
  }
  template <class T>
  void value(const T& v) {
    raw(&v, sizeof(T));
  }
  void finish() {
    const uint64_t h = hash_.h;
    out_.write(reinterpret_cast<const char*>(&h), sizeof(h));
    out_.close();
    if (!out_) throw Error(path_ + ": write error");
  }

 private:
  std::string path_;
  std::ofstream out_;
  Fnv1a hash_;
};

class Reader {
 public:
  Reader(const std::string& path, std::vector<char> bytes)
      : path_(path), bytes_(std::move(bytes)) {}
  void raw(void* data, size_t n) {
    if (n > bytes_.size() - pos_) throw Error(path_ + ": truncated codebook file");
    std::memcpy(data, bytes_.data() + pos_, n);
    pos_ += n;
  }
  template <class T>
  T value() {
    T v;
    raw(&v, sizeof(T));
    return v;
  }
  size_t remaining() const { return bytes_.size() - pos_; }

 private:
  std::string path_;
  std::vector<char> bytes_;
  size_t pos_ = 0;
};

void writeCodebook(const Codebook& book, const std::string& path) {
  Writer w(path);
  w.raw(kMagic, sizeof(kMagic));
  w.value<uint32_t>(kCodebookVersion);
  w.value<uint32_t>(128);
  w.value<uint64_t>(book.sampleCount());
  w.value<uint64_t>(book.entryCount());
  for (size_t s = 0; s < book.sampleCount(); ++s) {
    const CodebookSample& sample = book.samples()[s];
    w.raw(sample.location.data(), 3 * sizeof(float));
    w.value<int32_t>(sample.view);
    w.value<int32_t>(book.assignment()[s]);
    w.raw(sample.pixel.data(), 2 * sizeof(float));
  }
  const cv::Mat d = book.sampleDescriptors();
  for (int r = 0; r < d.rows; ++r) w.raw(d.ptr<float>(r), 128 * sizeof(float));
  const cv::Mat m = book.means();
  for (int r = 0; r < m.rows; ++r) w.raw(m.ptr<float>(r), 128 * sizeof(float));
  w.finish();
}

Codebook readCodebook(const std::string& path, const CodebookConfig& config) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": codebook file not found");
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (bytes.size() < sizeof(kMagic) + 8 || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw Error(path + ": not a blort codebook (bad magic)");
  uint64_t stored = 0;
  std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
  Fnv1a hash;
  hash.add(bytes.data(), bytes.size() - 8);
  if (hash.h != stored) throw Error(path + ": checksum mismatch (corrupt or truncated codebook)");
  bytes.resize(bytes.size() - 8);
  Reader r(path, std::move(bytes));
  char magic[8];
  r.raw(magic, 8);
  const uint32_t version = r.value<uint32_t>();
  if (version != kCodebookVersion)
    throw Error(path + ": codebook version " + std::to_string(version) +
                " is not supported (expected " + std::to_string(kCodebookVersion) + ")");
  if (r.value<uint32_t>() != 128) throw Error(path + ": descriptor size is not 128");
  const uint64_t n_samples = r.value<uint64_t>();
  const uint64_t n_entries = r.value<uint64_t>();
  const uint64_t need = n_samples * (7 * 4 + 128 * 4) + n_entries * 128 * 4;
  if (n_samples > (1u << 26) || n_entries > n_samples || need != r.remaining())
    throw Error(path + ": sample/entry counts do not match the file size");
  std::vector<CodebookSample> samples(n_samples);
  std::vector<int> assignment(n_samples);
  for (auto& s : samples) {
    r.raw(s.location.data(), 3 * sizeof(float));
    s.view = r.value<int32_t>();
    assignment[&s - samples.data()] = r.value<int32_t>();
    r.raw(s.pixel.data(), 2 * sizeof(float));
  }
  cv::Mat d(static_cast<int>(n_samples), 128, CV_32F), m(static_cast<int>(n_entries), 128, CV_32F);
  for (int i = 0; i < d.rows; ++i) r.raw(d.ptr<float>(i), 128 * sizeof(float));
  for (int i = 0; i < m.rows; ++i) r.raw(m.ptr<float>(i), 128 * sizeof(float));
  try {
    return Codebook::fromState(config, d, samples, m, assignment);
  } catch (const Error& e) {
    throw Error(path + ": " + e.what());
  }
}

}  // namespace

void saveObjectModel(const ObjectModel& object, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error(dir + ": cannot create object directory");
  saveMeshObj(object.mesh, (fs::path(dir) / "mesh.obj").string());
  writeCodebook(object.codebook, (fs::path(dir) / "codebook.bin").string());
  const std::string yaml = (fs::path(dir) / "object.yaml").string();
  cv::FileStorage fsw(yaml, cv::FileStorage::WRITE);
  if (!fsw.isOpened()) throw Error(yaml + ": cannot write");
  fsw << "format"
      << "blort-object";
  fsw << "version" << kObjectFormatVersion;
  fsw << "name" << object.name;
  fsw << "mesh"
      << "mesh.obj";
  fsw << "mesh_vertices" << static_cast<int>(object.mesh.vertices.size());
  fsw << "mesh_triangles" << static_cast<int>(object.mesh.triangles.size());
  fsw << "codebook"
      << "codebook.bin";
  fsw << "codebook_samples" << static_cast<int>(object.codebook.sampleCount());
  fsw << "codebook_entries" << static_cast<int>(object.codebook.entryCount());
  const CodebookConfig& c = object.codebook.config();
  fsw << "codebook_bandwidth" << c.bandwidth << "codebook_merge_fraction" << c.merge_fraction
      << "codebook_max_iterations" << c.max_iterations << "codebook_convergence" << c.convergence
      << "codebook_location_merge_m" << c.location_merge_m;
  const LearningInfo& info = object.info;
  fsw << "learning"
      << "{";
  fsw << "source" << info.source << "image_width" << info.image_width << "image_height"
      << info.image_height << "fx" << info.fx << "fy" << info.fy << "cx" << info.cx << "cy"
      << info.cy;
  fsw << "keyframes"
      << "[";
  for (const Keyframe& k : info.keyframes)
    fsw << "{"
        << "frame" << k.frame << "camera_T_object" << formatPose(k.camera_T_object) << "features"
        << k.features << "}";
  fsw << "]"
      << "}";
}

ObjectModel loadObjectModel(const std::string& dir) {
  if (!fs::is_directory(dir)) throw Error(dir + ": object directory not found");
  const std::string yaml = (fs::path(dir) / "object.yaml").string();
  if (!fs::exists(yaml)) throw Error(yaml + ": missing (not a blort object directory)");
  cv::FileStorage fsr;
  try {
    fsr.open(yaml, cv::FileStorage::READ);
  } catch (const cv::Exception&) {
    throw Error(yaml + ": not valid YAML");
  }
  if (!fsr.isOpened()) throw Error(yaml + ": cannot read");
  std::string format;
  fsr["format"] >> format;
  if (format != "blort-object")
    throw Error(yaml + ": format is '" + format + "', expected 'blort-object'");
  if (fsr["version"].empty() || !fsr["version"].isInt()) throw Error(yaml + ": missing version");
  const int version = static_cast<int>(fsr["version"]);
  if (version != kObjectFormatVersion)
    throw Error(yaml + ": version " + std::to_string(version) + " is not supported (expected " +
                std::to_string(kObjectFormatVersion) + ")");
  auto requireInt = [&](const char* key) {
    const cv::FileNode n = fsr[key];
    if (n.empty() || !n.isInt()) throw Error(yaml + ": missing or non-integer '" + key + "'");
    return static_cast<int>(n);
  };
  auto requireReal = [&](const char* key) {
    const cv::FileNode n = fsr[key];
    if (n.empty() || !(n.isReal() || n.isInt()))
      throw Error(yaml + ": missing number '" + key + "'");
    return static_cast<double>(n);
  };
  ObjectModel object{"", Mesh{}, Codebook{}, LearningInfo{}};
  fsr["name"] >> object.name;
  std::string mesh_file, codebook_file;
  fsr["mesh"] >> mesh_file;
  fsr["codebook"] >> codebook_file;
  if (mesh_file.empty() || codebook_file.empty())
    throw Error(yaml + ": missing 'mesh' or 'codebook' file name");
  CodebookConfig config;
  config.bandwidth = requireReal("codebook_bandwidth");
  config.merge_fraction = requireReal("codebook_merge_fraction");
  config.max_iterations = requireInt("codebook_max_iterations");
  config.convergence = requireReal("codebook_convergence");
  config.location_merge_m = requireReal("codebook_location_merge_m");
  try {
    config.validate();
  } catch (const Error& e) {
    throw Error(yaml + ": " + e.what());
  }
  const std::string mesh_path = (fs::path(dir) / mesh_file).string();
  if (!fs::exists(mesh_path)) throw Error(mesh_path + ": mesh file missing");
  object.mesh = loadMesh(mesh_path);
  object.mesh.name = object.name;
  // saveMeshObj/loadMesh keep vertices and triangles; a different count means another mesh.
  if (static_cast<int>(object.mesh.vertices.size()) != requireInt("mesh_vertices") ||
      static_cast<int>(object.mesh.triangles.size()) != requireInt("mesh_triangles"))
    throw Error(mesh_path + ": mesh does not match object.yaml (vertex/triangle counts differ)");
  object.codebook = readCodebook((fs::path(dir) / codebook_file).string(), config);
  if (static_cast<int>(object.codebook.sampleCount()) != requireInt("codebook_samples") ||
      static_cast<int>(object.codebook.entryCount()) != requireInt("codebook_entries"))
    throw Error(codebook_file +
                ": codebook does not match object.yaml (sample/entry counts differ)");
  // Every learned 3D location must lie on (near) the mesh's bounding sphere.
  const Eigen::Vector3f centre = object.mesh.boundingCenter();
  const float radius = object.mesh.boundingRadius() * 1.01f + 1e-3f;
  for (const auto& s : object.codebook.samples())
    if ((s.location - centre).norm() > radius)
      throw Error(codebook_file + ": 3D locations lie outside the mesh (mismatched codebook)");
  const cv::FileNode learning = fsr["learning"];
  if (learning.isMap()) {
    learning["source"] >> object.info.source;
    object.info.image_width = static_cast<int>(learning["image_width"]);
    object.info.image_height = static_cast<int>(learning["image_height"]);
    object.info.fx = static_cast<double>(learning["fx"]);
    object.info.fy = static_cast<double>(learning["fy"]);
    object.info.cx = static_cast<double>(learning["cx"]);
    object.info.cy = static_cast<double>(learning["cy"]);
    for (const cv::FileNode& k : learning["keyframes"]) {
      Keyframe key;
      key.frame = static_cast<int>(k["frame"]);
      key.features = static_cast<int>(k["features"]);
      std::string pose;
      k["camera_T_object"] >> pose;
      try {
        key.camera_T_object = parsePoseString(pose);
      } catch (const Error& e) {
        throw Error(yaml + ": keyframe " + std::to_string(key.frame) + ": " + e.what());
      }
      object.info.keyframes.push_back(key);
    }
  }
  return object;
}

}  // namespace blort

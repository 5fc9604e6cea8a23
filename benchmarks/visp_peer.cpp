// blort_visp_peer: benchmark-only peer runner. Tracks an image sequence with ViSP's
// vpMbGenericTracker (moving edges, KLT or both) and writes blort's pose CSV:
//   frame,tx,ty,tz,qx,qy,qz,qw,ms
// camera_T_object = ViSP's cMo (OpenCV camera axes, metres), quaternion x y z w (qw >= 0),
// ms = wall time of tracker.track() for that frame (image loading excluded).
//
// Frame `first` is tracked too: initFromPose() on it, then track() on the same image, so every
// row (the first included) is a tracked pose.  The `frame` column is the image index.
//
// Usage: blort_visp_peer --mode edge|klt|edge+klt --images "/path/image%04d.pgm" --model m.cao
//          --config m.xml --init-pos m.0.pos [--first 0] [--last N] [--verbose] --out poses.csv
// Without --last the sequence runs to the last consecutive existing image.  Settings (intrinsics,
// moving-edge and KLT parameters, face clipping) all come from the XML via loadConfigFile().
//
// Headless: no vpDisplay is created.  Links only ViSP (and through it OpenCV), not blort.
#include <visp3/core/vpConfig.h>
#include <visp3/core/vpException.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpImage.h>
#include <visp3/core/vpPoseVector.h>
#include <visp3/core/vpQuaternionVector.h>
#include <visp3/core/vpRotationMatrix.h>
#include <visp3/core/vpTranslationVector.h>
#include <visp3/io/vpImageIo.h>
#include <visp3/mbt/vpMbGenericTracker.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(VISP_HAVE_MODULE_KLT) && defined(VISP_HAVE_OPENCV) && \
    (VISP_HAVE_OPENCV_VERSION >= 0x020100)
#define BLORT_VISP_PEER_HAVE_KLT 1
#else
#define BLORT_VISP_PEER_HAVE_KLT 0
#endif

namespace {

struct Options {
  std::string mode = "edge";
  std::string images;
  std::string model;
  std::string config;
  std::string init_pos;
  std::string out;
  long first = 0;
  long last = -1;        // -1: up to the last consecutive existing image
  bool verbose = false;  // let ViSP print its config/model parsing to stderr
};

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

const char* kUsage =
    "usage: blort_visp_peer --mode edge|klt|edge+klt --images \"/path/image%04d.pgm\"\n"
    "                       --model cube.cao --config cube.xml --init-pos cube.0.pos\n"
    "                       [--first 0] [--last N] [--verbose] --out poses.csv\n";

std::string supportedModes() {
  return BLORT_VISP_PEER_HAVE_KLT ? "edge, klt, edge+klt" : "edge (this ViSP has no KLT/OpenCV)";
}

long parseLong(const std::string& text, const std::string& flag) {
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size())
    throw UsageError(flag + ": '" + text + "' is not an integer");
  return v;
}

Options parseArgs(int argc, char** argv) {
  Options o;
  auto value = [&](int& i) -> std::string {
    if (i + 1 >= argc) throw UsageError(std::string(argv[i]) + " needs a value");
    return argv[++i];
  };
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--mode")
      o.mode = value(i);
    else if (a == "--images")
      o.images = value(i);
    else if (a == "--model")
      o.model = value(i);
    else if (a == "--config")
      o.config = value(i);
    else if (a == "--init-pos")
      o.init_pos = value(i);
    else if (a == "--out")
      o.out = value(i);
    else if (a == "--first")
      o.first = parseLong(value(i), a);
    else if (a == "--last")
      o.last = parseLong(value(i), a);
    else if (a == "--verbose")
      o.verbose = true;
    else if (a == "-h" || a == "--help") {
      std::cout << kUsage << "supported modes: " << supportedModes() << "\n";
      std::exit(0);
    } else {
      throw UsageError("unknown argument '" + a + "'");
    }
  }
  std::transform(o.mode.begin(), o.mode.end(), o.mode.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const struct {
    const std::string* v;
    const char* flag;
  } required[] = {{&o.images, "--images"},
                  {&o.model, "--model"},
                  {&o.config, "--config"},
                  {&o.init_pos, "--init-pos"},
                  {&o.out, "--out"}};
  for (const auto& r : required)
    if (r.v->empty()) throw UsageError(std::string("missing ") + r.flag);
  if (o.first < 0) throw UsageError("--first must be >= 0");
  if (o.last >= 0 && o.last < o.first) throw UsageError("--last must be >= --first");
  return o;
}

// Expands a printf-style pattern with exactly one integer conversion (%d, %04d, ...).
class FramePattern {
 public:
  explicit FramePattern(const std::string& pattern) {
    size_t pos = std::string::npos;
    for (size_t i = 0; i < pattern.size(); ++i) {
      if (pattern[i] != '%') continue;
      if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
        ++i;
        continue;
      }
      if (pos != std::string::npos)
        throw UsageError("--images: pattern '" + pattern + "' has more than one % conversion");
      pos = i;
    }
    if (pos == std::string::npos)
      throw UsageError("--images: pattern '" + pattern +
                       "' has no %d conversion (e.g. image%04d.pgm)");
    size_t j = pos + 1;
    if (j < pattern.size() && pattern[j] == '0') zero_pad_ = true, ++j;
    while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j])))
      width_ = width_ * 10 + (pattern[j++] - '0');
    if (j >= pattern.size() || (pattern[j] != 'd' && pattern[j] != 'i' && pattern[j] != 'u'))
      throw UsageError("--images: pattern '" + pattern +
                       "' must use an integer conversion like %04d");
    prefix_ = unescape(pattern.substr(0, pos));
    suffix_ = unescape(pattern.substr(j + 1));
  }

  std::string operator()(long frame) const {
    std::string digits = std::to_string(frame);
    if (static_cast<int>(digits.size()) < width_)
      digits.insert(0, width_ - digits.size(), zero_pad_ ? '0' : ' ');
    return prefix_ + digits + suffix_;
  }

 private:
  static std::string unescape(const std::string& s) {
    std::string r;
    for (size_t i = 0; i < s.size(); ++i) {
      r += s[i];
      if (s[i] == '%' && i + 1 < s.size() && s[i + 1] == '%') ++i;
    }
    return r;
  }
  std::string prefix_, suffix_;
  int width_ = 0;
  bool zero_pad_ = false;
};

bool isFile(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}

void requireFile(const std::string& path, const char* what) {
  if (!isFile(path)) throw std::runtime_error(path + ": " + what + " not found");
}

int trackerType(const std::string& mode) {
  if (mode == "edge") return vpMbGenericTracker::EDGE_TRACKER;
#if BLORT_VISP_PEER_HAVE_KLT
  if (mode == "klt") return vpMbGenericTracker::KLT_TRACKER;
  if (mode == "edge+klt" || mode == "klt+edge")
    return vpMbGenericTracker::EDGE_TRACKER | vpMbGenericTracker::KLT_TRACKER;
#else
  if (mode == "klt" || mode == "edge+klt" || mode == "klt+edge")
    throw UsageError("--mode " + mode +
                     ": this ViSP build has no KLT (needs OpenCV); supported: " + supportedModes());
#endif
  throw UsageError("--mode: unknown mode '" + mode + "' (supported: " + supportedModes() + ")");
}

vpHomogeneousMatrix readPos(const std::string& path) {
  requireFile(path, "initial pose (.pos)");
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open initial pose (.pos)");
  vpPoseVector p;
  p.load(in);  // tx ty tz thetaux thetauy thetauz
  if (in.fail())
    throw std::runtime_error(path + ": expected 6 numbers (tx ty tz thetaux thetauy thetauz)");
  for (unsigned int i = 0; i < 6; ++i)
    if (!std::isfinite(p[i])) throw std::runtime_error(path + ": non-finite value in pose");
  return vpHomogeneousMatrix(p);
}

std::string formatRow(long frame, const vpHomogeneousMatrix& cMo, double ms) {
  const vpTranslationVector t = cMo.getTranslationVector();
  const vpQuaternionVector q(cMo.getRotationMatrix());
  double qx = q.x(), qy = q.y(), qz = q.z(), qw = q.w();
  const double n = std::sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
  if (n > 0) qx /= n, qy /= n, qz /= n, qw /= n;
  if (qw < 0) qx = -qx, qy = -qy, qz = -qz, qw = -qw;  // canonical sign
  char buf[320];
  std::snprintf(buf, sizeof(buf), "%ld,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.4f", frame, t[0], t[1],
                t[2], qx, qy, qz, qw, ms);
  return buf;
}

// ViSP's .cao loader reports to std::cout even with verbose=false; keep stdout for our summary.
// Its loaders also print their own error text to std::cerr before throwing; we rethrow it as one
// line naming the file, so without --verbose both streams are silenced while loading.
class StreamRedirect {
 public:
  StreamRedirect(std::ostream& stream, std::streambuf* to)
      : stream_(stream), old_(stream.rdbuf(to)) {}
  ~StreamRedirect() { stream_.rdbuf(old_); }
  StreamRedirect(const StreamRedirect&) = delete;
  StreamRedirect& operator=(const StreamRedirect&) = delete;

 private:
  std::ostream& stream_;
  std::streambuf* old_;
};

int run(const Options& o) {
  const int type = trackerType(o.mode);
  const FramePattern pattern(o.images);
  requireFile(o.model, "model (.cao)");
  requireFile(o.config, "tracker config (.xml)");
  const vpHomogeneousMatrix cMo0 = readPos(o.init_pos);
  const std::string first_image = pattern(o.first);
  requireFile(first_image, "first image");
  if (o.last >= 0) requireFile(pattern(o.last), "last image");

  vpMbGenericTracker tracker(1, type);
  {
    std::ostringstream sink;
    std::streambuf* err = std::cerr.rdbuf();
    StreamRedirect redirect_out(std::cout, o.verbose ? err : sink.rdbuf());
    StreamRedirect redirect_err(std::cerr, o.verbose ? err : sink.rdbuf());
    try {
      tracker.loadConfigFile(o.config, o.verbose);
    } catch (const vpException& e) {
      throw std::runtime_error(o.config + ": cannot load tracker config: " + e.getStringMessage());
    }
    try {
      tracker.loadModel(o.model, o.verbose);
    } catch (const vpException& e) {
      throw std::runtime_error(o.model + ": cannot load model: " + e.getStringMessage());
    }
  }
  tracker.setDisplayFeatures(false);  // headless: no vpDisplay anywhere

  std::ofstream out(o.out);
  if (!out) throw std::runtime_error(o.out + ": cannot open output CSV for writing");
  out << "frame,tx,ty,tz,qx,qy,qz,qw,ms\n";

  vpImage<unsigned char> I;
  using Clock = std::chrono::steady_clock;
  double total_ms = 0;
  double init_ms = 0;
  long frames = 0;
  for (long f = o.first; o.last < 0 || f <= o.last; ++f) {
    const std::string path = pattern(f);
    if (!isFile(path)) {
      if (o.last < 0) break;  // end of sequence
      throw std::runtime_error(path + ": image not found");
    }
    try {
      vpImageIo::read(I, path);
    } catch (const vpException& e) {
      throw std::runtime_error(path + ": cannot read image: " + e.getStringMessage());
    }
    const auto t0 = Clock::now();
    if (f == o.first) tracker.initFromPose(I, cMo0);
    const auto t1 = Clock::now();
    try {
      tracker.track(I);
    } catch (const vpException& e) {
      out.flush();
      throw std::runtime_error(path + ": ViSP tracking failed at frame " + std::to_string(f) +
                               ": " + e.getStringMessage());
    }
    const auto t2 = Clock::now();
    if (f == o.first) init_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    const double ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
    vpHomogeneousMatrix cMo;
    tracker.getPose(cMo);
    out << formatRow(f, cMo, ms) << '\n';
    total_ms += ms;
    ++frames;
  }
  out.flush();
  if (!out) throw std::runtime_error(o.out + ": write failed");

  const double mean = frames > 0 ? total_ms / frames : 0.0;
  std::printf("mode=%s frames=%ld mean_ms_per_frame=%.3f fps=%.1f init_ms=%.3f out=%s\n",
              o.mode.c_str(), frames, mean, mean > 0 ? 1000.0 / mean : 0.0, init_ms, o.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parseArgs(argc, argv));
  } catch (const UsageError& e) {
    std::cerr << "blort_visp_peer: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const vpException& e) {
    std::cerr << "blort_visp_peer: ViSP error: " << e.getStringMessage() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "blort_visp_peer: " << e.what() << "\n";
    return 1;
  }
}

#pragma once
// SIFT codebook of one object (BLORT §V): descriptors clustered by an incremental mean shift,
// each entry keeping the 3D model locations its descriptors were seen at.
#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace blort {

/// Parameters of the incremental mean-shift clustering.
struct CodebookConfig {
  /// h: radius of the flat mean-shift kernel in unit-norm SIFT descriptor space (distances lie
  /// in [0, 2]). A mode is the mean of all descriptors within h of it. 0.25 merges the same
  /// surface point seen from keyframes ~25 deg apart (typical distance 0.1-0.25) but keeps
  /// distinct features (typically > 0.4 apart) apart.
  double bandwidth = 0.25;
  /// Converged modes closer than this fraction of h are one mode (they climbed the same hill).
  double merge_fraction = 0.5;
  int max_iterations = 30;          ///< mean-shift iterations per seed
  double convergence = 1e-3;        ///< stop when a mode moves less than this (descriptor units)
  double location_merge_m = 0.002;  ///< 3D locations of one entry closer than this are one point
  void validate() const;            ///< throws blort::Error naming the bad field
};

/// One learned descriptor: the SIFT vector, where it lies on the object and which view saw it.
struct CodebookSample {
  Eigen::Vector3f location = Eigen::Vector3f::Zero();  ///< object frame, metres
  int view = 0;                                        ///< keyframe index
  Eigen::Vector2f pixel = Eigen::Vector2f::Zero();     ///< keypoint in the keyframe (undistorted)
};

/// Incremental mean-shift codebook. add() appends one keyframe's descriptors; every new
/// descriptor is shifted to its mode of the density of *all* descriptors so far, modes whose
/// windows received new descriptors are re-converged (their means move), coinciding modes are
/// merged and every descriptor is assigned to its nearest mode. Entries are the modes.
class Codebook {
 public:
  explicit Codebook(const CodebookConfig& config = {});

  /// Adds a batch: descriptors (CV_32F, N x 128, unit rows) with one sample each. Throws
  /// blort::Error on size mismatch or non-finite values.
  void add(const cv::Mat& descriptors, const std::vector<CodebookSample>& samples);

  size_t entryCount() const { return static_cast<size_t>(means_.rows); }
  size_t sampleCount() const { return samples_.size(); }
  /// entryCount x 128 CV_32F mode descriptors (not re-normalised: a mode is a window mean).
  const cv::Mat& means() const { return means_; }
  /// Deduplicated 3D locations (object frame) of an entry.
  const std::vector<Eigen::Vector3f>& locations(size_t entry) const { return locations_.at(entry); }
  /// Entry of each sample.
  const std::vector<int>& assignment() const { return assignment_; }
  const cv::Mat& sampleDescriptors() const { return descriptors_; }
  const std::vector<CodebookSample>& samples() const { return samples_; }
  const CodebookConfig& config() const { return config_; }
  /// sampleCount / entryCount (1 when empty).
  double compression() const;

  /// Same clustering with new 3D locations (e.g. after keyframe poses were corrected).
  Codebook withLocations(const std::vector<Eigen::Vector3f>& locations) const;

  /// Rebuilds a codebook from stored state (object files); validates consistency and throws
  /// blort::Error naming the problem.
  static Codebook fromState(const CodebookConfig& config, const cv::Mat& sample_descriptors,
                            const std::vector<CodebookSample>& samples, const cv::Mat& means,
                            const std::vector<int>& assignment);

 private:
  /// Mean-shift iterations from the rows of `seeds`; returns converged positions.
  cv::Mat shift(const cv::Mat& seeds) const;
  /// Assigns every sample to its nearest mode, drops empty modes, rebuilds the locations.
  void assignAndIndex();

  CodebookConfig config_;
  cv::Mat descriptors_;  // all samples, N x 128
  std::vector<CodebookSample> samples_;
  cv::Mat means_;  // modes, M x 128
  std::vector<int> assignment_;
  std::vector<std::vector<Eigen::Vector3f>> locations_;
};

/// Squared Euclidean distances between the rows of a (n x d) and b (m x d): n x m CV_32F.
cv::Mat squaredDistances(const cv::Mat& a, const cv::Mat& b);

}  // namespace blort

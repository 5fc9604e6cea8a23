#include "blort/recognizer/codebook.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "blort/core/error.h"

namespace blort {
namespace {

constexpr int kDim = 128;
constexpr int kChunk = 1024;  // rows per distance block (bounds the temporary matrices)

bool allFinite(const cv::Mat& m) { return cv::checkRange(m, true, nullptr, -1e6, 1e6); }

}  // namespace

void CodebookConfig::validate() const {
  if (!(bandwidth > 0 && bandwidth < 2)) throw Error("codebook_bandwidth must be in (0, 2)");
  if (!(merge_fraction > 0 && merge_fraction <= 1))
    throw Error("codebook_merge_fraction must be in (0, 1]");
  if (max_iterations < 1) throw Error("codebook_max_iterations must be >= 1");
  if (!(convergence > 0)) throw Error("codebook_convergence must be > 0");
  if (!(location_merge_m >= 0)) throw Error("codebook_location_merge_m must be >= 0");
}

cv::Mat squaredDistances(const cv::Mat& a, const cv::Mat& b) {
  CV_Assert(a.type() == CV_32F && b.type() == CV_32F && a.cols == b.cols);
  cv::Mat out(a.rows, b.rows, CV_32F);
  if (a.empty() || b.empty()) return out;
  // |a|^2 + |b|^2 - 2 a.b with Eigen's blocked product: cv::gemm hands this to the system
  // BLAS, which on a stock Debian is the unvectorised reference one (82% of learning time).
  using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const cv::Mat ac = a.isContinuous() ? a : a.clone();
  const cv::Mat bc = b.isContinuous() ? b : b.clone();
  const Eigen::Map<const RowMajor> A(ac.ptr<float>(), ac.rows, ac.cols);
  const Eigen::Map<const RowMajor> B(bc.ptr<float>(), bc.rows, bc.cols);
  Eigen::Map<RowMajor> D(out.ptr<float>(), out.rows, out.cols);
  D.noalias() = -2.0f * (A * B.transpose());
  const Eigen::VectorXf na = A.rowwise().squaredNorm();
  const Eigen::RowVectorXf nb = B.rowwise().squaredNorm().transpose();
  D = (D.colwise() + na).rowwise() + nb;
  D = D.cwiseMax(0.0f);
  return out;
}

Codebook::Codebook(const CodebookConfig& config) : config_(config) {
  config_.validate();
  descriptors_.create(0, kDim, CV_32F);
  means_.create(0, kDim, CV_32F);
}

double Codebook::compression() const {
  return means_.rows ? static_cast<double>(samples_.size()) / means_.rows : 1.0;
}

cv::Mat Codebook::shift(const cv::Mat& seeds) const {
  cv::Mat y = seeds.clone();
  const float h2 = static_cast<float>(config_.bandwidth * config_.bandwidth);
  std::vector<int> active(y.rows);
  std::iota(active.begin(), active.end(), 0);
  for (int it = 0; it < config_.max_iterations && !active.empty(); ++it) {
    std::vector<int> still;
    for (size_t c0 = 0; c0 < active.size(); c0 += kChunk) {
      const size_t c1 = std::min(active.size(), c0 + kChunk);
      cv::Mat block(static_cast<int>(c1 - c0), kDim, CV_32F);
      for (size_t k = c0; k < c1; ++k) y.row(active[k]).copyTo(block.row(static_cast<int>(k - c0)));
      const cv::Mat d2 = squaredDistances(block, descriptors_);
      for (size_t k = c0; k < c1; ++k) {
        const float* drow = d2.ptr<float>(static_cast<int>(k - c0));
        std::vector<double> sum(kDim, 0.0);
        int count = 0;
        for (int s = 0; s < d2.cols; ++s) {
          if (drow[s] > h2) continue;
          const float* x = descriptors_.ptr<float>(s);
          for (int j = 0; j < kDim; ++j) sum[j] += x[j];
          ++count;
        }
        if (count == 0) continue;  // an empty window stays put (cannot happen for data seeds)
        float* yr = y.ptr<float>(active[k]);
        double move2 = 0;
        for (int j = 0; j < kDim; ++j) {
          const double v = sum[j] / count;
          move2 += (v - yr[j]) * (v - yr[j]);
          yr[j] = static_cast<float>(v);
        }
        if (std::sqrt(move2) >= config_.convergence) still.push_back(active[k]);
      }
    }
    active.swap(still);
  }
  return y;
}

void Codebook::add(const cv::Mat& descriptors, const std::vector<CodebookSample>& samples) {
  if (descriptors.empty() && samples.empty()) return;
  if (descriptors.type() != CV_32F || descriptors.cols != kDim)
    throw Error("codebook: descriptors must be CV_32F with 128 columns");
  if (static_cast<size_t>(descriptors.rows) != samples.size())
    throw Error("codebook: " + std::to_string(descriptors.rows) + " descriptors but " +
                std::to_string(samples.size()) + " samples");
  if (!allFinite(descriptors)) throw Error("codebook: non-finite descriptor values");
  for (const auto& s : samples)
    if (!s.location.allFinite()) throw Error("codebook: non-finite 3D location");

  const int first_new = descriptors_.rows;
  descriptors_.push_back(descriptors);
  samples_.insert(samples_.end(), samples.begin(), samples.end());
  const cv::Mat fresh = descriptors_.rowRange(first_new, descriptors_.rows);
  const float h2 = static_cast<float>(config_.bandwidth * config_.bandwidth);

  // Old modes whose window received a new descriptor must climb again: their mean moved.
  std::vector<bool> affected(means_.rows, false);
  if (means_.rows > 0) {
    for (int c0 = 0; c0 < fresh.rows; c0 += kChunk) {
      const cv::Mat d2 =
          squaredDistances(fresh.rowRange(c0, std::min(fresh.rows, c0 + kChunk)), means_);
      for (int i = 0; i < d2.rows; ++i)
        for (int m = 0; m < d2.cols; ++m) affected[m] = affected[m] || d2.at<float>(i, m) <= h2;
    }
  }
  // Candidates: unaffected old modes (unchanged), then re-shifted old modes, then new seeds.
  cv::Mat seeds(0, kDim, CV_32F);
  cv::Mat candidates(0, kDim, CV_32F);
  for (int m = 0; m < means_.rows; ++m)
    if (!affected[m]) candidates.push_back(means_.row(m));
  const int unchanged = candidates.rows;
  for (int m = 0; m < means_.rows; ++m)
    if (affected[m]) seeds.push_back(means_.row(m));
  seeds.push_back(fresh);
  candidates.push_back(shift(seeds));

  // Window support (density) of each changed candidate decides which of two coinciding modes
  // survives; an unchanged mode keeps priority over changed ones only by its own support.
  std::vector<int> support(candidates.rows, 0);
  cv::Mat changed = candidates.rowRange(unchanged, candidates.rows);
  for (int c0 = 0; c0 < candidates.rows; c0 += kChunk) {
    const cv::Mat d2 = squaredDistances(
        candidates.rowRange(c0, std::min(candidates.rows, c0 + kChunk)), descriptors_);
    for (int i = 0; i < d2.rows; ++i) support[c0 + i] = cv::countNonZero(d2.row(i) <= h2);
  }
  const cv::Mat dc = squaredDistances(changed, candidates);  // changed x all
  const float merge2 = static_cast<float>(std::pow(config_.merge_fraction * config_.bandwidth, 2));
  std::vector<int> order(candidates.rows);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return support[a] > support[b]; });
  std::vector<int> kept_changed;  // changed candidates kept so far (candidate index)
  std::vector<int> kept_all;
  for (int c : order) {
    bool duplicate = false;
    if (c >= unchanged) {
      for (int k : kept_all)
        if (dc.at<float>(c - unchanged, k) < merge2) duplicate = true;
    } else {
      for (int k : kept_changed)
        if (dc.at<float>(k - unchanged, c) < merge2) duplicate = true;
    }
    if (duplicate) continue;
    kept_all.push_back(c);
    if (c >= unchanged) kept_changed.push_back(c);
  }
  std::sort(kept_all.begin(), kept_all.end());
  cv::Mat means(0, kDim, CV_32F);
  for (int c : kept_all) means.push_back(candidates.row(c));
  means_ = means;
  assignAndIndex();
}

void Codebook::assignAndIndex() {
  assignment_.assign(samples_.size(), -1);
  for (int c0 = 0; c0 < descriptors_.rows; c0 += kChunk) {
    const cv::Mat d2 = squaredDistances(
        descriptors_.rowRange(c0, std::min(descriptors_.rows, c0 + kChunk)), means_);
    for (int i = 0; i < d2.rows; ++i) {
      cv::Point best;
      cv::minMaxLoc(d2.row(i), nullptr, nullptr, &best, nullptr);
      assignment_[c0 + i] = best.x;
    }
  }
  // Drop modes that won no descriptor and renumber the rest.
  std::vector<int> members(means_.rows, 0);
  for (int a : assignment_) ++members[a];
  std::vector<int> remap(means_.rows, -1);
  cv::Mat means(0, kDim, CV_32F);
  for (int m = 0; m < means_.rows; ++m)
    if (members[m] > 0) {
      remap[m] = means.rows;
      means.push_back(means_.row(m));
    }
  means_ = means;
  for (int& a : assignment_) a = remap[a];
  locations_.assign(means_.rows, {});
  const float merge = static_cast<float>(config_.location_merge_m);
  for (size_t s = 0; s < samples_.size(); ++s) {
    auto& locs = locations_[assignment_[s]];
    const Eigen::Vector3f& p = samples_[s].location;
    const bool seen = std::any_of(locs.begin(), locs.end(), [&](const Eigen::Vector3f& q) {
      return (q - p).norm() <= merge;
    });
    if (!seen) locs.push_back(p);
  }
}

Codebook Codebook::withLocations(const std::vector<Eigen::Vector3f>& locations) const {
  if (locations.size() != samples_.size()) throw Error("codebook: location count mismatch");
  Codebook book = *this;
  for (size_t s = 0; s < locations.size(); ++s) book.samples_[s].location = locations[s];
  book.assignAndIndex();
  return book;
}

Codebook Codebook::fromState(const CodebookConfig& config, const cv::Mat& sample_descriptors,
                             const std::vector<CodebookSample>& samples, const cv::Mat& means,
                             const std::vector<int>& assignment) {
  Codebook book(config);
  if (sample_descriptors.type() != CV_32F || sample_descriptors.cols != kDim ||
      static_cast<size_t>(sample_descriptors.rows) != samples.size())
    throw Error("codebook: sample descriptors do not match the sample list");
  if (means.type() != CV_32F || means.cols != kDim) throw Error("codebook: bad entry matrix");
  if (assignment.size() != samples.size()) throw Error("codebook: assignment size mismatch");
  if (!allFinite(sample_descriptors) || !allFinite(means))
    throw Error("codebook: non-finite descriptor values");
  std::vector<int> members(means.rows, 0);
  for (int a : assignment) {
    if (a < 0 || a >= means.rows) throw Error("codebook: sample assigned to a missing entry");
    ++members[a];
  }
  for (int m : members)
    if (m == 0) throw Error("codebook: an entry has no samples");
  for (const auto& s : samples)
    if (!s.location.allFinite()) throw Error("codebook: non-finite 3D location");
  book.descriptors_ = sample_descriptors.clone();
  book.samples_ = samples;
  book.means_ = means.clone();
  book.assignAndIndex();
  return book;
}

}  // namespace blort

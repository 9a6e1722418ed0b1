#include "datasets/image_sequence_source.hpp"

#include <utility>

#include <opencv2/imgcodecs.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

class ImageSequenceSource : public FrameSource {
 public:
  ImageSequenceSource(std::vector<ImageEntry> entries, SourceInfo info, bool rescale_calibration)
      : entries_(std::move(entries)) {
    info_ = std::move(info);
    info_.frame_count = static_cast<long>(entries_.size());
    first_ = load(entries_.front());
    info_.image_size = first_.size();
    // A calibration describes one resolution; images of another would be measured wrongly.
    if (info_.calibration && rescale_calibration)
      info_.calibration = srslam::rescale_calibration(*info_.calibration, first_.size(), info_.calibration_path);
    if (info_.calibration && (info_.calibration->width != first_.cols ||
                              info_.calibration->height != first_.rows)) {
      throw InputError(entries_.front().path + ": image is " + size_text(first_.size()) +
                       " but " + info_.calibration_path + " is for " +
                       std::to_string(info_.calibration->width) + "x" +
                       std::to_string(info_.calibration->height) + " (--rescale-calib scales it)");
    }
  }

  bool next(Frame* out) override {
    if (index_ >= static_cast<long>(entries_.size())) return false;
    const ImageEntry& entry = entries_[static_cast<size_t>(index_)];
    cv::Mat gray = index_ == 0 ? std::move(first_) : load(entry);
    if (gray.size() != info_.image_size) {
      throw InputError(entry.path + ": image is " + size_text(gray.size()) +
                       ", the sequence's first image is " + size_text(info_.image_size) +
                       listed(entry));
    }
    out->index = index_++;
    out->timestamp_s = entry.timestamp_s;
    out->gray = std::move(gray);
    return true;
  }

 private:
  static std::string listed(const ImageEntry& entry) {
    return entry.listed_at.empty() ? "" : " (listed at " + entry.listed_at + ")";
  }

  static cv::Mat load(const ImageEntry& entry) {
    // IMREAD_UNCHANGED keeps 16-bit depth so to_gray8 can scale it rather than imread
    // clipping it; colour is converted there too.
    const cv::Mat image = cv::imread(entry.path, cv::IMREAD_UNCHANGED);
    if (image.empty()) throw InputError(entry.path + ": cannot read or decode image" + listed(entry));
    return to_gray8(image);
  }

  std::vector<ImageEntry> entries_;
  cv::Mat first_;
  long index_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> open_image_sequence(std::vector<ImageEntry> entries, SourceInfo info,
                                                 bool rescale_calibration) {
  return std::make_unique<ImageSequenceSource>(std::move(entries), std::move(info), rescale_calibration);
}

}  // namespace srslam

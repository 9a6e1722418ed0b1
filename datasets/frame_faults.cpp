#include "datasets/frame_faults.hpp"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "common/error.hpp"

namespace srslam {
namespace {

class FaultyFrameSource : public FrameSource {
 public:
  FaultyFrameSource(std::unique_ptr<FrameSource> inner, std::vector<FrameFault> faults)
      : inner_(std::move(inner)), faults_(std::move(faults)) {
    info_ = inner_->info();
    long dropped = 0;
    for (const FrameFault& f : faults_)
      if (f.kind == FrameFaultKind::drop) dropped += f.count;
    if (info_.frame_count > 0) info_.frame_count = std::max(0L, info_.frame_count - dropped);
  }

  bool next(Frame* out) override {
    for (;;) {
      if (!inner_->next(out)) return false;
      const long source_index = out->index;
      bool dropped = false;
      for (const FrameFault& f : faults_) {
        if (source_index < f.first || source_index >= f.first + f.count) continue;
        switch (f.kind) {
          case FrameFaultKind::blank: out->gray.setTo(0); break;
          case FrameFaultKind::drop: dropped = true; break;
          case FrameFaultKind::blur: cv::GaussianBlur(out->gray, out->gray, cv::Size(0, 0), 8.0); break;
          case FrameFaultKind::occlude: {
            const int w = out->gray.cols, h = out->gray.rows;
            const cv::Rect r(w / 20, h / 20, w - 2 * (w / 20), h - 2 * (h / 20));
            out->gray(r).setTo(0);
            break;
          }
        }
      }
      if (dropped) continue;
      out->index = delivered_++;
      return true;
    }
  }

  bool truncated() const override { return inner_->truncated(); }

 private:
  std::unique_ptr<FrameSource> inner_;
  std::vector<FrameFault> faults_;
  long delivered_ = 0;
};

bool parse_count(const std::string& text, long* value) {
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *value = std::strtol(text.c_str(), &end, 10);
  return errno == 0 && *end == '\0' && *value >= 0;
}

}  // namespace

const char* to_string(FrameFaultKind kind) {
  switch (kind) {
    case FrameFaultKind::blank: return "blank";
    case FrameFaultKind::drop: return "drop";
    case FrameFaultKind::blur: return "blur";
    case FrameFaultKind::occlude: return "occlude";
  }
  return "?";
}

FrameFault parse_frame_fault(const std::string& text, const std::string& option) {
  const auto bad = [&](const std::string& why) {
    return InputError(option + ": '" + text + "': " + why + " (KIND:FIRST:COUNT, KIND blank|drop|blur|occlude)");
  };
  const size_t a = text.find(':');
  const size_t b = a == std::string::npos ? a : text.find(':', a + 1);
  if (b == std::string::npos || text.find(':', b + 1) != std::string::npos) throw bad("not three fields");
  FrameFault f;
  const std::string kind = text.substr(0, a);
  bool known = false;
  for (FrameFaultKind k : {FrameFaultKind::blank, FrameFaultKind::drop, FrameFaultKind::blur, FrameFaultKind::occlude})
    if (kind == to_string(k)) {
      f.kind = k;
      known = true;
    }
  if (!known) throw bad("unknown kind '" + kind + "'");
  if (!parse_count(text.substr(a + 1, b - a - 1), &f.first)) throw bad("FIRST must be a frame number >= 0");
  if (!parse_count(text.substr(b + 1), &f.count) || f.count < 1) throw bad("COUNT must be a number >= 1");
  return f;
}

std::unique_ptr<FrameSource> with_frame_faults(std::unique_ptr<FrameSource> inner, std::vector<FrameFault> faults) {
  if (faults.empty()) return inner;
  return std::make_unique<FaultyFrameSource>(std::move(inner), std::move(faults));
}

}  // namespace srslam

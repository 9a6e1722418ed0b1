#pragma once
// Frame faults injected into a video run (lost tracking must never end a run): a FrameSource
// wrapper that damages frames over ranges, so that tests can check a lost track ends the
// current submap and never the run. `srslam run --inject-frame-fault KIND:FIRST:COUNT`.
#include <memory>
#include <string>
#include <vector>

#include "datasets/frame_source.hpp"

namespace srslam {

enum class FrameFaultKind {
  blank,    // the frames are black
  drop,     // the frames are never delivered (their time passes: the next frame keeps its own)
  blur,     // Gaussian blur, σ = 8 px: no corner or patch survives
  occlude,  // a black rectangle over the central 90 % × 90 % of the image
};

struct FrameFault {
  FrameFaultKind kind = FrameFaultKind::blank;
  long first = 0;  // the first frame of the source it hits (the source's own numbering)
  long count = 1;
};

const char* to_string(FrameFaultKind kind);

// "blank:200:30" → {blank, 200, 30}. Throws InputError naming `option` and the text.
FrameFault parse_frame_fault(const std::string& text, const std::string& option = "--inject-frame-fault");

// Applies `faults` to the frames of `inner`. Frame indices stay consecutive in delivery order
// (a dropped frame leaves no gap in them, only in the timestamps); a frame is hit when its
// index in `inner` lies in [first, first + count) of a fault.
std::unique_ptr<FrameSource> with_frame_faults(std::unique_ptr<FrameSource> inner, std::vector<FrameFault> faults);

}  // namespace srslam

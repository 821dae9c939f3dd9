// A batch of frames with the next frame decoded while the current one is processed.
//
// Why: a 64.5 Mpx PNG takes several times longer to decode than to measure, so a batch that
// decodes and measures in turn spends most of its time with one core decoding and the others
// idle. Overlapping the two brings a batch towards one frame per max(decode, process).
//
// Why on the pool and two-index loops: threads come only from core/parallel.h. One step of the
// batch is ParallelFor over two indices — process the current frame, fetch and decode the next —
// so the two run on two of the pool's threads and the step ends when both are done. A body of a
// ParallelFor runs its own loops inline, so a process step that parallelises internally (measure
// gear's sectors) runs on one thread while it overlaps a decode. Whether that pays depends on the
// machine and the frames (a slow PNG decode hides a single-threaded measurement; a fast PGM read
// does not); PrefetchMode::kAuto therefore times both ways on the first frames and takes the
// faster one, trying the other again now and then.
//
// Results do not depend on the mode: frames are processed one at a time, in order, each exactly
// once, and the project's loops give the same output on any thread count.
#pragma once

#include <exception>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace circlemetry {

struct PipelineFrame {
  int index = 0;  // 0-based position in the batch
  std::string path;
  cv::Mat image;  // empty when the load failed
  // What the load threw (an InputError naming the file for LoadImageGray), or null. Only this
  // frame carries it: the batch goes on, and the process step decides what a failure means.
  std::exception_ptr error;
  double load_ms = 0.0;
};

// kOff: decode, then process, one frame after the other (one frame in memory). kOn: always
// overlap (two frames in memory). kAuto: whichever measured faster.
enum class PrefetchMode { kAuto, kOn, kOff };
// "auto", "on", "off"; std::invalid_argument otherwise.
PrefetchMode PrefetchModeFromString(const std::string& name);
std::string ToString(PrefetchMode mode);

struct FramePipelineOptions {
  PrefetchMode prefetch = PrefetchMode::kAuto;
  // Loads one frame; empty: LoadImageGray(path) (8 or 16 bit, as the file is).
  std::function<cv::Mat(const std::string& path)> load;
  // kAuto: every this many steps the mode that lost is timed again (the machine's load and the
  // frames change during a long batch). >= 2.
  int retry_every = 16;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct FramePipelineStats {
  int frames = 0;
  int overlapped = 0;  // frames processed beside the fetch of the next (the last: of none)
  // Sums over the frames, by how the step ran: loads and process steps that overlapped, and
  // those that ran alone. Failed loads are not counted (they say nothing about the decoder).
  double load_ms_alone = 0, load_ms_overlapped = 0;
  int loads_alone = 0, loads_overlapped = 0;
  double process_ms_alone = 0, process_ms_overlapped = 0;
  double wall_ms = 0;
};

// Calls next_path(&path) until it returns false, loads every path and calls process(frame) for
// each, in order, on whichever pool thread is free. next_path is called from the fetch step, so
// a feed that blocks (stdin) blocks only the prefetch, never the processing of a frame already
// loaded; it is never called again once it returned false or threw. Exceptions from next_path or
// process end the batch and propagate (after the step in flight finishes); a failed load does
// not (PipelineFrame::error). The image is released after process returns.
FramePipelineStats ForEachFrame(const std::function<bool(std::string* path)>& next_path,
                                const std::function<void(PipelineFrame& frame)>& process,
                                const FramePipelineOptions& options = {});
FramePipelineStats ForEachFrame(const std::vector<std::string>& paths,
                                const std::function<void(PipelineFrame& frame)>& process,
                                const FramePipelineOptions& options = {});

// The process's peak resident memory so far (VmHWM), in bytes; 0 where /proc is not there.
size_t PeakResidentBytes();

}  // namespace circlemetry

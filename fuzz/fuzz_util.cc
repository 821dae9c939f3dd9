#include "fuzz_util.h"

#include <sanitizer/common_interface_defs.h>

#include <cctype>
#include <cstdlib>
#include <cstring>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <typeinfo>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::fuzz {

bool Verbose() {
  static const bool verbose = [] {
    const char* v = std::getenv("FUZZ_VERBOSE");
    return v && *v && std::string(v) != "0";
  }();
  return verbose;
}

void NoteRejection(const std::exception& e) {
  static const bool strict = [] {
    const char* v = std::getenv("FUZZ_STRICT");
    return v && *v && std::string(v) != "0";
  }();
  if (Verbose()) std::fprintf(stderr, "rejected: %s\n", e.what());
  if (strict && !dynamic_cast<const InputError*>(&e)) {
    Die(std::string("an exception that is not an InputError: ") + typeid(e).name() + ": " +
        e.what());
  }
}

void Die(const std::string& what, const std::string& detail) {
  // Through the sanitizers' report channel: scripts/fuzz.sh closes the target's stdout and stderr
  // (-close_fd_mask=3, libmrcal prints every parse error), and libFuzzer points that channel at
  // its own copy of stderr.
  const std::string report = "==fuzz== FINDING: " + what + (detail.empty() ? "" : "\n" + detail);
  __sanitizer_report_error_summary(report.c_str());
  std::abort();
}

namespace {

uint32_t BigEndian32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}
uint32_t BigEndian16(const uint8_t* p) { return (uint32_t{p[0]} << 8) | p[1]; }
int32_t LittleEndian32(const uint8_t* p) {
  return static_cast<int32_t>(uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) |
                              (uint32_t{p[3]} << 24));
}

bool PngSize(const uint8_t* d, size_t n, long* w, long* h) {
  static const uint8_t kSig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (n < 24 || std::memcmp(d, kSig, 8) != 0 || std::memcmp(d + 12, "IHDR", 4) != 0) return false;
  *w = BigEndian32(d + 16);
  *h = BigEndian32(d + 20);
  return true;
}

// The first start-of-frame marker (SOF0-SOF15 except DHT, JPG and DAC) gives the size.
bool JpegSize(const uint8_t* d, size_t n, long* w, long* h) {
  if (n < 4 || d[0] != 0xFF || d[1] != 0xD8) return false;
  size_t i = 2;
  while (i + 4 <= n) {
    if (d[i] != 0xFF) return false;
    const uint8_t marker = d[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {  // no length
      i += 2;
      continue;
    }
    const size_t len = BigEndian16(d + i + 2);
    if (len < 2) return false;
    if (marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC) {
      if (i + 9 > n) return false;
      *h = BigEndian16(d + i + 5);
      *w = BigEndian16(d + i + 7);
      return true;
    }
    if (marker == 0xDA || marker == 0xD9) return false;  // scan data before any frame header
    i += 2 + len;
  }
  return false;
}

// P1-P6: "P<n>", then width and height as decimal tokens, with '#' comments to the line end.
bool PnmSize(const uint8_t* d, size_t n, long* w, long* h) {
  if (n < 3 || d[0] != 'P' || d[1] < '1' || d[1] > '6') return false;
  size_t i = 2;
  long values[2];
  for (long& v : values) {
    while (i < n && (std::isspace(d[i]) || d[i] == '#')) {
      if (d[i] == '#') {
        while (i < n && d[i] != '\n' && d[i] != '\r') ++i;
      } else {
        ++i;
      }
    }
    if (i >= n || !std::isdigit(d[i])) return false;
    v = 0;
    while (i < n && std::isdigit(d[i])) {
      v = v * 10 + (d[i] - '0');
      if (v > 1000000) return false;
      ++i;
    }
  }
  *w = values[0];
  *h = values[1];
  return true;
}

bool BmpSize(const uint8_t* d, size_t n, long* w, long* h) {
  if (n < 26 || d[0] != 'B' || d[1] != 'M') return false;
  const int32_t header = LittleEndian32(d + 14);
  if (header == 12) {  // OS/2 BITMAPCOREHEADER: 16-bit sizes
    *w = d[18] | (d[19] << 8);
    *h = d[20] | (d[21] << 8);
    return true;
  }
  *w = LittleEndian32(d + 18);
  *h = LittleEndian32(d + 22);
  if (*h < 0) *h = -static_cast<long>(*h);  // top-down bitmap
  return true;
}

}  // namespace

bool ImageHeaderSize(const uint8_t* data, size_t size, int* width, int* height) {
  long w = 0, h = 0;
  if (!PngSize(data, size, &w, &h) && !JpegSize(data, size, &w, &h) &&
      !PnmSize(data, size, &w, &h) && !BmpSize(data, size, &w, &h)) {
    return false;
  }
  if (w < 0 || h < 0 || w > (1L << 30) || h > (1L << 30)) return false;
  *width = static_cast<int>(w);
  *height = static_cast<int>(h);
  return true;
}

cv::Mat DecodeSmallImage(const uint8_t* data, size_t size) {
  static const bool single_threaded = [] {
    cv::setNumThreads(0);      // OpenCV's parallel_for_ runs on the calling thread
    SetDefaultThreadCount(1);  // and so does every ParallelFor of ours (core/parallel.h)
    return true;
  }();
  (void)single_threaded;
  int w = 0, h = 0;
  if (!ImageHeaderSize(data, size, &w, &h)) return {};
  if (w <= 0 || h <= 0 || w > kMaxImageSide || h > kMaxImageSide ||
      static_cast<long>(w) * h > kMaxImagePixels) {
    return {};
  }
  cv::Mat image;
  try {
    image = cv::imdecode(cv::Mat(1, static_cast<int>(size), CV_8U, const_cast<uint8_t*>(data)),
                         cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception&) {
    return {};
  }
  // The header check above is ours, the decoder's idea of the size is what counts.
  if (image.cols > kMaxImageSide || image.rows > kMaxImageSide) return {};
  return image;
}

Camera SmallCamera(int width, int height) {
  const double f = 1.25 * width;
  return Camera(LensModelId::kOpenCV5, width, height,
                {f, f, 0.5 * (width - 1), 0.5 * (height - 1), -0.09, 0.07, -5e-4, -5e-4, 0.045});
}

std::vector<TrackerTarget> SmallGearTargets() {
  // fuzz/make_corpus.sh prints these from the seed's targets_0000.json.
  return {
      {"a", 12.7, {1701.0289855331646, -518.1242221617259, 2168.546113487765}},
      {"b", 12.7, {1719.2436995335077, -539.204323230914, 2177.527533330511}},
      {"c", 6.35, {1712.1866178553328, -521.7345344454995, 2196.7824949778083}},
  };
}

}  // namespace circlemetry::fuzz

#include "direct_image_readers.h"

#include <png.h>
#include <tiffio.h>

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/limits.h"

namespace circlemetry::internal {
namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

void CheckSize(const std::string& path, long long width, long long height, double max_pixels) {
  if (width <= 0 || height <= 0 || width > limits::kMaxImageSide ||
      height > limits::kMaxImageSide ||
      static_cast<double>(width) * static_cast<double>(height) > max_pixels) {
    throw InputError(path + ": cannot read image: image size " + std::to_string(width) + "x" +
                     std::to_string(height) + " is empty or beyond the supported " +
                     std::to_string(limits::kMaxImageSide) + " px per side and " +
                     cv::format("%.3g", max_pixels) + " pixels");
  }
}

bool HostIsLittleEndian() {
  const uint16_t probe = 1;
  unsigned char first = 0;
  std::memcpy(&first, &probe, 1);
  return first == 1;
}

// ---- PGM (P5) --------------------------------------------------------------------------------

// Whitespace and '#' comments between the header's numbers, then one decimal number.
bool ReadPgmNumber(std::FILE* f, long long* value) {
  int c = std::fgetc(f);
  for (;;) {
    while (c != EOF && std::isspace(c)) c = std::fgetc(f);
    if (c != '#') break;
    while (c != EOF && c != '\n' && c != '\r') c = std::fgetc(f);
  }
  if (c == EOF || !std::isdigit(c)) return false;
  long long v = 0;
  while (c != EOF && std::isdigit(c)) {
    v = v * 10 + (c - '0');
    if (v > (1LL << 40)) return false;
    c = std::fgetc(f);
  }
  // The single whitespace character after the last number is the header's end; any other
  // character there is malformed.
  if (c == EOF || !std::isspace(c)) return false;
  *value = v;
  return true;
}

DirectRead ReadPgm(const std::string& path, std::FILE* f, cv::Mat* image, double max_pixels) {
  long long width = 0, height = 0, maxval = 0;
  if (!ReadPgmNumber(f, &width) || !ReadPgmNumber(f, &height) || !ReadPgmNumber(f, &maxval)) {
    throw InputError(path +
                     ": cannot read image: corrupt PGM header (width, height and maxval expected)");
  }
  if (maxval < 1 || maxval > 65535) {
    throw InputError(path + ": cannot read image: PGM maxval " + std::to_string(maxval) +
                     " outside 1..65535");
  }
  CheckSize(path, width, height, max_pixels);
  const bool wide = maxval > 255;  // two bytes a sample, most significant first
  // The samples' size is known exactly, so a short file is refused before its frame is allocated.
  const long header_end = std::ftell(f);
  std::fseek(f, 0, SEEK_END);
  const long file_end = std::ftell(f);
  std::fseek(f, header_end, SEEK_SET);
  const double need = static_cast<double>(width) * static_cast<double>(height) * (wide ? 2 : 1);
  if (header_end < 0 || file_end < 0 || static_cast<double>(file_end - header_end) < need) {
    throw InputError(path + ": cannot read image: truncated PGM (" +
                     std::to_string(file_end - header_end) + " bytes of samples, " +
                     cv::format("%.0f", need) + " needed)");
  }
  cv::Mat out(static_cast<int>(height), static_cast<int>(width), wide ? CV_16UC1 : CV_8UC1);
  const size_t row_bytes = static_cast<size_t>(width) * (wide ? 2 : 1);
  for (int y = 0; y < out.rows; ++y) {
    if (std::fread(out.ptr(y), 1, row_bytes, f) != row_bytes) {
      throw InputError(path + ": cannot read image: truncated PGM (" + std::to_string(y) + " of " +
                       std::to_string(height) + " rows present)");
    }
    if (wide && HostIsLittleEndian()) {
      auto* row = out.ptr<uint16_t>(y);
      for (int x = 0; x < out.cols; ++x)
        row[x] = static_cast<uint16_t>((row[x] >> 8) | (row[x] << 8));
    }
  }
  *image = std::move(out);
  return DirectRead::kDecoded;
}

// ---- PNG ------------------------------------------------------------------------------------

struct PngErrorState {
  char message[256] = "";
};

void PngError(png_structp png, png_const_charp msg) {
  auto* state = static_cast<PngErrorState*>(png_get_error_ptr(png));
  std::snprintf(state->message, sizeof(state->message), "%s", msg);
  png_longjmp(png, 1);
}
void PngWarning(png_structp, png_const_charp) {}  // e.g. an unknown ancillary chunk: harmless

struct PngReader {
  png_structp png = nullptr;
  png_infop info = nullptr;
  PngErrorState state;
  ~PngReader() { png_destroy_read_struct(&png, &info, nullptr); }
};

struct PngHeader {
  png_uint_32 width = 0, height = 0;
  int depth = 0, colour = 0;
  bool transparent = false, exif = false;
};

// libpng reports errors by longjmp back to a setjmp. The two functions that call into it hold
// nothing with a destructor, so the jump skips no C++ cleanup; each returns false on an error
// (the message is in the error state).
bool ReadPngHeader(png_structp png, png_infop info, std::FILE* f, PngHeader* h) {
  if (setjmp(png_jmpbuf(png))) return false;
  // libpng's own cap on ancillary chunks (8 MB) stays: a crafted compressed text or ICC chunk
  // cannot ask for more. The pixels stream past it row by row.
  png_set_user_limits(png, limits::kMaxImageSide, limits::kMaxImageSide);
  png_init_io(png, f);
  png_read_info(png, info);
  h->width = png_get_image_width(png, info);
  h->height = png_get_image_height(png, info);
  h->depth = png_get_bit_depth(png, info);
  h->colour = png_get_color_type(png, info);
  h->transparent = png_get_valid(png, info, PNG_INFO_tRNS) != 0;
  h->exif = png_get_valid(png, info, PNG_INFO_eXIf) != 0;  // cv::imread applies its orientation
  return true;
}

bool ReadPngRows(png_structp png, png_infop info, bool swap_bytes, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  if (swap_bytes) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  png_read_image(png, rows);
  png_read_end(png, nullptr);
  return true;
}

DirectRead ReadPng(const std::string& path, std::FILE* f, cv::Mat* image, double max_pixels) {
  PngReader r;
  r.png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &r.state, PngError, PngWarning);
  if (!r.png) throw std::bad_alloc();
  r.info = png_create_info_struct(r.png);
  if (!r.info) throw std::bad_alloc();
  auto corrupt = [&] {
    return InputError(path + ": cannot read image: corrupt or truncated PNG (" + r.state.message +
                      ")");
  };
  PngHeader h;
  if (!ReadPngHeader(r.png, r.info, f, &h)) throw corrupt();
  if (h.colour != PNG_COLOR_TYPE_GRAY || h.transparent || h.exif ||
      (h.depth != 8 && h.depth != 16)) {
    return DirectRead::kNotHandled;  // cv::imread converts it, or refuses it with its reason
  }
  CheckSize(path, h.width, h.height, max_pixels);
  cv::Mat out(static_cast<int>(h.height), static_cast<int>(h.width),
              h.depth == 16 ? CV_16UC1 : CV_8UC1);
  std::vector<png_bytep> rows(h.height);
  for (png_uint_32 y = 0; y < h.height; ++y) rows[y] = out.ptr(static_cast<int>(y));
  // PNG samples are big-endian.
  if (!ReadPngRows(r.png, r.info, h.depth == 16 && HostIsLittleEndian(), rows.data())) {
    throw corrupt();
  }
  *image = std::move(out);
  return DirectRead::kDecoded;
}

// ---- TIFF -----------------------------------------------------------------------------------

int TiffError(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* message = static_cast<std::string*>(user);
  char buffer[256];
  std::vsnprintf(buffer, sizeof(buffer), fmt, ap);
  if (message->empty()) *message = std::string(module ? module : "libtiff") + ": " + buffer;
  return 1;  // handled: nothing printed to stderr
}
int TiffWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};

DirectRead ReadTiff(const std::string& path, cv::Mat* image, double max_pixels) {
  std::string message;
  std::unique_ptr<TIFFOpenOptions, decltype(&TIFFOpenOptionsFree)> opts(TIFFOpenOptionsAlloc(),
                                                                        TIFFOpenOptionsFree);
  TIFFOpenOptionsSetErrorHandlerExtR(opts.get(), TiffError, &message);
  TIFFOpenOptionsSetWarningHandlerExtR(opts.get(), TiffWarning, nullptr);
  // "m": no memory map. libtiff maps the file by default, and a mapped 64 MB frame counts in the
  // process' resident memory beside the decoded one; read() puts uncompressed strips straight
  // into the frame.
  std::unique_ptr<TIFF, TiffCloser> tif(TIFFOpenExt(path.c_str(), "rm", opts.get()));
  if (!tif) throw InputError(path + ": cannot read image: corrupt TIFF (" + message + ")");
  uint32_t width = 0, height = 0, rows_per_strip = 0;
  uint16_t samples = 1, bits = 1, photometric = 0, planar = PLANARCONFIG_CONTIG,
           format = SAMPLEFORMAT_UINT;
  TIFFGetField(tif.get(), TIFFTAG_IMAGEWIDTH, &width);
  TIFFGetField(tif.get(), TIFFTAG_IMAGELENGTH, &height);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLESPERPIXEL, &samples);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_BITSPERSAMPLE, &bits);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_PLANARCONFIG, &planar);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_SAMPLEFORMAT, &format);
  TIFFGetFieldDefaulted(tif.get(), TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
  const bool has_photometric = TIFFGetField(tif.get(), TIFFTAG_PHOTOMETRIC, &photometric) == 1;
  // Plain gray strips only; min-is-white, palettes, tiles, several pages' worth of layouts and
  // float data go to cv::imread, which knows their conversions.
  if (!has_photometric || photometric != PHOTOMETRIC_MINISBLACK || samples != 1 ||
      (bits != 8 && bits != 16) || format != SAMPLEFORMAT_UINT || TIFFIsTiled(tif.get()) ||
      rows_per_strip == 0) {
    return DirectRead::kNotHandled;
  }
  uint16_t orientation = ORIENTATION_TOPLEFT;
  if (TIFFGetField(tif.get(), TIFFTAG_ORIENTATION, &orientation) == 1 &&
      orientation != ORIENTATION_TOPLEFT) {
    return DirectRead::kNotHandled;  // rotated or mirrored storage: cv::imread's conversion
  }
  CheckSize(path, width, height, max_pixels);
  cv::Mat out(static_cast<int>(height), static_cast<int>(width), bits == 16 ? CV_16UC1 : CV_8UC1);
  const size_t row_bytes = static_cast<size_t>(width) * (bits / 8);
  const uint32_t strips = TIFFNumberOfStrips(tif.get());
  for (uint32_t s = 0; s < strips; ++s) {
    const uint64_t first_row = static_cast<uint64_t>(s) * rows_per_strip;
    if (first_row >= height) break;
    const uint64_t n_rows = std::min<uint64_t>(rows_per_strip, height - first_row);
    const tmsize_t want = static_cast<tmsize_t>(n_rows * row_bytes);
    // Rows are contiguous in a cv::Mat, so each strip decodes into its final place.
    if (TIFFReadEncodedStrip(tif.get(), s, out.ptr(static_cast<int>(first_row)), want) != want) {
      throw InputError(path + ": cannot read image: corrupt or truncated TIFF strip " +
                       std::to_string(s) + " (" +
                       (message.empty() ? std::string("short read") : message) + ")");
    }
  }
  // libtiff has already put 16-bit samples into the machine's byte order.
  *image = std::move(out);
  return DirectRead::kDecoded;
}

}  // namespace

DirectRead ReadGrayFrameDirect(const std::string& path, cv::Mat* image, double max_pixels) {
  File f(std::fopen(path.c_str(), "rb"));
  if (!f) return DirectRead::kNotHandled;  // cv::imread's turn, and its error
  unsigned char magic[8] = {};
  const size_t n = std::fread(magic, 1, sizeof(magic), f.get());
  if (n >= 3 && magic[0] == 'P' && magic[1] == '5' && std::isspace(magic[2])) {
    std::fseek(f.get(), 2, SEEK_SET);
    return ReadPgm(path, f.get(), image, max_pixels);
  }
  if (n == 8 && png_sig_cmp(magic, 0, 8) == 0) {
    std::rewind(f.get());
    return ReadPng(path, f.get(), image, max_pixels);
  }
  const bool tiff =
      n >= 4 && ((magic[0] == 'I' && magic[1] == 'I' && magic[2] == 42 && magic[3] == 0) ||
                 (magic[0] == 'M' && magic[1] == 'M' && magic[2] == 0 && magic[3] == 42));
  if (tiff) {
    f.reset();
    return ReadTiff(path, image, max_pixels);
  }
  return DirectRead::kNotHandled;
}

}  // namespace circlemetry::internal

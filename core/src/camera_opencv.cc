// OpenCV FileStorage camera files (YAML or XML, as cv::FileStorage writes them).
#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "camera_codec.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
using namespace camera_codec;
namespace {

// ---------------------------------------------------------------------------------------------
// OpenCV FileStorage

// Largest side of a matrix ParseOpenCVCamera reads (camera_matrix is 3x3, distortion at most 8).
constexpr int kMaxOpenCVMatrixSide = 16;

int FileStorageFormat(const std::string& path) {
  const std::string ext = LowercaseExtension(path);
  if (ext == ".xml") return cv::FileStorage::FORMAT_XML;
  return cv::FileStorage::FORMAT_YAML;
}

// OpenCV 4.6's XML reader dereferences a null pointer when the text ends inside a tag, a comment
// or an element it has not closed (later releases check). So before it sees XML, the text must be
// complete as far as that reader goes: every tag ended by its '>' (attribute values by their
// quote), every comment by "-->", and the elements balanced. Throws InputError naming `source`.
void CheckXmlComplete(const std::string& text, const std::string& source) {
  auto fail = [&](const std::string& what) {
    throw InputError(source + ": malformed OpenCV FileStorage file: XML: " + what);
  };
  // A carriage return that does not end a line (CRLF) sends the same reader past the end of its
  // buffer when it stands inside a tag that nothing follows; elsewhere the reader refuses it.
  for (size_t cr = text.find('\r'); cr != std::string::npos; cr = text.find('\r', cr + 1)) {
    if (cr + 1 == text.size() || text[cr + 1] != '\n') {
      fail("a carriage return not followed by a line feed (only CRLF line ends are read)");
    }
  }
  std::vector<std::string> open;
  size_t i = 0;
  while ((i = text.find('<', i)) != std::string::npos) {
    if (text.compare(i, 4, "<!--") == 0) {
      const size_t end = text.find("-->", i + 4);
      if (end == std::string::npos) fail("a comment is not closed by -->");
      i = end + 3;
      continue;
    }
    size_t j = i + 1;
    for (char quote = 0; j < text.size() && (quote || text[j] != '>'); ++j) {
      if (quote && text[j] == quote) {
        quote = 0;
      } else if (!quote && (text[j] == '"' || text[j] == '\'')) {
        quote = text[j];
      }
    }
    if (j >= text.size()) fail("a tag is not closed by >");
    const std::string tag = text.substr(i + 1, j - i - 1);
    i = j + 1;
    if (tag.empty() || tag[0] == '?' || tag[0] == '!' || tag.back() == '/') continue;
    const bool closing = tag[0] == '/';
    const size_t start = closing ? 1 : 0;
    const std::string name = tag.substr(start, tag.find_first_of(" \t\r\n", start) - start);
    if (!closing) {
      open.push_back(name);
    } else if (open.empty() || open.back() != name) {
      fail("</" + name + "> does not close the element that is open");
    } else {
      open.pop_back();
    }
  }
  if (!open.empty()) fail("<" + open.back() + "> is not closed");
}

// OpenCV 4.6's YAML reader loops forever when a document ends (at a line indented less than its
// first key) and the next line starts with '-' but not with "---": it neither reads nor refuses
// that line. A document that is a mapping with its keys at column 0 never ends that way (a '-'
// at column 0 is then a key, which the reader refuses), so every document must start at column 0
// of a line of its own: not indented, not a flow collection, nothing after "---".
void CheckYamlDocuments(const std::string& text, const std::string& source) {
  bool document_start = true;
  size_t line_number = 0;
  for (size_t begin = 0; begin < text.size(); ++line_number) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    const size_t content = line.find_first_not_of(" \t\r");
    if (content == std::string::npos || line[content] == '#' || line[0] == '%') continue;
    auto fail = [&](const std::string& what) {
      throw InputError(source + ": malformed OpenCV FileStorage file: line " +
                       std::to_string(line_number + 1) + ": " + what);
    };
    if (line.compare(0, 3, "---") == 0) {
      const size_t rest = line.find_first_not_of(" \t\r", 3);
      if (rest != std::string::npos && line[rest] != '#') {
        fail("the document must start on the line after '---'");
      }
      document_start = true;
    } else if (document_start) {
      if (content != 0 || line[0] == '-' || line[0] == '[' || line[0] == '{') {
        fail("a document must be a block mapping with its keys at column 0");
      }
      document_start = false;
    }
  }
}

// OpenCV 4.6's readers loop forever on base64 data whose header names no element type (and
// camera files never need it: ours and OpenCV's calibration samples write matrices as text).
// Refused wherever a reader would take it for base64: a JSON string starting "$base64$", a YAML
// "!!binary" (or "!^binary") tag, an XML type_id="binary". Throws InputError naming `source`.
void RefuseBase64(const std::string& text, const std::string& source) {
  auto fail = [&](const std::string& where) {
    throw InputError(source + ": malformed OpenCV FileStorage file: base64 data (" + where +
                     ") is not read; write the matrices' data as lists of numbers");
  };
  if (text.find("$base64$") != std::string::npos) fail("$base64$");
  for (size_t at = text.find("binary"); at != std::string::npos; at = text.find("binary", at + 1)) {
    const char before = at > 0 ? text[at - 1] : '\0';
    const char after = at + 6 < text.size() ? text[at + 6] : '\0';
    if (before == '!' || before == '^') fail("!!binary");
    if ((before == '"' || before == '\'') && after == before) fail("type_id=\"binary\"");
  }
}

}  // namespace

// -----------------------------------------------------------------------------------------------
// OpenCV FileStorage

CameraFile ReadOpenCVCamera(const std::string& path) {
  return ParseOpenCVCamera(ReadTextFile(path), path);
}

// `path` names the input in the messages (a file name, or the caller's `source`).
CameraFile ParseOpenCVCamera(const std::string& text, const std::string& path) {
  // cv::FileStorage reads its memory buffer as a C string and tells XML by this signature.
  if (text.find('\0') != std::string::npos) {
    throw InputError(path + ": not a text file (it contains a NUL byte)");
  }
  RefuseBase64(text, path);
  const size_t bom = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  if (text.compare(bom, 5, "<?xml") == 0) CheckXmlComplete(text, path);
  if (text.compare(bom, 5, "%YAML") == 0) CheckYamlDocuments(text.substr(bom), path);
  cv::FileStorage fs;
  try {
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": malformed OpenCV FileStorage file: " + e.err);
  } catch (const std::exception& e) {  // OpenCV's YAML reader can throw std::length_error too
    throw InputError(path + ": malformed OpenCV FileStorage file (" + e.what() + ")");
  }
  if (!fs.isOpened()) throw InputError(path + ": not an OpenCV FileStorage (YAML/XML) file");
  if (!fs.root().isMap()) throw InputError(path + ": expected a mapping of camera keys");

  auto fail = [&](const std::string& key, const std::string& what) {
    throw InputError(path + ": key '" + key + "': " + what);
  };
  auto require = [&](const char* key) {
    cv::FileNode n = fs[key];
    if (n.empty() || n.isNone()) {
      throw InputError(path + ": missing key '" + std::string(key) + "'");
    }
    return n;
  };
  auto read_int = [&](const char* key) {
    cv::FileNode n = require(key);
    if (!n.isInt()) fail(key, "expected an integer");
    return static_cast<int>(n);
  };
  auto read_matrix = [&](const char* key, cv::FileNode n, bool allow_empty) {
    // OpenCV allocates rows x cols before it reads the data, so a file announcing a huge matrix
    // would take gigabytes: check the size first (ours are 3x3 and at most 8 coefficients).
    if (!n.isMap() || !n["rows"].isInt() || !n["cols"].isInt()) {
      fail(key, "expected an !!opencv-matrix (rows, cols, dt, data)");
    }
    const int rows = static_cast<int>(n["rows"]), cols = static_cast<int>(n["cols"]);
    if (rows < 0 || cols < 0 || rows > kMaxOpenCVMatrixSide || cols > kMaxOpenCVMatrixSide) {
      fail(key, "rows and cols must be in 0.." + std::to_string(kMaxOpenCVMatrixSide) + ", got " +
                    std::to_string(rows) + "x" + std::to_string(cols));
    }
    cv::Mat m;
    try {
      n >> m;
    } catch (const cv::Exception& e) {
      fail(key, "expected an !!opencv-matrix: " + e.err);
    }
    if (m.empty() && !allow_empty) fail(key, "expected an !!opencv-matrix (rows, cols, dt, data)");
    if (m.channels() != 1) fail(key, "expected a single-channel matrix");
    cv::Mat d;
    m.convertTo(d, CV_64F);
    for (int r = 0; r < d.rows; ++r)
      for (int c = 0; c < d.cols; ++c)
        if (!std::isfinite(d.at<double>(r, c))) fail(key, "contains a non-finite value");
    return d;
  };

  CameraFile f;
  const int width = read_int("image_width");
  const int height = read_int("image_height");
  const cv::Mat Kcv = read_matrix("camera_matrix", require("camera_matrix"), false);
  if (Kcv.rows != 3 || Kcv.cols != 3) {
    fail("camera_matrix",
         "expected 3x3, got " + std::to_string(Kcv.rows) + "x" + std::to_string(Kcv.cols));
  }
  Eigen::Matrix3d K;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = Kcv.at<double>(r, c);
  CheckK(K, path, "camera_matrix");

  std::vector<double> dist;
  cv::FileNode dn = fs["distortion_coefficients"];
  if (!dn.empty() && !dn.isNone()) {
    const cv::Mat D = read_matrix("distortion_coefficients", dn, true);
    if (!D.empty() && D.rows != 1 && D.cols != 1) {
      fail("distortion_coefficients", "expected a 1xN or Nx1 matrix");
    }
    for (int i = 0; i < static_cast<int>(D.total()); ++i) dist.push_back(D.at<double>(i));
  }

  std::optional<LensModelId> model;
  cv::FileNode mn = fs["lens_model"];
  if (!mn.empty() && !mn.isNone()) {
    if (!mn.isString()) fail("lens_model", "expected a string");
    try {
      model = LensModelFromName(static_cast<std::string>(mn));
    } catch (const std::invalid_argument& e) {
      fail("lens_model", e.what());
    }
  }
  const int n = static_cast<int>(dist.size());
  if (!model) {
    if (n == 0) {
      model = LensModelId::kPinhole;
    } else if (n == 4 || n == 5) {
      model = LensModelId::kOpenCV5;
    } else if (n == 8) {
      model = LensModelId::kOpenCV8;
    } else {
      fail("distortion_coefficients",
           std::to_string(n) +
               " coefficients are not supported (4 or 5: opencv5, 8: opencv8; "
               "OpenCV's 12/14-coefficient thin-prism/tilt models are not)");
    }
  }
  const LensModelInfo& info = GetLensModelInfo(*model);
  if (*model == LensModelId::kPinhole) {
    if (std::any_of(dist.begin(), dist.end(), [](double d) { return d != 0.0; })) {
      fail("distortion_coefficients", "lens_model pinhole needs zero distortion");
    }
    dist.clear();
  } else if (*model == LensModelId::kOpenCV5 && n == 4) {
    dist.push_back(0.0);  // k3 = 0
  } else if (n != info.num_distortion) {
    fail("distortion_coefficients", "lens model " + std::string(info.name) + " needs " +
                                        std::to_string(info.num_distortion) + " coefficients (" +
                                        info.params_info + "), got " + std::to_string(n));
  }
  f.camera =
      MakeCamera(path, {"image_width", "camera_matrix", "camera_matrix", "distortion_coefficients"},
                 *model, width, height, ParamsFromK(K, dist));

  cv::FileNode rms = fs["avg_reprojection_error"];
  if (!rms.empty() && !rms.isNone()) {
    if (!rms.isReal() && !rms.isInt()) fail("avg_reprojection_error", "expected a number");
    const double v = static_cast<double>(rms);
    if (!std::isfinite(v) || v < 0) fail("avg_reprojection_error", "must be finite, >= 0");
    f.rms_px = v;
  }
  return f;
}

// Written by hand in exactly the layout cv::FileStorage produces, because cv::FileStorage writes
// -0.0 as "0." (every other double it writes as "%.16e", which is lossless).
std::string OpenCVCameraString(const CameraFile& file, bool xml) {
  const Camera& cam = file.camera;
  auto number = [](double v) {
    if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite number");
    char buf[40];
    std::snprintf(buf, sizeof(buf), "%.16e", v);
    return std::string(buf);
  };
  std::ostringstream s;
  auto scalar = [&](const std::string& key, const std::string& value) {
    if (xml) {
      s << '<' << key << '>' << value << "</" << key << ">\n";
    } else {
      s << key << ": " << value << '\n';
    }
  };
  auto matrix = [&](const std::string& key, const std::vector<double>& data, int rows, int cols) {
    std::string values;
    for (size_t i = 0; i < data.size(); ++i) {
      if (xml) {
        values += (i % 4 == 0 ? "\n    " : " ") + number(data[i]);
      } else {
        values += (i ? (i % 4 == 0 ? ",\n       " : ", ") : "") + number(data[i]);
      }
    }
    if (xml) {
      s << '<' << key << " type_id=\"opencv-matrix\">\n  <rows>" << rows << "</rows>\n  <cols>"
        << cols << "</cols>\n  <dt>d</dt>\n  <data>" << values << "</data></" << key << ">\n";
    } else {
      s << key << ": !!opencv-matrix\n   rows: " << rows << "\n   cols: " << cols
        << "\n   dt: d\n   data: [ " << values << " ]\n";
    }
  };

  s << (xml ? "<?xml version=\"1.0\"?>\n<opencv_storage>\n" : "%YAML:1.0\n---\n");
  if (file.provenance && !file.provenance->date.empty()) {
    scalar("calibration_time", "\"" + file.provenance->date + "\"");
  }
  scalar("image_width", std::to_string(cam.width()));
  scalar("image_height", std::to_string(cam.height()));
  const Eigen::Matrix3d K = cam.K();
  std::vector<double> k;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.push_back(K(r, c));
  matrix("camera_matrix", k, 3, 3);
  // Like OpenCV's calibration sample: an Nx1 matrix; a pinhole camera gets five zeros (and our
  // lens_model key says it is pinhole).
  std::vector<double> dist = cam.distortion();
  if (dist.empty()) dist.assign(5, 0.0);
  matrix("distortion_coefficients", dist, static_cast<int>(dist.size()), 1);
  if (file.rms_px) scalar("avg_reprojection_error", number(*file.rms_px));
  scalar("lens_model", cam.info().name);
  if (xml) s << "</opencv_storage>\n";
  return s.str();
}

void WriteOpenCVCamera(const std::string& path, const CameraFile& file) {
  WriteFileAtomic(path,
                  OpenCVCameraString(file, FileStorageFormat(path) == cv::FileStorage::FORMAT_XML));
}

}  // namespace circlemetry

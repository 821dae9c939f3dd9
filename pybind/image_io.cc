// core/image_io.h: the frames Python reads from disk go through the same loader as the CLIs, so a
// file gives the same pixels (and the same refusal) in both.
#include "circlemetry/core/image_io.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindImageIo(py::module_& m) {
  m.def(
      "load_image",
      [](const std::string& path) {
        cv::Mat image;
        {
          py::gil_scoped_release release;  // a 64 Mpx PNG decodes for half a second
          image = LoadImageGray(path);
        }
        return AdoptMatAsArray(std::move(image));
      },
      py::arg("path"),
      R"doc(A frame from disk as a 2-D numpy array, gray, keeping its bit depth (uint8 or uint16;
colour files are converted to gray): the loader of the CLIs (PGM, PNG and strip-TIFF gray frames
are read directly, other formats by OpenCV). Raises InputError (a ValueError) naming the file
when it is missing, corrupt or of another depth.

>>> _ = open("frame.pgm", "wb").write(b"P5\n3 2\n1023\n" + bytes(range(12)))
>>> load_image("frame.pgm")
array([[   1,  515, 1029],
       [1543, 2057, 2571]], dtype=uint16)
)doc");
}

}  // namespace circlemetry::python

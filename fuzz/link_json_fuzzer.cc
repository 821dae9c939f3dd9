// link.json (ParseLinkJson): any bytes. An accepted link must write back (LinkJsonString) to text
// that reads again and writes the same.
#include "circlemetry/metrology/tracker_link.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  TrackerLink link;
  try {
    link = ParseLinkJson(text, "fuzz.json");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) {
    std::fprintf(stderr, "accepted: %s, %zu targets\n", link.method.c_str(), link.targets.size());
  }
  fuzz::CheckRoundTrip(
      "link.json", [&] { return LinkJsonString(link); },
      [](const std::string& s) { return LinkJsonString(ParseLinkJson(s, "written.json")); });
  return 0;
}

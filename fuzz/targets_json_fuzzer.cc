// targets.json (ParseTargetsJson): any bytes. Accepted targets must write back
// (TargetsJsonString) to text that reads again and writes the same.
#include "circlemetry/metrology/tracker_link.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = fuzz::AsString(data, size);
  std::vector<TrackerTarget> targets;
  try {
    targets = ParseTargetsJson(text, "fuzz.json");
  } catch (const std::exception& e) {
    fuzz::NoteRejection(e);
    return 0;
  }
  if (fuzz::Verbose()) std::fprintf(stderr, "accepted: %zu targets\n", targets.size());
  fuzz::CheckRoundTrip(
      "targets.json", [&] { return TargetsJsonString(targets); },
      [](const std::string& s) { return TargetsJsonString(ParseTargetsJson(s, "written.json")); });
  return 0;
}

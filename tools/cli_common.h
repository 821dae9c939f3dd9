// The little framework every circlemetry command-line tool is written with: an argument parser
// with generated --help, an exception-safe main() wrapper, input expansion, image loading,
// progress messages and atomic outputs. Dependency-free apart from OpenCV (for images).
//
// A tool looks like this:
//
//   int main(int argc, char** argv) {
//     return circlemetry::cli::RunCli(argc, argv, [&] {
//       circlemetry::cli::ArgParser parser("synth_board", "Renders circle-grid board images.");
//       parser.AddOption("camera", "FILE", "camera.json to render with").Required();
//       parser.AddOption("views", "N", "number of views").Int().Default("20");
//       parser.AddFlag("overwrite", "replace existing images");
//       parser.AddPositional("IMAGE|DIR", "images or folders of images", 1, kUnlimited);
//       parser.AddExample("synth_board --camera cam.json --views 30 --out shots/");
//       const circlemetry::cli::Args args = parser.Parse(argc, argv);
//       const int views = args.Int("views");
//       ...
//       return 0;
//     });
//   }
//
// Exit codes: 0 success (also --help, --version), 1 internal failure (any other exception),
// 2 bad usage or bad input (UsageError, InputError). Errors are printed as "error: <tool>: ...".
#pragma once

#include <cstddef>
#include <functional>
#include <istream>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"  // WriteFileAtomic for text outputs
#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/core/image_io.h"

namespace circlemetry::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;
inline constexpr int kUnlimited = -1;  // max count of a positional argument without a limit

// Bad command line: unknown option, missing value, value of the wrong type. The message names
// the tool and the option; RunCli prints it with a hint to --help and exits with kExitUsage.
class UsageError : public InputError {
 public:
  using InputError::InputError;
};

// Thrown by ArgParser::Parse for --help / --version; RunCli prints `text` on stdout, exits 0.
struct EarlyExit {
  std::string text;
};

enum class ValueType { kString, kInt, kDouble, kStringList, kIntList, kDoubleList };

// One declared --option. Built by ArgParser::AddOption and refined by chaining, e.g.
// parser.AddOption("views", "N", "number of views").Int().Default("20").
struct OptionSpec {
  std::string name;     // long name without the dashes
  char short_name = 0;  // 0: none
  std::string metavar;  // value placeholder in --help ("FILE"); empty for flags
  std::string help;
  ValueType type = ValueType::kString;
  bool is_flag = false;
  bool required = false;
  bool repeated = false;  // may be given several times; Args::Repeated returns every value
  std::optional<std::string> default_value;
  std::vector<std::string> choices;  // allowed values (for lists: allowed elements); empty: any

  OptionSpec& Required() {
    required = true;
    return *this;
  }
  OptionSpec& Default(std::string value) {
    default_value = std::move(value);
    return *this;
  }
  OptionSpec& Repeated() {
    repeated = true;
    return *this;
  }
  OptionSpec& Short(char c) {
    short_name = c;
    return *this;
  }
  OptionSpec& Choices(std::vector<std::string> c) {
    choices = std::move(c);
    return *this;
  }
  OptionSpec& Int() {
    type = ValueType::kInt;
    return *this;
  }
  OptionSpec& Double() {
    type = ValueType::kDouble;
    return *this;
  }
  OptionSpec& StringList() {
    type = ValueType::kStringList;
    return *this;
  }
  OptionSpec& IntList() {
    type = ValueType::kIntList;
    return *this;
  }
  OptionSpec& DoubleList() {
    type = ValueType::kDoubleList;
    return *this;
  }
};

struct PositionalSpec {
  std::string name;  // as shown in usage: "IMAGE|DIR"
  std::string help;
  int min_count = 1;
  int max_count = 1;  // kUnlimited for "any number"
};

// The parsed command line. Getters take the long option name without dashes. Asking for an
// option that was never declared is a programming error (std::logic_error); a value that does
// not parse as the requested type is a UsageError naming the option.
class Args {
 public:
  const std::string& tool() const { return tool_; }

  // Given on the command line, or has a default.
  bool Has(const std::string& name) const;
  // Given on the command line (defaults do not count).
  bool Given(const std::string& name) const;
  bool Flag(const std::string& name) const;

  // The (last) value, or the default. std::logic_error if neither exists: check Has() first for
  // optional options without a default.
  std::string String(const std::string& name) const;
  int Int(const std::string& name) const;
  double Double(const std::string& name) const;
  // Comma-separated values ("zhang,mrcal", "0.1,0.2"); empty elements are an error.
  std::vector<std::string> List(const std::string& name) const;
  std::vector<int> IntList(const std::string& name) const;
  std::vector<double> DoubleList(const std::string& name) const;
  // Every occurrence of a repeated option in command-line order (the default alone if none).
  std::vector<std::string> Repeated(const std::string& name) const;
  std::optional<std::string> OptionalString(const std::string& name) const;

  // All positional arguments in order, and those of one declared positional slot.
  const std::vector<std::string>& Positionals() const { return positionals_; }
  std::vector<std::string> Positional(const std::string& name) const;

 private:
  friend class ArgParser;
  const OptionSpec& Spec(const std::string& name) const;
  std::string Value(const std::string& name) const;

  std::string tool_;
  std::map<std::string, OptionSpec> specs_;
  std::map<std::string, std::vector<std::string>> values_;  // given on the command line
  std::map<std::string, bool> flags_;
  std::vector<std::string> positionals_;
  std::map<std::string, std::vector<std::string>> positional_slots_;
};

class ArgParser {
 public:
  // `summary` is one line; longer text goes into SetDescription. Adds -h/--help, --version,
  // -q/--quiet (which silences Progress()) and --threads N, so every tool has them and none
  // declares its own: Parse validates N in 0..kMaxThreads (UsageError naming --threads) and makes
  // it the process's DefaultThreadCount (core/parallel.h; 0 = all hardware threads), which every
  // parallel stage left at its default `threads` / `num_threads` of 0 then uses. An explicit
  // --threads also sets OpenCV's thread count (cv::setNumThreads, at most the cores), so it
  // bounds the whole run.
  ArgParser(std::string tool, std::string summary);

  void SetDescription(std::string description) { description_ = std::move(description); }
  // An option taking a value. The returned reference stays valid for the parser's lifetime.
  OptionSpec& AddOption(const std::string& name, const std::string& metavar,
                        const std::string& help);
  OptionSpec& AddFlag(const std::string& name, const std::string& help);
  // Positional slots are filled in declaration order.
  void AddPositional(const std::string& name, const std::string& help, int min_count = 1,
                     int max_count = 1);
  // A command line shown under EXAMPLES, with an optional one-line explanation.
  void AddExample(const std::string& command_line, const std::string& explanation = "");

  // Throws UsageError on bad input, EarlyExit for --help/--version. argv[0] is skipped.
  Args Parse(int argc, const char* const* argv) const;
  // Same, on the arguments alone (without the program name).
  Args Parse(const std::vector<std::string>& arguments) const;

  // The full --help text.
  std::string Help() const;
  // The one-line "usage: ..." synopsis.
  std::string Usage() const;

 private:
  const OptionSpec* FindLong(const std::string& name) const;
  const OptionSpec* FindShort(char c) const;
  void CheckValue(const OptionSpec& spec, const std::string& value) const;

  std::string tool_;
  std::string summary_;
  std::string description_;
  std::vector<std::unique_ptr<OptionSpec>> options_;  // stable addresses for chaining
  std::vector<PositionalSpec> positionals_;
  std::vector<std::pair<std::string, std::string>> examples_;
};

// A numeric option that must lie in [lo, hi]: a UsageError "<tool>: --NAME must be in [lo, hi],
// got v" otherwise (NaN is never in range). Bounds say what the option can mean, and cap the work
// it can ask for (limits.h).
double DoubleInRange(const Args& args, const std::string& name, double lo, double hi);
int IntInRange(const Args& args, const std::string& name, int lo, int hi);

// Runs a tool's body and turns every outcome into an exit code and a message, so no tool ever
// dies from an uncaught exception: EarlyExit → text on stdout, 0; UsageError → 2 with a hint to
// --help; InputError → 2; any other exception → 1. Messages go to stderr as "error: <tool>: ...",
// where <tool> is the basename of argv[0].
int RunCli(int argc, char** argv, const std::function<int()>& body);

// Image files accepted as inputs, lower case, with the dot.
const std::vector<std::string>& ImageExtensions();
bool HasImageExtension(const std::string& path);

// Expands FILE|DIR arguments into image paths: files are taken as they are (but must exist and
// have an image extension), directories contribute their image files (not recursive, hidden
// files skipped) in natural order (img2 before img10). Throws InputError naming the path for a
// missing path, a non-image file, a directory without images, an empty list or a duplicate.
std::vector<std::string> ExpandInputs(const std::vector<std::string>& inputs);

// The frames of a batch, in order: the FILE|DIR arguments (expanded by ExpandInputs, before any
// work), then the lines of a list file, or of stdin for "-", read as they arrive so that a
// production cell can feed a running tool. List lines are paths (a directory contributes its
// images); blank lines and lines starting with '#' are skipped. A listed path that turns out to
// be bad is returned all the same: its measurement fails with the reason and the batch goes on.
class FrameFeed {
 public:
  // `arguments` may contain "-" (stdin) once; `list_file` ("-" for stdin) is optional. Throws
  // UsageError when stdin is asked for twice or nothing is given, InputError for a bad argument
  // or an unreadable list file.
  FrameFeed(const std::vector<std::string>& arguments, const std::optional<std::string>& list_file);
  ~FrameFeed();
  FrameFeed(const FrameFeed&) = delete;
  FrameFeed& operator=(const FrameFeed&) = delete;

  // The next frame; false at the end of the batch.
  bool Next(std::string* path);
  // The frames known before the work starts (the expanded arguments).
  const std::vector<std::string>& upfront() const { return upfront_; }
  // Total count when every frame is known up front, 0 while a list is still being read.
  int known_total() const { return list_ ? 0 : static_cast<int>(upfront_.size()); }

 private:
  std::vector<std::string> upfront_;
  size_t next_upfront_ = 0;
  std::vector<std::string> pending_;  // a listed directory's images
  std::unique_ptr<std::istream> list_file_;
  std::istream* list_ = nullptr;  // stdin or list_file_
  std::string list_name_;
};

// --prefetch MODE for the tools that read a batch of frames: whether the next frame is decoded
// while the current one is worked on (core/frame_pipeline.h; the default "auto" times both ways).
void AddPrefetchOption(ArgParser& parser);
PrefetchMode PrefetchModeOption(const Args& args);

// "Natural" ordering: digit runs compare as numbers, the rest byte-wise.
bool NaturalLess(const std::string& a, const std::string& b);

// The image readers and writers are core's (core/image_io.h); the tools call them as cli::.
using ::circlemetry::LoadImageGray;
using ::circlemetry::WriteImageAtomic;
using ::circlemetry::WritePngAtomic;

// Creates `dir` (and parents) if needed; throws InputError naming it when that fails or it is a
// file.
void EnsureDirectory(const std::string& dir);

// Progress on stderr: "<tool>: [i/n] what" ("[i]" when n is 0: not known yet). i is 1-based. Silent
// after SetQuiet(true), which Parse does for --quiet.
void Progress(const std::string& tool, int i, int n, const std::string& what);
// A free-form status line on stderr ("<tool>: message"), also silenced by --quiet.
void Status(const std::string& tool, const std::string& message);
void SetQuiet(bool quiet);
bool IsQuiet();

}  // namespace circlemetry::cli

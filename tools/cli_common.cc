#include "cli_common.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <opencv2/core/utility.hpp>  // cv::setNumThreads
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "circlemetry/core/parallel.h"

namespace circlemetry::cli {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_quiet{false};

constexpr size_t kNumStandardOptions = 4;  // --help, --version, --quiet, --threads, declared first

std::string Dashed(const OptionSpec& spec) { return "--" + spec.name; }

std::string TypeName(ValueType t) {
  switch (t) {
    case ValueType::kString:
      return "a string";
    case ValueType::kInt:
      return "an integer";
    case ValueType::kDouble:
      return "a finite number";
    case ValueType::kStringList:
      return "a comma-separated list";
    case ValueType::kIntList:
      return "a comma-separated list of integers";
    case ValueType::kDoubleList:
      return "a comma-separated list of numbers";
  }
  return "a value";
}

std::optional<long> ParseLong(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size()) return std::nullopt;
  return v;
}

std::optional<int> ParseInt(const std::string& s) {
  const auto v = ParseLong(s);
  if (!v || *v < std::numeric_limits<int>::min() || *v > std::numeric_limits<int>::max()) {
    return std::nullopt;
  }
  return static_cast<int>(*v);
}

std::optional<double> ParseDouble(const std::string& s) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return std::nullopt;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (errno == ERANGE || end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

// Splits "a,b,c"; nullopt when an element is empty ("a,,b", trailing comma).
std::optional<std::vector<std::string>> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  for (const auto& e : out)
    if (e.empty()) return std::nullopt;
  return out;
}

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + v[i];
  return s;
}

std::string Basename(const char* argv0) {
  if (argv0 == nullptr || *argv0 == '\0') return "circlemetry";
  return fs::path(argv0).filename().string();
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Args

const OptionSpec& Args::Spec(const std::string& name) const {
  auto it = specs_.find(name);
  if (it == specs_.end()) {
    throw std::logic_error(tool_ + ": option --" + name + " was never declared");
  }
  return it->second;
}

bool Args::Given(const std::string& name) const {
  const OptionSpec& spec = Spec(name);
  if (spec.is_flag) return flags_.count(name) > 0;
  return values_.count(name) > 0;
}

bool Args::Has(const std::string& name) const {
  return Given(name) || Spec(name).default_value.has_value();
}

bool Args::Flag(const std::string& name) const {
  const OptionSpec& spec = Spec(name);
  if (!spec.is_flag) throw std::logic_error(tool_ + ": --" + name + " is not a flag");
  return flags_.count(name) > 0;
}

std::string Args::Value(const std::string& name) const {
  const OptionSpec& spec = Spec(name);
  if (spec.is_flag) throw std::logic_error(tool_ + ": --" + name + " is a flag, use Flag()");
  auto it = values_.find(name);
  if (it != values_.end()) return it->second.back();
  if (spec.default_value) return *spec.default_value;
  throw std::logic_error(tool_ + ": --" + name +
                         " was not given and has no default; check Has() first");
}

std::string Args::String(const std::string& name) const { return Value(name); }

std::optional<std::string> Args::OptionalString(const std::string& name) const {
  if (!Has(name)) return std::nullopt;
  return Value(name);
}

int Args::Int(const std::string& name) const {
  const std::string v = Value(name);
  const auto parsed = ParseInt(v);
  if (!parsed) throw UsageError(tool_ + ": --" + name + ": expected an integer, got '" + v + "'");
  return *parsed;
}

double Args::Double(const std::string& name) const {
  const std::string v = Value(name);
  const auto parsed = ParseDouble(v);
  if (!parsed) {
    throw UsageError(tool_ + ": --" + name + ": expected a finite number, got '" + v + "'");
  }
  return *parsed;
}

std::vector<std::string> Args::List(const std::string& name) const {
  const std::string v = Value(name);
  const auto parts = SplitList(v);
  if (!parts) {
    throw UsageError(tool_ + ": --" + name + ": empty element in list '" + v + "'");
  }
  return *parts;
}

std::vector<int> Args::IntList(const std::string& name) const {
  std::vector<int> out;
  for (const auto& e : List(name)) {
    const auto parsed = ParseInt(e);
    if (!parsed) {
      throw UsageError(tool_ + ": --" + name + ": expected integers, got '" + e + "'");
    }
    out.push_back(*parsed);
  }
  return out;
}

std::vector<double> Args::DoubleList(const std::string& name) const {
  std::vector<double> out;
  for (const auto& e : List(name)) {
    const auto parsed = ParseDouble(e);
    if (!parsed) {
      throw UsageError(tool_ + ": --" + name + ": expected finite numbers, got '" + e + "'");
    }
    out.push_back(*parsed);
  }
  return out;
}

std::vector<std::string> Args::Repeated(const std::string& name) const {
  const OptionSpec& spec = Spec(name);
  auto it = values_.find(name);
  if (it != values_.end()) return it->second;
  if (spec.default_value) return {*spec.default_value};
  return {};
}

std::vector<std::string> Args::Positional(const std::string& name) const {
  auto it = positional_slots_.find(name);
  if (it == positional_slots_.end()) {
    throw std::logic_error(tool_ + ": positional " + name + " was never declared");
  }
  return it->second;
}

// ---------------------------------------------------------------------------------------------
// ArgParser

ArgParser::ArgParser(std::string tool, std::string summary)
    : tool_(std::move(tool)), summary_(std::move(summary)) {
  AddFlag("help", "show this help and exit").Short('h');
  AddFlag("version", "print the circlemetry version and exit");
  AddFlag("quiet", "no progress messages on stderr").Short('q');
  AddOption("threads", "N", "worker threads for the parallel stages (0 = all hardware threads)")
      .Int()
      .Default("0");
  static_assert(kNumStandardOptions == 4, "keep in sync with the options above");
}

OptionSpec& ArgParser::AddOption(const std::string& name, const std::string& metavar,
                                 const std::string& help) {
  if (name.empty() || name[0] == '-') {
    throw std::logic_error(tool_ + ": option names are declared without dashes: '" + name + "'");
  }
  if (FindLong(name) != nullptr) {
    throw std::logic_error(tool_ + ": option --" + name + " declared twice");
  }
  auto spec = std::make_unique<OptionSpec>();
  spec->name = name;
  spec->metavar = metavar.empty() ? "VALUE" : metavar;
  spec->help = help;
  options_.push_back(std::move(spec));
  return *options_.back();
}

OptionSpec& ArgParser::AddFlag(const std::string& name, const std::string& help) {
  OptionSpec& spec = AddOption(name, "", help);
  spec.metavar.clear();
  spec.is_flag = true;
  return spec;
}

void ArgParser::AddPositional(const std::string& name, const std::string& help, int min_count,
                              int max_count) {
  if (min_count < 0 || (max_count != kUnlimited && max_count < min_count)) {
    throw std::logic_error(tool_ + ": positional " + name + ": bad count range");
  }
  positionals_.push_back({name, help, min_count, max_count});
}

void ArgParser::AddExample(const std::string& command_line, const std::string& explanation) {
  examples_.emplace_back(command_line, explanation);
}

const OptionSpec* ArgParser::FindLong(const std::string& name) const {
  for (const auto& o : options_)
    if (o->name == name) return o.get();
  return nullptr;
}

const OptionSpec* ArgParser::FindShort(char c) const {
  for (const auto& o : options_)
    if (o->short_name == c) return o.get();
  return nullptr;
}

void ArgParser::CheckValue(const OptionSpec& spec, const std::string& value) const {
  const std::string where = tool_ + ": " + Dashed(spec) + ": ";
  std::vector<std::string> elements = {value};
  const bool is_list = spec.type == ValueType::kStringList || spec.type == ValueType::kIntList ||
                       spec.type == ValueType::kDoubleList;
  if (is_list) {
    auto parts = SplitList(value);
    if (!parts) throw UsageError(where + "empty element in list '" + value + "'");
    elements = *parts;
  }
  for (const auto& e : elements) {
    bool ok = true;
    switch (spec.type) {
      case ValueType::kInt:
      case ValueType::kIntList:
        ok = ParseInt(e).has_value();
        break;
      case ValueType::kDouble:
      case ValueType::kDoubleList:
        ok = ParseDouble(e).has_value();
        break;
      default:
        break;
    }
    if (!ok) throw UsageError(where + "expected " + TypeName(spec.type) + ", got '" + value + "'");
    if (!spec.choices.empty() &&
        std::find(spec.choices.begin(), spec.choices.end(), e) == spec.choices.end()) {
      throw UsageError(where + "'" + e + "' is not one of " + Join(spec.choices, ", "));
    }
  }
}

Args ArgParser::Parse(int argc, const char* const* argv) const {
  std::vector<std::string> arguments;
  for (int i = 1; i < argc; ++i) arguments.emplace_back(argv[i]);
  return Parse(arguments);
}

Args ArgParser::Parse(const std::vector<std::string>& arguments) const {
  Args args;
  args.tool_ = tool_;
  for (const auto& o : options_) {
    args.specs_[o->name] = *o;
    if (o->default_value) {
      try {
        CheckValue(*o, *o->default_value);
      } catch (const UsageError& e) {
        throw std::logic_error(std::string("bad default: ") + e.what());
      }
    }
  }

  auto store = [&](const OptionSpec& spec, const std::string& value) {
    CheckValue(spec, value);
    auto& v = args.values_[spec.name];
    if (!v.empty() && !spec.repeated) {
      throw UsageError(tool_ + ": " + Dashed(spec) + " given more than once");
    }
    v.push_back(value);
  };

  // A user asking for help gets it, whatever else is wrong with the line.
  for (const auto& a : arguments) {
    if (a == "--") break;
    if (a == "--help" || a == "-h") throw EarlyExit{Help()};
  }

  std::vector<std::string> positional;
  bool only_positional = false;
  for (size_t i = 0; i < arguments.size(); ++i) {
    const std::string& a = arguments[i];
    if (only_positional || a.size() < 2 || a[0] != '-' ||
        (a[1] != '-' && (std::isdigit(static_cast<unsigned char>(a[1])) || a[1] == '.'))) {
      positional.push_back(a);  // includes "-" and negative numbers
      continue;
    }
    if (a == "--") {
      only_positional = true;
      continue;
    }
    const OptionSpec* spec = nullptr;
    std::optional<std::string> inline_value;
    if (a[1] == '-') {
      std::string name = a.substr(2);
      const size_t eq = name.find('=');
      if (eq != std::string::npos) {
        inline_value = name.substr(eq + 1);
        name = name.substr(0, eq);
      }
      spec = FindLong(name);
      if (spec == nullptr) throw UsageError(tool_ + ": unknown option --" + name);
    } else {
      if (a.size() != 2) throw UsageError(tool_ + ": unknown option " + a);
      spec = FindShort(a[1]);
      if (spec == nullptr) throw UsageError(tool_ + ": unknown option " + a);
    }
    if (spec->is_flag) {
      if (inline_value) throw UsageError(tool_ + ": " + Dashed(*spec) + " takes no value");
      args.flags_[spec->name] = true;
      continue;
    }
    if (inline_value) {
      store(*spec, *inline_value);
      continue;
    }
    // The next argument is the value, unless it is missing or is itself a --option (a forgotten
    // value); negative numbers such as "-5" are values.
    if (i + 1 >= arguments.size() ||
        (arguments[i + 1].size() > 2 && arguments[i + 1].rfind("--", 0) == 0)) {
      throw UsageError(tool_ + ": " + Dashed(*spec) + " needs a value (" + spec->metavar + ")");
    }
    store(*spec, arguments[++i]);
  }

  if (args.flags_.count("version")) {
    throw EarlyExit{tool_ + " (circlemetry) " CIRCLEMETRY_VERSION "\n"};
  }

  const int threads = args.Int("threads");  // before the other checks: its error names it
  if (threads < 0 || threads > kMaxThreads) {
    throw UsageError(tool_ + ": --threads must be in [0, " + std::to_string(kMaxThreads) +
                     "], got " + std::to_string(threads));
  }

  for (const auto& o : options_) {
    if (o->required && !args.values_.count(o->name)) {
      throw UsageError(tool_ + ": missing required option " + Dashed(*o) + " " + o->metavar);
    }
  }

  // Fill positional slots in order, each taking as many as it may while leaving enough for the
  // minimum of the slots after it.
  size_t next = 0;
  for (size_t s = 0; s < positionals_.size(); ++s) {
    const PositionalSpec& p = positionals_[s];
    size_t later_min = 0;
    for (size_t t = s + 1; t < positionals_.size(); ++t) later_min += positionals_[t].min_count;
    const size_t remaining = positional.size() - next;
    size_t take = remaining > later_min ? remaining - later_min : 0;
    if (p.max_count != kUnlimited) take = std::min(take, static_cast<size_t>(p.max_count));
    if (take < static_cast<size_t>(p.min_count)) {
      throw UsageError(
          tool_ + ": missing argument " + p.name +
          (p.min_count > 1 ? " (need at least " + std::to_string(p.min_count) + ")" : ""));
    }
    auto& slot = args.positional_slots_[p.name];
    slot.assign(positional.begin() + next, positional.begin() + next + take);
    next += take;
  }
  if (next < positional.size()) {
    throw UsageError(tool_ + ": unexpected argument '" + positional[next] + "'");
  }
  args.positionals_ = positional;
  SetQuiet(args.flags_.count("quiet") > 0);
  SetDefaultThreadCount(threads);
  // OpenCV's own pool (its internal parallel kernels: resize, Canny, filters) obeys an explicit
  // --threads too, up to the cores (its TBB backend refuses more, with a warning); left alone
  // otherwise (-1: OpenCV's default, all cores). Our loops never use it (core/parallel.h).
  if (args.Given("threads")) {
    cv::setNumThreads(threads > 0 ? std::min(threads, HardwareThreads()) : -1);
  }
  return args;
}

std::string ArgParser::Usage() const {
  std::ostringstream s;
  s << "usage: " << tool_;
  for (const auto& o : options_) {
    if (o->required) s << " --" << o->name << ' ' << o->metavar;
  }
  s << " [options]";
  for (const auto& p : positionals_) {
    s << ' ';
    if (p.min_count == 0) s << '[';
    s << p.name;
    if (p.max_count == kUnlimited || p.max_count > 1) s << " ...";
    if (p.min_count == 0) s << ']';
  }
  return s.str();
}

std::string ArgParser::Help() const {
  auto left_column = [](const OptionSpec& o) {
    std::string l = o.short_name ? std::string("-") + o.short_name + ", " : "    ";
    l += "--" + o.name;
    if (!o.is_flag) l += " " + o.metavar;
    return l;
  };
  size_t width = 0;
  for (const auto& o : options_) width = std::max(width, left_column(*o).size());
  for (const auto& p : positionals_) width = std::max(width, p.name.size() + 4);
  width = std::min<size_t>(width, 34);

  auto emit = [&](std::ostringstream& s, const std::string& left, const std::string& help) {
    s << "  " << left;
    if (left.size() > width) {
      s << "\n  " << std::string(width, ' ');
    } else {
      s << std::string(width - left.size(), ' ');
    }
    // Continuation lines of a multi-line help align with its first line.
    for (char c : "  " + help) {
      s << c;
      if (c == '\n') s << "  " << std::string(width + 2, ' ');
    }
    s << '\n';
  };

  std::ostringstream s;
  s << Usage() << "\n\n" << summary_ << '\n';
  if (!description_.empty()) s << '\n' << description_ << '\n';
  if (!positionals_.empty()) {
    s << "\nARGUMENTS\n";
    for (const auto& p : positionals_) emit(s, p.name, p.help);
  }
  s << "\nOPTIONS\n";
  // The tool's own options first, then the standard ones every tool has.
  std::vector<const OptionSpec*> ordered;
  for (size_t i = kNumStandardOptions; i < options_.size(); ++i) {
    ordered.push_back(options_[i].get());
  }
  for (size_t i = 0; i < kNumStandardOptions; ++i) ordered.push_back(options_[i].get());
  for (const OptionSpec* o : ordered) {
    std::string help = o->help;
    if (!o->choices.empty()) help += " (one of: " + Join(o->choices, ", ") + ")";
    if (o->required) help += " [required]";
    if (o->default_value) help += " [default: " + *o->default_value + "]";
    if (o->repeated) help += " [may be repeated]";
    emit(s, left_column(*o), help);
  }
  if (!examples_.empty()) {
    s << "\nEXAMPLES\n";
    for (const auto& [cmd, why] : examples_) {
      if (!why.empty()) s << "  # " << why << '\n';
      s << "  " << cmd << '\n';
    }
  }
  return s.str();
}

double DoubleInRange(const Args& args, const std::string& name, double lo, double hi) {
  const double v = args.Double(name);
  if (!(v >= lo && v <= hi)) {
    std::ostringstream s;
    s << args.tool() << ": --" << name << " must be in [" << lo << ", " << hi << "], got " << v;
    throw UsageError(s.str());
  }
  return v;
}

int IntInRange(const Args& args, const std::string& name, int lo, int hi) {
  const int v = args.Int(name);
  if (v < lo || v > hi) {
    throw UsageError(args.tool() + ": --" + name + " must be in [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "], got " + std::to_string(v));
  }
  return v;
}

// ---------------------------------------------------------------------------------------------
// RunCli

int RunCli(int argc, char** argv, const std::function<int()>& body) {
  const std::string tool = Basename(argc > 0 ? argv[0] : nullptr);
  try {
    return body();
  } catch (const EarlyExit& e) {
    std::cout << e.text << std::flush;
    return kExitOk;
  } catch (const UsageError& e) {
    std::cerr << "error: " << e.what() << "\n(run '" << tool << " --help' for usage)\n";
    return kExitUsage;
  } catch (const InputError& e) {
    std::cerr << "error: " << tool << ": " << e.what() << '\n';
    return kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "error: " << tool << ": " << e.what() << '\n';
    return kExitFailure;
  } catch (...) {
    std::cerr << "error: " << tool << ": unknown exception\n";
    return kExitFailure;
  }
}

// ---------------------------------------------------------------------------------------------
// Inputs and images

const std::vector<std::string>& ImageExtensions() {
  static const std::vector<std::string> kExt = {".png",  ".pgm", ".ppm",  ".tif",
                                                ".tiff", ".jpg", ".jpeg", ".bmp"};
  return kExt;
}

bool HasImageExtension(const std::string& path) {
  const std::string ext = LowercaseExtension(path);
  const auto& all = ImageExtensions();
  return std::find(all.begin(), all.end(), ext) != all.end();
}

void AddPrefetchOption(ArgParser& parser) {
  parser
      .AddOption("prefetch", "MODE",
                 "decode the next frame while this one is worked on: auto (when that measured "
                 "faster), on, off")
      .Choices({"auto", "on", "off"})
      .Default("auto");
}

PrefetchMode PrefetchModeOption(const Args& args) {
  return PrefetchModeFromString(args.String("prefetch"));
}

bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i]));
    const bool db = std::isdigit(static_cast<unsigned char>(b[j]));
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      // Compare digit runs as numbers without overflow: strip leading zeros, then by length.
      size_t is = i, js = j;
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      if (ie - is != je - js) return ie - is < je - js;
      const int c = a.compare(is, ie - is, b, js, je - js);
      if (c != 0) return c < 0;
      if (ie - i != je - j) return ie - i < je - j;  // "01" before "001": fewer zeros first
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i;
      ++j;
    }
  }
  return a.size() - i < b.size() - j;
}

std::vector<std::string> ExpandInputs(const std::vector<std::string>& inputs) {
  if (inputs.empty()) throw InputError("no input images given");
  const std::string accepted = Join(ImageExtensions(), " ");
  std::vector<std::string> out;
  for (const auto& input : inputs) {
    std::error_code ec;
    const fs::file_status st = fs::status(input, ec);
    if (ec || !fs::exists(st)) throw InputError(input + ": no such file or directory");
    if (fs::is_directory(st)) {
      std::vector<std::string> found;
      for (const auto& entry : fs::directory_iterator(input, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.empty() || name[0] == '.') continue;
        if (!entry.is_regular_file(ec) || !HasImageExtension(name)) continue;
        found.push_back(entry.path().string());
      }
      if (ec) throw InputError(input + ": cannot list directory (" + ec.message() + ")");
      if (found.empty()) {
        throw InputError(input + ": directory contains no images (" + accepted + ")");
      }
      std::sort(found.begin(), found.end(), NaturalLess);
      out.insert(out.end(), found.begin(), found.end());
    } else {
      if (!HasImageExtension(input)) {
        throw InputError(input + ": not an image file (expected one of " + accepted + ")");
      }
      out.push_back(input);
    }
  }
  std::set<std::string> seen;
  for (const auto& p : out) {
    const std::string key = fs::weakly_canonical(p).string();
    if (!seen.insert(key).second) throw InputError(p + ": image listed more than once");
  }
  return out;
}

FrameFeed::FrameFeed(const std::vector<std::string>& arguments,
                     const std::optional<std::string>& list_file) {
  std::vector<std::string> files;
  bool stdin_argument = false;
  for (const std::string& a : arguments) {
    if (a != "-") {
      files.push_back(a);
    } else if (stdin_argument) {
      throw UsageError("'-' (frames from stdin) given more than once");
    } else {
      stdin_argument = true;
    }
  }
  if (stdin_argument && list_file) {
    throw UsageError("frames from stdin ('-') and --frames-from cannot be combined");
  }
  if (!files.empty()) upfront_ = ExpandInputs(files);
  const std::string list = stdin_argument ? "-" : list_file.value_or("");
  if (list == "-") {
    list_ = &std::cin;
    list_name_ = "stdin";
  } else if (!list.empty()) {
    std::error_code ec;
    if (!fs::exists(list, ec)) throw InputError(list + ": no such frame list");
    if (fs::is_directory(list, ec)) throw InputError(list + ": is a directory, not a frame list");
    list_file_ = std::make_unique<std::ifstream>(list);
    if (!*list_file_) throw InputError(list + ": cannot open frame list");
    list_ = list_file_.get();
    list_name_ = list;
  }
  if (upfront_.empty() && !list_) throw UsageError("no frames given");
}

FrameFeed::~FrameFeed() = default;

bool FrameFeed::Next(std::string* path) {
  if (next_upfront_ < upfront_.size()) {
    *path = upfront_[next_upfront_++];
    return true;
  }
  while (true) {
    if (!pending_.empty()) {
      *path = pending_.front();
      pending_.erase(pending_.begin());
      return true;
    }
    if (!list_) return false;
    std::string line;
    if (!std::getline(*list_, line)) {
      if (list_->bad()) throw std::runtime_error(list_name_ + ": read error");
      list_ = nullptr;
      return false;
    }
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t'))
      line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::error_code ec;
    if (fs::is_directory(line, ec)) {
      try {
        pending_ = ExpandInputs({line});
        continue;
      } catch (const InputError&) {
        // Reported as that entry's failure by whoever measures it.
      }
    }
    *path = line;
    return true;
  }
}

void EnsureDirectory(const std::string& dir) {
  std::error_code ec;
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec)) throw InputError(dir + ": exists and is not a directory");
    return;
  }
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir + ": cannot create directory (" + ec.message() + ")");
}

// ---------------------------------------------------------------------------------------------
// Progress

void SetQuiet(bool quiet) { g_quiet = quiet; }
bool IsQuiet() { return g_quiet; }

// Each line goes out in one write: with a batch's prefetch, the process step and the feed run on
// two threads, and a line must not be interleaved with another.
void Progress(const std::string& tool, int i, int n, const std::string& what) {
  if (g_quiet) return;
  const std::string count = n > 0 ? std::to_string(i) + '/' + std::to_string(n) : std::to_string(i);
  std::cerr << (tool + ": [" + count + "] " + what + '\n') << std::flush;
}

void Status(const std::string& tool, const std::string& message) {
  if (g_quiet) return;
  std::cerr << (tool + ": " + message + '\n') << std::flush;
}

}  // namespace circlemetry::cli

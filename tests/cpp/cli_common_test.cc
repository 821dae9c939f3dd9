// tools/cli_common: argument parsing, exit codes, input expansion and image loading.
#include "cli_common.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "circlemetry/core/parallel.h"
#include "test_support.h"

namespace circlemetry::cli {
namespace {

namespace fs = std::filesystem;

ArgParser MakeParser() {
  ArgParser p("synth_board", "Renders circle-grid board images.");
  p.AddOption("camera", "FILE", "camera.json to render with").Required();
  p.AddOption("views", "N", "number of views").Int().Default("20");
  p.AddOption("noise-dn", "SIGMA", "Gaussian noise in grey levels").Double().Default("0.5");
  p.AddOption("compare", "LIST", "baselines to compare").StringList().Choices({"zhang", "mrcal"});
  p.AddOption("tilts", "DEGS", "tilt angles").DoubleList();
  p.AddOption("define", "K=V", "extra settings").Repeated();
  p.AddOption("out", "DIR", "output directory").Short('o');
  p.AddFlag("iterate", "use the iterative compensation");
  p.AddPositional("IMAGE|DIR", "images or folders of images", 1, kUnlimited);
  p.AddExample("synth_board --camera cam.json --views 30 shots/", "thirty views");
  return p;
}

std::string ExpectUsageError(const ArgParser& p, const std::vector<std::string>& argv) {
  try {
    p.Parse(argv);
  } catch (const UsageError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no UsageError";
  return "";
}

TEST(ArgParser, ParsesTypedValuesDefaultsFlagsAndPositionals) {
  const Args a =
      MakeParser().Parse({"--camera", "cam.json", "--views=7", "--tilts", "-10,0,12.5", "a.png",
                          "--iterate", "--define", "x=1", "--define", "y=2", "-o", "out", "dir/"});
  EXPECT_EQ(a.String("camera"), "cam.json");
  EXPECT_EQ(a.Int("views"), 7);
  EXPECT_TRUE(a.Given("views"));
  EXPECT_DOUBLE_EQ(a.Double("noise-dn"), 0.5);  // default
  EXPECT_FALSE(a.Given("noise-dn"));
  EXPECT_TRUE(a.Has("noise-dn"));
  EXPECT_FALSE(a.Has("compare"));
  EXPECT_EQ(a.OptionalString("compare"), std::nullopt);
  EXPECT_EQ(a.DoubleList("tilts"), (std::vector<double>{-10.0, 0.0, 12.5}));
  EXPECT_EQ(a.Repeated("define"), (std::vector<std::string>{"x=1", "y=2"}));
  EXPECT_EQ(a.String("out"), "out");
  EXPECT_TRUE(a.Flag("iterate"));
  EXPECT_FALSE(a.Flag("quiet"));
  EXPECT_EQ(a.Positionals(), (std::vector<std::string>{"a.png", "dir/"}));
  EXPECT_EQ(a.Positional("IMAGE|DIR"), a.Positionals());
}

TEST(ArgParser, NegativeNumbersAreValuesAndDoubleDashEndsOptions) {
  ArgParser p("t", "test");
  p.AddOption("tilt", "DEG", "tilt").Double();
  p.AddPositional("FILE", "files", 0, kUnlimited);
  const Args a = p.Parse({"--tilt", "-5.5", "--", "--not-an-option", "-3"});
  EXPECT_DOUBLE_EQ(a.Double("tilt"), -5.5);
  EXPECT_EQ(a.Positionals(), (std::vector<std::string>{"--not-an-option", "-3"}));
}

TEST(ArgParser, ErrorsNameToolAndOption) {
  const ArgParser p = MakeParser();
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--bogus", "x.png"}),
            "synth_board: unknown option --bogus");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "-z", "x.png"}),
            "synth_board: unknown option -z");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--views", "many", "x.png"}),
            "synth_board: --views: expected an integer, got 'many'");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--views", "2.5", "x.png"}),
            "synth_board: --views: expected an integer, got '2.5'");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--noise-dn", "nan", "x.png"}),
            "synth_board: --noise-dn: expected a finite number, got 'nan'");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--compare", "zhang,opencv", "x.png"}),
            "synth_board: --compare: 'opencv' is not one of zhang, mrcal");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--tilts", "1,,2", "x.png"}),
            "synth_board: --tilts: empty element in list '1,,2'");
  EXPECT_EQ(ExpectUsageError(p, {"x.png"}), "synth_board: missing required option --camera FILE");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c"}), "synth_board: missing argument IMAGE|DIR");
  EXPECT_EQ(ExpectUsageError(p, {"x.png", "--camera"}),
            "synth_board: --camera needs a value (FILE)");
  EXPECT_EQ(ExpectUsageError(p, {"--out", "--camera", "c", "x.png"}),
            "synth_board: --out needs a value (DIR)");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--camera", "d", "x.png"}),
            "synth_board: --camera given more than once");
  EXPECT_EQ(ExpectUsageError(p, {"--camera", "c", "--iterate=yes", "x.png"}),
            "synth_board: --iterate takes no value");
}

TEST(ArgParser, PositionalSlotsAndTooManyArguments) {
  ArgParser p("link_tracker", "links");
  p.AddPositional("IMAGE", "the image");
  EXPECT_EQ(ExpectUsageError(p, {"a.png", "b.png"}), "link_tracker: unexpected argument 'b.png'");
  ArgParser q("q", "two slots");
  q.AddPositional("IN", "inputs", 1, kUnlimited);
  q.AddPositional("OUT", "output", 1, 1);
  const Args a = q.Parse({"a", "b", "c"});
  EXPECT_EQ(a.Positional("IN"), (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(a.Positional("OUT"), (std::vector<std::string>{"c"}));
}

TEST(ArgParser, HelpListsOptionsDefaultsAndExamples) {
  const ArgParser p = MakeParser();
  // --help wins over errors elsewhere on the line: a user asking for help gets it.
  EXPECT_THROW(p.Parse({"--views", "bad", "--bogus", "-h"}), EarlyExit);
  std::string help;
  try {
    p.Parse({"--help"});
    FAIL() << "no EarlyExit";
  } catch (const EarlyExit& e) {
    help = e.text;
  }
  EXPECT_EQ(help.rfind("usage: synth_board --camera FILE [options] IMAGE|DIR ...", 0), 0u) << help;
  for (const char* needle :
       {"Renders circle-grid board images.", "--views N", "[default: 20]", "[required]",
        "(one of: zhang, mrcal)", "[may be repeated]", "-o, --out DIR", "-q, --quiet", "EXAMPLES",
        "# thirty views", "synth_board --camera cam.json --views 30 shots/", "ARGUMENTS",
        "IMAGE|DIR"}) {
    EXPECT_NE(help.find(needle), std::string::npos) << "missing '" << needle << "' in\n" << help;
  }
}

TEST(ArgParser, QuietFlagSilencesProgress) {
  MakeParser().Parse({"--camera", "c", "-q", "x.png"});
  EXPECT_TRUE(IsQuiet());
  ::testing::internal::CaptureStderr();
  Progress("synth_board", 1, 3, "rendering");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  MakeParser().Parse({"--camera", "c", "x.png"});
  EXPECT_FALSE(IsQuiet());
  ::testing::internal::CaptureStderr();
  Progress("synth_board", 2, 3, "rendering view_002.png");
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "synth_board: [2/3] rendering view_002.png\n");
}

TEST(RunCli, MapsOutcomesToExitCodesAndMessages) {
  char name[] = "/usr/bin/calib_circles";
  char* argv[] = {name, nullptr};
  EXPECT_EQ(RunCli(1, argv, [] { return 0; }), kExitOk);
  EXPECT_EQ(RunCli(1, argv, [] { return 3; }), 3);

  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCli(1, argv, []() -> int { throw InputError("board.yaml: missing field 'rows'"); }),
            kExitUsage);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(),
            "error: calib_circles: board.yaml: missing field 'rows'\n");

  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCli(1, argv, []() -> int { throw std::runtime_error("solver exploded"); }),
            kExitFailure);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "error: calib_circles: solver exploded\n");

  ::testing::internal::CaptureStderr();
  EXPECT_EQ(RunCli(1, argv, []() -> int { throw 42; }), kExitFailure);
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("unknown exception"), std::string::npos);

  ::testing::internal::CaptureStderr();
  const int rc = RunCli(1, argv, [] {
    MakeParser().Parse({"--views", "x"});
    return 0;
  });
  EXPECT_EQ(rc, kExitUsage);
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err.rfind("error: synth_board: --views: expected an integer", 0), 0u) << err;
  EXPECT_NE(err.find("--help"), std::string::npos);

  ::testing::internal::CaptureStdout();
  EXPECT_EQ(RunCli(1, argv,
                   [] {
                     MakeParser().Parse({"--help"});
                     return 5;
                   }),
            kExitOk);
  EXPECT_NE(::testing::internal::GetCapturedStdout().find("EXAMPLES"), std::string::npos);
}

void Touch(const fs::path& p, const std::string& contents = "x") { std::ofstream(p) << contents; }

TEST(ExpandInputs, SortsDirectoriesNaturallyAndKeepsArgumentOrder) {
  const fs::path dir = circlemetry::testing::ScratchDir("cli_expand");
  fs::create_directories(dir / "shots");
  for (const char* n :
       {"img10.png", "img2.png", "img1.PNG", "notes.txt", ".hidden.png", "b.tiff", "a.jpeg"}) {
    Touch(dir / "shots" / n);
  }
  fs::create_directories(dir / "shots" / "sub.png");  // a directory, not an image
  Touch(dir / "single.pgm");
  const auto files = ExpandInputs({(dir / "single.pgm").string(), (dir / "shots").string()});
  std::vector<std::string> names;
  for (const auto& f : files) names.push_back(fs::path(f).filename().string());
  EXPECT_EQ(names, (std::vector<std::string>{"single.pgm", "a.jpeg", "b.tiff", "img1.PNG",
                                             "img2.png", "img10.png"}));
}

TEST(ExpandInputs, ClearErrorsNamingThePath) {
  const fs::path dir = circlemetry::testing::ScratchDir("cli_expand_errors");
  fs::create_directories(dir / "empty");
  Touch(dir / "empty" / "readme.txt");
  Touch(dir / "camera.json");
  Touch(dir / "a.png");
  auto message = [](const std::vector<std::string>& in) -> std::string {
    try {
      ExpandInputs(in);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  const std::string missing = (dir / "missing.png").string();
  EXPECT_EQ(message({missing}), missing + ": no such file or directory");
  EXPECT_NE(message({(dir / "empty").string()}).find("empty: directory contains no images"),
            std::string::npos);
  EXPECT_NE(message({(dir / "camera.json").string()}).find("camera.json: not an image file"),
            std::string::npos);
  EXPECT_NE(message({(dir / "a.png").string(), dir.string()}).find("listed more than once"),
            std::string::npos);
  EXPECT_EQ(message({}), "no input images given");
}

TEST(NaturalLess, OrdersDigitRunsNumerically) {
  EXPECT_TRUE(NaturalLess("view2", "view10"));
  EXPECT_FALSE(NaturalLess("view10", "view2"));
  EXPECT_TRUE(NaturalLess("view_009", "view_010"));
  EXPECT_TRUE(NaturalLess("a", "a1"));
  EXPECT_FALSE(NaturalLess("a1", "a1"));
  EXPECT_TRUE(NaturalLess("x99999999999999999999998", "x99999999999999999999999"));
}

// Restores the process-wide default thread count when a test that changes it ends.
class DefaultThreadsGuard {
 public:
  DefaultThreadsGuard() = default;
  ~DefaultThreadsGuard() { SetDefaultThreadCount(0); }
};

// Every tool gets --threads from ArgParser; it sets the default count (and OpenCV's).
TEST(Parallel, CliThreadsOptionSetsTheDefaultCount) {
  DefaultThreadsGuard guard;
  const int opencv_threads = cv::getNumThreads();
  ArgParser p("t", "test");
  p.AddPositional("FILE", "files", 0, kUnlimited);
  EXPECT_EQ(p.Parse(std::vector<std::string>{"--threads", "3"}).Int("threads"), 3);
  EXPECT_EQ(DefaultThreadCount(), 3);
  EXPECT_EQ(cv::getNumThreads(), std::min(3, HardwareThreads()));  // OpenCV: up to the cores
  p.Parse(std::vector<std::string>{"--threads=1", "a.png"});
  EXPECT_EQ(DefaultThreadCount(), 1);
  p.Parse(std::vector<std::string>{});  // not given: 0, all hardware threads
  EXPECT_EQ(DefaultThreadCount(), HardwareThreads());
  cv::setNumThreads(opencv_threads);
  auto usage_error = [&](const std::vector<std::string>& argv) -> std::string {
    try {
      p.Parse(argv);
    } catch (const UsageError& e) {
      return e.what();
    }
    return "no UsageError";
  };
  EXPECT_EQ(usage_error({"--threads", "1025"}), "t: --threads must be in [0, 1024], got 1025");
  EXPECT_EQ(usage_error({"--threads", "-1"}), "t: --threads must be in [0, 1024], got -1");
  EXPECT_EQ(usage_error({"--threads", "two"}), "t: --threads: expected an integer, got 'two'");
  EXPECT_NE(p.Help().find("--threads N"), std::string::npos) << p.Help();
  EXPECT_THROW(p.AddOption("threads", "N", "a tool's own"), std::logic_error);
}

}  // namespace
}  // namespace circlemetry::cli

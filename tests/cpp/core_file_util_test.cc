// The output rules (file_util.h): inputs never replaced, symlinks written through, FIFOs and
// devices written in place, directories refused, any legal name, outputs replaced together.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

class FileUtilTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("circlemetry_file_util_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string Read(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }
  static void Write(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
  }
  // Everything in the directory but the named files: temporaries must not linger.
  size_t EntriesBesides(std::initializer_list<std::string> names) const {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string name = e.path().filename().string();
      if (std::find(names.begin(), names.end(), name) == names.end()) ++n;
    }
    return n;
  }

  fs::path dir_;
};

TEST_F(FileUtilTest, AtomicWriteReplacesARegularFileAndKeepsItsMode) {
  Write(Path("a.json"), "old");
  ::chmod(Path("a.json").c_str(), 0640);
  WriteFileAtomic(Path("a.json"), "new contents");
  EXPECT_EQ(Read(Path("a.json")), "new contents");
  struct stat st {};
  ASSERT_EQ(::stat(Path("a.json").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  EXPECT_EQ(EntriesBesides({"a.json"}), 0u);
}

TEST_F(FileUtilTest, SymlinksAreWrittenThroughAndStayLinks) {
  Write(Path("target.json"), "old");
  fs::create_symlink("target.json", Path("link.json"));  // relative, as users make them
  WriteFileAtomic(Path("link.json"), "through the link");
  EXPECT_TRUE(fs::is_symlink(Path("link.json")));
  EXPECT_EQ(Read(Path("target.json")), "through the link");

  // A dangling link: its target is created, the link is kept.
  fs::create_symlink("new_target.json", Path("dangling.json"));
  WriteFileAtomic(Path("dangling.json"), "created");
  EXPECT_TRUE(fs::is_symlink(Path("dangling.json")));
  EXPECT_EQ(Read(Path("new_target.json")), "created");
}

TEST_F(FileUtilTest, FifosAndDevicesAreWrittenInPlace) {
  ASSERT_EQ(::mkfifo(Path("pipe").c_str(), 0644), 0);
  // The test holds the reading end itself (O_RDWR never blocks on a FIFO), so the write finds a
  // reader and the short message waits in the pipe's buffer.
  const int reader = ::open(Path("pipe").c_str(), O_RDWR | O_NONBLOCK);
  ASSERT_GE(reader, 0);
  WriteFileAtomic(Path("pipe"), "streamed");
  char buf[64] = {};
  const ssize_t n = ::read(reader, buf, sizeof buf);
  ::close(reader);
  EXPECT_EQ(std::string(buf, n > 0 ? n : 0), "streamed");
  EXPECT_TRUE(fs::is_fifo(Path("pipe")));
  EXPECT_NO_THROW(WriteFileAtomic("/dev/null", "discarded"));
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
}

TEST_F(FileUtilTest, DirectoriesAreRefusedWithTheRealCause) {
  fs::create_directories(Path("out.json"));
  try {
    WriteFileAtomic(Path("out.json"), "x");
    FAIL() << "a directory was accepted as an output file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(Path("out.json")));
  try {
    WriteFileAtomic(Path("missing/out.json"), "x");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("No such file or directory"), std::string::npos)
        << e.what();
  }
}

TEST_F(FileUtilTest, TheLongestLegalNameCanBeWritten) {
  const std::string name(250, 'n');
  WriteFileAtomic(Path(name), "fits");
  EXPECT_EQ(Read(Path(name)), "fits");
  EXPECT_EQ(EntriesBesides({name}), 0u);
}

TEST_F(FileUtilTest, RunFilesRefusesAnOutputThatIsAnInputWhateverItsSpelling) {
  Write(Path("frame.png"), "pixels");
  fs::create_symlink("frame.png", Path("alias.png"));
  fs::create_hard_link(Path("frame.png"), Path("hard.png"));
  for (const std::string out : {Path("frame.png"), Path("alias.png"), Path("hard.png"),
                                (dir_ / "." / "frame.png").string()}) {
    RunFiles files;
    files.AddInput(Path("frame.png"), "frame");
    files.AddOutput(out, "--out");
    try {
      files.Check();
      FAIL() << out << " was accepted as an output";
    } catch (const InputError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("--out"), std::string::npos) << m;
      EXPECT_NE(m.find("frame " + Path("frame.png")), std::string::npos) << m;
    }
  }
  EXPECT_EQ(Read(Path("frame.png")), "pixels");
  RunFiles files;
  files.AddInput(Path("frame.png"), "frame");
  EXPECT_EQ(files.InputRole(Path("alias.png")), "frame " + Path("frame.png"));
  EXPECT_EQ(files.InputRole(Path("other.png")), "");
}

TEST_F(FileUtilTest, RunFilesChecksEveryOutputBeforeTheWork) {
  {
    RunFiles files;  // two outputs, one file
    files.AddOutput(Path("a.json"), "--out");
    files.AddOutput((dir_ / "sub" / ".." / "a.json").string(), "--report");
    fs::create_directories(Path("sub"));
    EXPECT_THROW(files.Check(), InputError);
  }
  {
    RunFiles files;  // the output's directory does not exist
    files.AddOutput(Path("nowhere/a.json"), "--out");
    EXPECT_THROW(files.Check(), InputError);
  }
  {
    RunFiles files;  // an output directory that is a file
    Write(Path("file"), "x");
    files.AddOutputDirectory(Path("file"), "--overlay");
    EXPECT_THROW(files.Check(), InputError);
  }
  {
    RunFiles files;  // several outputs may share a device
    files.AddOutput("/dev/null", "--out");
    files.AddOutput("/dev/null", "--report");
    files.AddOutputDirectory(Path("new/deeper"), "--overlay");
    files.AddOutputInDirectory(Path("new/deeper"), "x.png", "--overlay");
    EXPECT_NO_THROW(files.Check());
  }
  if (::geteuid() != 0) {  // root may write anywhere
    fs::create_directories(Path("ro"));
    ::chmod(Path("ro").c_str(), 0555);
    RunFiles files;
    files.AddOutput(Path("ro/a.json"), "--out");
    EXPECT_THROW(files.Check(), InputError);
    ::chmod(Path("ro").c_str(), 0755);
  }
}

TEST_F(FileUtilTest, ATransactionReplacesAllOrNothing) {
  Write(Path("camera.json"), "old camera");
  Write(Path("camera.yml"), "old yml");
  {
    OutputTransaction t;
    t.Stage(Path("camera.yml"), "new yml");
    t.Stage(Path("camera.json"), "new camera");
    // Destroyed without Commit: as if a later step had failed.
  }
  EXPECT_EQ(Read(Path("camera.json")), "old camera");
  EXPECT_EQ(Read(Path("camera.yml")), "old yml");
  EXPECT_EQ(EntriesBesides({"camera.json", "camera.yml"}), 0u);
  {
    OutputTransaction t;
    t.Stage(Path("camera.yml"), "new yml");
    fs::create_directories(Path("camera.cameramodel"));
    EXPECT_THROW(t.Stage(Path("camera.cameramodel"), "x"), std::runtime_error);
  }
  EXPECT_EQ(Read(Path("camera.yml")), "old yml");
  OutputTransaction t;
  t.Stage(Path("camera.yml"), "new yml");
  t.Stage(Path("camera.json"), "new camera");
  t.Commit();
  EXPECT_EQ(Read(Path("camera.json")), "new camera");
  EXPECT_EQ(Read(Path("camera.yml")), "new yml");
  EXPECT_EQ(EntriesBesides({"camera.json", "camera.yml", "camera.cameramodel"}), 0u);
}

TEST_F(FileUtilTest, LineWriterLeavesWholeLinesAfterEveryAppend) {
  Write(Path("results.jsonl"), "stale line from an older run\n");
  LineWriter w(Path("results.jsonl"));
  EXPECT_EQ(Read(Path("results.jsonl")), "");
  w.Append("{\"frame\": 1}");
  EXPECT_EQ(Read(Path("results.jsonl")), "{\"frame\": 1}\n");  // visible before any close
  w.Append("{\"frame\": 2}");
  EXPECT_EQ(Read(Path("results.jsonl")), "{\"frame\": 1}\n{\"frame\": 2}\n");
  EXPECT_THROW(LineWriter(Path("missing/results.jsonl")), std::runtime_error);
}

}  // namespace
}  // namespace circlemetry

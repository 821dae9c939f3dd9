#include "circlemetry/core/file_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

std::string ErrnoText(int err) { return std::strerror(err); }

// What a write to an (already resolved) path has to do.
enum class Destination { kNew, kRegular, kInPlace };

struct Classified {
  Destination kind = Destination::kNew;
  mode_t mode = 0;  // of an existing file, so a replacement keeps its permissions
};

// Throws std::runtime_error for a destination that cannot be a file output.
Classified Classify(const std::string& shown, const std::string& resolved) {
  struct stat st {};
  if (::stat(resolved.c_str(), &st) != 0) {
    if (errno == ENOENT) return {};
    throw std::runtime_error(shown + ": cannot write (" + ErrnoText(errno) + ")");
  }
  if (S_ISREG(st.st_mode)) return {Destination::kRegular, st.st_mode & 07777};
  if (S_ISFIFO(st.st_mode) || S_ISCHR(st.st_mode)) return {Destination::kInPlace, 0};
  if (S_ISDIR(st.st_mode)) {
    throw std::runtime_error(shown + ": is a directory (an output needs a file name)");
  }
  throw std::runtime_error(shown + ": is neither a regular file, a FIFO nor a device");
}

std::string DirectoryOf(const std::string& resolved) {
  const fs::path parent = fs::path(resolved).parent_path();
  return parent.empty() ? "." : parent.string();
}

// A name that fits in any directory whatever the destination's length (NAME_MAX counts the
// destination's basename alone, so no suffix on it is safe), hidden, and unique per process.
std::string TemporaryBeside(const std::string& resolved) {
  static std::atomic<unsigned> counter{0};
  return DirectoryOf(resolved) + "/.circlemetry-" + std::to_string(::getpid()) + "-" +
         std::to_string(counter++) + ".tmp";
}

void WriteAll(int fd, const std::string& data, const std::string& shown) {
  const char* p = data.data();
  size_t left = data.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(shown + ": write failed (" + ErrnoText(errno) + ")");
    }
    p += n;
    left -= static_cast<size_t>(n);
  }
}

void WriteInPlace(const std::string& shown, const std::string& resolved,
                  const std::string& contents) {
  const int fd = ::open(resolved.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(shown + ": cannot open (" + ErrnoText(errno) + ")");
  try {
    WriteAll(fd, contents, shown);
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
}

// Writes the temporary and syncs it; removes it again on any failure.
void WriteTemporary(const std::string& shown, const std::string& tmp, const Classified& dest,
                    const std::string& contents) {
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) {
    throw std::runtime_error(shown + ": cannot create a file in " + DirectoryOf(tmp) + " (" +
                             ErrnoText(errno) + ")");
  }
  try {
    if (dest.kind == Destination::kRegular) ::fchmod(fd, dest.mode);
    WriteAll(fd, contents, shown);
    if (::fsync(fd) != 0) {
      throw std::runtime_error(shown + ": cannot sync (" + ErrnoText(errno) + ")");
    }
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(shown + ": write failed (" + ErrnoText(err) + ")");
  }
}

void MoveIntoPlace(const std::string& shown, const std::string& tmp, const std::string& resolved) {
  if (::rename(tmp.c_str(), resolved.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    throw std::runtime_error(shown + ": cannot replace (" + ErrnoText(err) + ")");
  }
}

bool StatFollow(const std::string& path, struct stat* st) { return ::stat(path.c_str(), st) == 0; }

// For messages: "--out x.json".
std::string Named(const std::string& role, const std::string& path) {
  return role.empty() ? path : role + " " + path;
}

// The nearest ancestor that exists, for a directory that will be created.
std::string ExistingAncestor(const std::string& path) {
  fs::path p = fs::absolute(fs::path(path)).lexically_normal();
  std::error_code ec;
  while (!p.empty() && !fs::exists(p, ec)) {
    if (p == p.parent_path()) break;
    p = p.parent_path();
  }
  return p.empty() ? "." : p.string();
}

void CheckWritableDirectory(const std::string& dir, const std::string& what) {
  struct stat st {};
  if (!StatFollow(dir, &st)) {
    throw InputError(what + ": directory " + dir + " does not exist");
  }
  if (!S_ISDIR(st.st_mode)) throw InputError(what + ": " + dir + " is not a directory");
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw InputError(what + ": cannot write in " + dir + " (" + ErrnoText(errno) + ")");
  }
}

}  // namespace

std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError(path + ": read error");
  return ss.str();
}

std::string ResolveOutputPath(const std::string& path) {
  std::string p = path;
  // The kernel's own limit on link chains; a loop ends up here too.
  for (int hops = 0; hops < 40; ++hops) {
    struct stat st {};
    if (::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    std::error_code ec;
    const fs::path target = fs::read_symlink(p, ec);
    if (ec) return p;
    p = target.is_absolute() ? target.string() : (fs::path(p).parent_path() / target).string();
  }
  throw std::runtime_error(path + ": too many levels of symbolic links");
}

bool SameFile(const std::string& a, const std::string& b) {
  struct stat sa {
  }, sb{};
  if (!StatFollow(a, &sa) || !StatFollow(b, &sb)) return false;
  return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

void WriteFileAtomic(const std::string& path, const std::string& contents) {
  const std::string resolved = ResolveOutputPath(path);
  const Classified dest = Classify(path, resolved);
  if (dest.kind == Destination::kInPlace) return WriteInPlace(path, resolved, contents);
  const std::string tmp = TemporaryBeside(resolved);
  WriteTemporary(path, tmp, dest, contents);
  MoveIntoPlace(path, tmp, resolved);
}

// ---------------------------------------------------------------------------------------------
// RunFiles

void RunFiles::AddInput(const std::string& path, const std::string& role) {
  inputs_.push_back({path, role});
}
void RunFiles::AddOutput(const std::string& path, const std::string& role) {
  outputs_.push_back({path, role});
}
void RunFiles::AddOutputDirectory(const std::string& path, const std::string& role) {
  output_dirs_.push_back({path, role});
}
void RunFiles::AddOutputInDirectory(const std::string& dir, const std::string& name,
                                    const std::string& role) {
  outputs_.push_back({(fs::path(dir) / name).string(), role, true});
}

std::string RunFiles::InputRole(const std::string& path) const {
  for (const Entry& in : inputs_) {
    if (SameFile(path, in.path)) return Named(in.role.empty() ? "input" : in.role, in.path);
  }
  return "";
}

void RunFiles::Check() const {
  std::vector<std::string> resolved_outputs;
  for (const Entry& out : outputs_) {
    const std::string what = Named(out.role, out.path);
    std::string resolved;
    std::error_code ec;
    if (out.directory_may_not_exist && !fs::exists(DirectoryOf(out.path), ec)) {
      // Its directory is created by the run and checked as an output directory.
      resolved_outputs.push_back(fs::weakly_canonical(fs::absolute(out.path)).string());
      continue;
    }
    try {
      resolved = ResolveOutputPath(out.path);
      const Classified dest = Classify(what, resolved);
      if (dest.kind == Destination::kInPlace) {
        if (::access(resolved.c_str(), W_OK) != 0) {
          throw InputError(what + ": cannot write (" + ErrnoText(errno) + ")");
        }
      } else {
        CheckWritableDirectory(DirectoryOf(resolved), what);
      }
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {
      throw InputError(e.what());
    }
    const std::string role = InputRole(out.path);
    if (!role.empty()) {
      throw InputError(what + " is the same file as " + role +
                       ": refusing to overwrite an input of the same run");
    }
    // Several outputs may share a device (/dev/null), never a file.
    struct stat st {};
    const bool device = StatFollow(resolved, &st) && (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode));
    const std::string key = fs::weakly_canonical(fs::absolute(resolved)).string();
    for (size_t j = 0; j < resolved_outputs.size() && !device; ++j) {
      if (resolved_outputs[j] == key) {
        throw InputError(what + " and " + Named(outputs_[j].role, outputs_[j].path) +
                         " are the same file");
      }
    }
    resolved_outputs.push_back(key);
  }
  for (const Entry& dir : output_dirs_) {
    const std::string what = Named(dir.role, dir.path);
    struct stat st {};
    if (StatFollow(dir.path, &st)) {
      if (!S_ISDIR(st.st_mode)) throw InputError(what + ": exists and is not a directory");
      CheckWritableDirectory(dir.path, what);
    } else {
      CheckWritableDirectory(ExistingAncestor(dir.path), what);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// OutputTransaction

struct OutputTransaction::Staged {
  std::string shown, resolved, tmp;  // tmp empty: written in place at commit
  std::string in_place_contents;
  bool done = false;
};

OutputTransaction::OutputTransaction() = default;

OutputTransaction::~OutputTransaction() {
  for (const auto& s : staged_) {
    if (!s->done && !s->tmp.empty()) ::unlink(s->tmp.c_str());
  }
}

void OutputTransaction::Stage(const std::string& path, const std::string& contents) {
  auto s = std::make_unique<Staged>();
  s->shown = path;
  s->resolved = ResolveOutputPath(path);
  const Classified dest = Classify(path, s->resolved);
  if (dest.kind == Destination::kInPlace) {
    s->in_place_contents = contents;
  } else {
    s->tmp = TemporaryBeside(s->resolved);
    WriteTemporary(path, s->tmp, dest, contents);
  }
  staged_.push_back(std::move(s));
}

void OutputTransaction::Commit() {
  for (const auto& s : staged_) {
    if (s->tmp.empty()) {
      WriteInPlace(s->shown, s->resolved, s->in_place_contents);
    } else {
      MoveIntoPlace(s->shown, s->tmp, s->resolved);
    }
    s->done = true;
  }
}

// ---------------------------------------------------------------------------------------------
// LineWriter

LineWriter::LineWriter(const std::string& path) : path_(path) {
  if (path == "-") {
    fd_ = ::dup(STDOUT_FILENO);
    if (fd_ < 0) throw std::runtime_error("stdout: cannot write (" + ErrnoText(errno) + ")");
    return;
  }
  const std::string resolved = ResolveOutputPath(path);
  const Classified dest = Classify(path, resolved);
  const int flags = dest.kind == Destination::kInPlace ? O_WRONLY : O_WRONLY | O_CREAT | O_TRUNC;
  fd_ = ::open(resolved.c_str(), flags | O_CLOEXEC, 0666);
  if (fd_ < 0) throw std::runtime_error(path + ": cannot open (" + ErrnoText(errno) + ")");
}

LineWriter::~LineWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void LineWriter::Append(const std::string& line) {
  WriteAll(fd_, line + "\n", path_ == "-" ? "stdout" : path_);
}

std::string LowercaseExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace circlemetry

// File helpers shared by every reader and writer, and the rules every output of every tool
// follows (docs/conventions.md, "Outputs"):
//  * an output never replaces an input of the same run (compared by file identity, so a symlink,
//    a hard link or "./x" vs "x" cannot sneak past);
//  * a write never leaves a half-written file: a temporary beside the destination, synced, then
//    renamed over it;
//  * a symbolic link is written through (its target gets the data, the link stays a link);
//  * a FIFO or character device (/dev/stdout, /dev/null) is written in place, since there is
//    nothing to rename over; a directory is never an output file;
//  * every output of a run is checked before the work starts, and files that belong together
//    (camera.json and its exports) are replaced together or not at all.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace circlemetry {

// Whole file as a string; throws InputError naming the path when it cannot be read.
std::string ReadTextFile(const std::string& path);

// Writes `contents` to `path` by the rules above. Throws std::runtime_error naming the path and
// the system's reason (errno text) when the file cannot be written; the destination is then
// unchanged.
void WriteFileAtomic(const std::string& path, const std::string& contents);

// The file a write to `path` lands on: symbolic links followed, including dangling ones and
// relative link targets. Unchanged for anything that is not a link.
std::string ResolveOutputPath(const std::string& path);

// True when both paths exist and are the same file (device and inode, links followed).
bool SameFile(const std::string& a, const std::string& b);

// What a run reads and writes, declared before the work starts so that a mistake on the command
// line costs nothing: Check() refuses the run while every file is still untouched.
class RunFiles {
 public:
  // `role` names the argument in messages ("--camera", "frame").
  void AddInput(const std::string& path, const std::string& role);
  void AddOutput(const std::string& path, const std::string& role);
  // A directory that outputs are written into (it may not exist yet), and a file it will
  // receive.
  void AddOutputDirectory(const std::string& path, const std::string& role);
  void AddOutputInDirectory(const std::string& dir, const std::string& name,
                            const std::string& role);

  // Throws InputError (exit code 2 in the CLIs) when an output is one of the inputs, two outputs
  // are the same file, an output is a directory, an output directory is a file, or the place an
  // output goes cannot be written (missing or read-only directory, read-only special file).
  void Check() const;

  // "ROLE PATH" of the input that `path` is the same file as, or empty: for outputs whose
  // names are only known during the run (an overlay per frame).
  std::string InputRole(const std::string& path) const;

 private:
  struct Entry {
    std::string path, role;
    bool directory_may_not_exist = false;
  };
  std::vector<Entry> inputs_, outputs_, output_dirs_;
};

// Files replaced together: Stage() writes each one's temporary (the part that can fail on a full
// disk or a bad path), Commit() renames them all into place. Destroyed without Commit(), it
// removes its temporaries and every destination is left as it was.
class OutputTransaction {
 public:
  OutputTransaction();
  ~OutputTransaction();
  OutputTransaction(const OutputTransaction&) = delete;
  OutputTransaction& operator=(const OutputTransaction&) = delete;

  void Stage(const std::string& path, const std::string& contents);
  void Commit();

 private:
  struct Staged;
  std::vector<std::unique_ptr<Staged>> staged_;
};

// An output that grows line by line (measure_gear's JSON Lines): each line reaches the file with
// one write(2) as soon as Append returns, so a reader — or whatever is left after a kill — sees
// only whole lines. Opens (truncating a regular file, writing a FIFO or device in place, through
// symlinks) on construction; throws std::runtime_error naming the path and the reason.
// The file's extension with its dot, in lower case ("a/B.PNG" -> ".png"; "" when none): what
// every reader and writer dispatches on.
std::string LowercaseExtension(const std::string& path);

class LineWriter {
 public:
  explicit LineWriter(const std::string& path);
  ~LineWriter();
  LineWriter(const LineWriter&) = delete;
  LineWriter& operator=(const LineWriter&) = delete;

  // `line` without its newline; the writer adds it.
  void Append(const std::string& line);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace circlemetry

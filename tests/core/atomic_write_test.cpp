// Outputs are whole or absent: a signal in the middle of a write removes the temporary file and
// leaves nothing under the final name.
#include <csignal>
#include <filesystem>
#include <fstream>

#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "core/io/readers.h"
#include "core/io/volume_io.h"

namespace hvr {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(HVR_TEST_TMP) / "atomic" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

int files_in(const fs::path& dir) {
  int n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++n;
  return n;
}

TEST(AtomicWrite, SignalDuringTheWriteLeavesNoFileAtAll) {
  for (const int sig : {SIGTERM, SIGINT}) {
    const fs::path dir = fresh_dir("signal-" + std::to_string(sig));
    const fs::path target = dir / "image.exr";
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      io::remove_partial_files_on_signals();
      io::detail::write_atomically(target, true, [&](const fs::path& temp) {
        std::ofstream(temp) << "the first half of a file";
        std::raise(sig);  // interrupted here, with the temporary file on disk
      });
      _exit(0);  // not reached
    }
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << "the process dies of the signal, as it would have";
    EXPECT_FALSE(fs::exists(target));
    EXPECT_EQ(files_in(dir), 0) << "the temporary file is removed";
  }
}

TEST(AtomicWrite, CompletedWritesStay) {
  const fs::path dir = fresh_dir("complete");
  io::write_text_atomic(dir / "a.txt", "whole");
  std::ifstream in(dir / "a.txt");
  std::string s;
  std::getline(in, s);
  EXPECT_EQ(s, "whole");
  EXPECT_EQ(files_in(dir), 1);
}

}  // namespace
}  // namespace hvr

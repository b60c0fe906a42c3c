// Test helper: runs the real marlflow binary (MF_MARLFLOW_BIN) as a child process with the
// build's plugins (MF_ALGO_PLUGIN_DIR), stdout and stderr captured into files.
#pragma once

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "tests/tools/read_file.h"

namespace mf::testing {

struct CliOutcome {
  int code = -1;    // exit code, or 128 + signal
  std::string out;  // stdout
  std::string err;  // stderr
};

// Starts `marlflow args...` in the current directory, its stdout and stderr going to files
// `scratch`.out / .err; returns the child's pid (for tests that signal or kill it). With a
// `launcher` (mpirun and its options), that program is started with the binary and `args` after
// its own arguments.
inline pid_t spawn_marlflow(const std::vector<std::string>& args,
                            const std::filesystem::path& scratch,
                            const std::vector<std::string>& launcher = {}) {
  const std::string bin = MF_MARLFLOW_BIN;
  const std::string out_file = scratch.string() + ".out", err_file = scratch.string() + ".err";
  std::vector<std::string> command = launcher;
  command.push_back(bin);
  command.insert(command.end(), args.begin(), args.end());
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int out = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out >= 0) ::dup2(out, 1);
    if (err >= 0) ::dup2(err, 2);
    std::vector<char*> argv;
    for (const auto& a : command) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::setenv("MARLFLOW_PLUGIN_PATH", MF_ALGO_PLUGIN_DIR, 1);
    ::execv(command[0].c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

// The outcome of a child started by spawn_marlflow, once it has ended.
inline CliOutcome wait_marlflow(pid_t pid, const std::filesystem::path& scratch) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  CliOutcome r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  r.out = read_file(scratch.string() + ".out");
  r.err = read_file(scratch.string() + ".err");
  return r;
}

// Runs `marlflow args...` in the current directory; the captured output goes through files
// `scratch`.out / .err.
inline CliOutcome run_marlflow(const std::vector<std::string>& args,
                               const std::filesystem::path& scratch,
                               const std::vector<std::string>& launcher = {}) {
  return wait_marlflow(spawn_marlflow(args, scratch, launcher), scratch);
}

}  // namespace mf::testing

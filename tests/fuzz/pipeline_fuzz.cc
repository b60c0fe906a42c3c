// libFuzzer target: the pipeline loader and validator with --set overrides, as `marlflow
// validate` runs them (built-in operators, the algorithm plugins of the build tree, the training
// tools' evaluation check, a memory limit).
//
// Input: override lines, then a line "---", then the pipeline JSON; without a "---" line the
// whole input is the pipeline. Each override line is what one `--set` receives (path=value).
// "extends" resolves against pipelines/, so the seed corpus (the shipped pipelines) reaches the
// inheritance code. Every input must give a pipeline or diagnostics: never a crash, an uncaught
// exception, a hang or unbounded memory.
#include <cstddef>
#include <cstdint>
#include <string>

#include "base/json_read.h"
#include "graph/diagnostic.h"
#include "graph/pipeline.h"
#include "tests/pipelines/pipeline_env.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  mf::LoadOptions options = mf::test::shipped_options();
  options.max_memory = int64_t{1} << 30;  // the limit path is exercised, and nothing big is built
  std::string text = input;
  if (const size_t sep = input.find("\n---\n");
      sep != std::string::npos || input.rfind("---\n", 0) == 0) {
    const size_t cut = sep == std::string::npos ? 0 : sep + 1;
    size_t begin = 0;
    while (begin < cut) {
      size_t end = input.find('\n', begin);
      if (end == std::string::npos || end > cut) end = cut;
      mf::Override o;
      if (mf::parse_override(input.substr(begin, end - begin), &o)) options.sets.push_back(o);
      begin = end + 1;
    }
    text = input.substr(cut + 4);
  }
  auto parsed = mf::parse_json(text);
  if (!parsed.ok()) return 0;
  const mf::LoadResult r =
      mf::load_pipeline_json(parsed.value(), mf::test::PipelineEnv::get().registry, options,
                             "<fuzz>", MF_SOURCE_DIR "/pipelines");
  // Diagnostics must be printable (they name a file and JSON pointer).
  if (!r.ok()) (void)mf::format_diagnostics(r.diagnostics);
  return 0;
}

#include "graph/plugin_loader.h"

#include <dlfcn.h>
#include <elf.h>
#include <fcntl.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <system_error>
#include <utility>

#include "graph/plugin_api.h"

namespace mf {

namespace fs = std::filesystem;

uint32_t host_plugin_abi_major() {
  return MF_PLUGIN_ABI_MAJOR;
}
uint32_t host_plugin_abi_minor() {
  return MF_PLUGIN_ABI_MINOR;
}
const char* host_plugin_build_id() {
  return MF_PLUGIN_BUILD_ID;
}

std::string plugin_file_name(std::string_view plugin_name) {
  return "libmf_plugin_" + std::string(plugin_name) + ".so";
}

namespace {

// Plugin records live as long as the process, like the libraries: registry entries (live or
// retired) keep pointing at them as their owner.
std::vector<std::unique_ptr<LoadedPlugin>>& arena() {
  static auto* a = new std::vector<std::unique_ptr<LoadedPlugin>>();
  return *a;
}
std::mutex& arena_mutex() {
  static auto* m = new std::mutex();
  return *m;
}
LoadedPlugin* new_record() {
  std::lock_guard<std::mutex> lock(arena_mutex());
  arena().push_back(std::make_unique<LoadedPlugin>());
  return arena().back().get();
}

bool valid_plugin_name(std::string_view n) {
  if (n.empty() || n.size() > 64 || !(n[0] >= 'a' && n[0] <= 'z')) return false;
  return std::all_of(n.begin(), n.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
  });
}

bool looks_like_path(std::string_view s) {
  return s.find('/') != std::string_view::npos || (s.size() > 3 && s.substr(s.size() - 3) == ".so");
}

std::string canonical_or_same(const std::string& p) {
  std::error_code ec;
  fs::path c = fs::weakly_canonical(fs::path(p), ec);
  return ec ? p : c.string();
}

std::string abi_text(uint32_t major, uint32_t minor) {
  return std::to_string(major) + "." + std::to_string(minor);
}

std::string host_abi_text() {
  return abi_text(MF_PLUGIN_ABI_MAJOR, MF_PLUGIN_ABI_MINOR);
}

std::string describe(const LoadedPlugin& p) {
  return "plugin '" + p.name + "' version '" + p.version + "' (file '" + p.path + "')";
}

// Reads `size` bytes at `offset` of `fd`; false on a short read.
bool read_at(int fd, void* out, size_t size, uint64_t offset) {
  auto* p = static_cast<char*>(out);
  while (size > 0) {
    const ssize_t n = ::pread(fd, p, size, static_cast<off_t>(offset));
    if (n <= 0) return false;
    p += n;
    size -= static_cast<size_t>(n);
    offset += static_cast<uint64_t>(n);
  }
  return true;
}

// The dynamic loader maps a shared object's segments straight from the file: a segment whose
// file range runs past the end of a truncated file faults with SIGBUS when it is touched, long
// after dlopen's own header check. So before dlopen: `path` must be a 64-bit ELF shared object of
// this host's class and byte order whose program header table and every program header's file range
// (and the section header table, when it has one) lie inside the file. `shown` names the file in
// errors.
Status check_elf_file(const std::string& path, const std::string& shown) {
  auto refuse = [&shown](const std::string& why) {
    return Status::error("cannot load plugin file '" + shown + "': " + why);
  };
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return refuse(std::string("cannot open it: ") + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) return refuse(std::string("cannot stat it: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) return refuse("not a regular file");
  const auto size = static_cast<uint64_t>(st.st_size);
  const std::string of_size = " (the file has " + std::to_string(size) + " bytes)";
  Elf64_Ehdr eh{};
  if (size < sizeof eh || !read_at(fd, &eh, sizeof eh, 0))
    return refuse("not a shared library: shorter than an ELF header" + of_size);
  if (std::memcmp(eh.e_ident, ELFMAG, SELFMAG) != 0)
    return refuse("not a shared library (no ELF magic)");
  // The host's own class and byte order (the loader refuses another machine itself).
  if (eh.e_ident[EI_CLASS] != ELFCLASS64 ||
      eh.e_ident[EI_DATA] !=
          (std::endian::native == std::endian::little ? ELFDATA2LSB : ELFDATA2MSB))
    return refuse("not a 64-bit ELF file of this host's byte order");
  if (eh.e_type != ET_DYN) return refuse("an ELF file, but not a shared library");
  if (eh.e_phentsize != sizeof(Elf64_Phdr) || eh.e_phnum == 0)
    return refuse("malformed ELF program header table");
  // Offsets and sizes are 64-bit file values: compared without adding them (no overflow).
  auto inside = [size](uint64_t offset, uint64_t bytes) {
    return offset <= size && bytes <= size - offset;
  };
  const uint64_t ph_bytes = uint64_t{eh.e_phnum} * sizeof(Elf64_Phdr);
  if (!inside(eh.e_phoff, ph_bytes))
    return refuse("truncated: the ELF program header table (" + std::to_string(ph_bytes) +
                  " bytes at offset " + std::to_string(eh.e_phoff) + ") ends past the end" +
                  of_size);
  std::vector<Elf64_Phdr> ph(eh.e_phnum);
  if (!read_at(fd, ph.data(), ph_bytes, eh.e_phoff))
    return refuse("cannot read its ELF program headers");
  for (size_t i = 0; i < ph.size(); ++i) {
    if (!inside(ph[i].p_offset, ph[i].p_filesz))
      return refuse("truncated: ELF program header " + std::to_string(i) + " (" +
                    std::to_string(ph[i].p_filesz) + " bytes at offset " +
                    std::to_string(ph[i].p_offset) + ") ends past the end" + of_size);
  }
  if (eh.e_shnum > 0 && !inside(eh.e_shoff, uint64_t{eh.e_shnum} * eh.e_shentsize))
    return refuse("truncated: the ELF section header table ends past the end" + of_size);
  return Status::success();
}

// Copies `path` to a fresh file the dynamic loader has never seen.
Result<std::string> fresh_copy(const std::string& path) {
  static std::atomic<int> counter{0};
  std::error_code ec;
  fs::path tmp = fs::temp_directory_path(ec);
  if (ec) tmp = "/tmp";
  std::string templ = (tmp / "marlflow-plugin-XXXXXX").string();
  std::vector<char> buf(templ.begin(), templ.end());
  buf.push_back('\0');
  if (mkdtemp(buf.data()) == nullptr)
    return Status::error("cannot make a temporary directory for a fresh copy of '" + path + "'");
  fs::path dir(buf.data());
  fs::path dst = dir / (fs::path(path).stem().string() + "." + std::to_string(counter++) + ".so");
  fs::copy_file(path, dst, fs::copy_options::overwrite_existing, ec);
  if (ec)
    return Status::error("cannot copy '" + path + "' to '" + dst.string() + "': " + ec.message());
  return dst.string();
}

void remove_copy(const std::string& copy) {
  std::error_code ec;
  fs::path p(copy);
  fs::remove(p, ec);
  fs::remove(p.parent_path(), ec);
}

}  // namespace

struct PluginLoader::Staged {
  LoadedPlugin* record = nullptr;
  std::unique_ptr<Registry> staging;
  const LoadedPlugin* replacing = nullptr;
  // Copies of the replaced plugin's entries, to put back if the replacement is rolled back.
  std::vector<std::pair<OperatorContract, OperatorFactory>> old_ops;
  std::vector<std::pair<ResourceContract, ResourceFactory>> old_resources;
};

PluginLoader::PluginLoader(Registry& registry)
    : registry_(registry), search_path_(default_search_path()) {}

PluginLoader& PluginLoader::global() {
  static auto* loader = new PluginLoader(Registry::global());  // never destroyed
  return *loader;
}

std::vector<std::string> PluginLoader::default_search_path() {
  std::vector<std::string> dirs;
  if (const char* env = std::getenv("MARLFLOW_PLUGIN_PATH")) {
    std::string s(env);
    size_t start = 0;
    while (start <= s.size()) {
      size_t end = s.find(':', start);
      if (end == std::string::npos) end = s.size();
      if (end > start) dirs.push_back(s.substr(start, end - start));
      start = end + 1;
    }
  }
#ifdef MF_PLUGIN_BUILD_DIR
  dirs.push_back(MF_PLUGIN_BUILD_DIR);
#endif
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&host_plugin_abi_major), &info) != 0 &&
      info.dli_fname != nullptr) {
    fs::path lib = canonical_or_same(info.dli_fname);
    dirs.push_back((lib.parent_path() / "marlflow" / "plugins").string());
  }
  return dirs;
}

void PluginLoader::set_search_path(std::vector<std::string> dirs) {
  std::lock_guard<std::mutex> lock(mu_);
  search_path_ = std::move(dirs);
}

std::vector<std::string> PluginLoader::search_path() const {
  std::lock_guard<std::mutex> lock(mu_);
  return search_path_;
}

Result<std::string> PluginLoader::find(std::string_view name) const {
  std::error_code ec;
  if (looks_like_path(name)) {
    std::string p(name);
    if (!fs::is_regular_file(p, ec)) return Status::error("plugin file '" + p + "' does not exist");
    return p;
  }
  if (!valid_plugin_name(name)) {
    return Status::error(
        "'" + std::string(name) +
        "' is not a plugin name (lower_snake: a-z, 0-9, _; starting with a letter)");
  }
  std::string file = plugin_file_name(name);
  std::vector<std::string> dirs = search_path();
  for (const std::string& d : dirs) {
    fs::path p = fs::path(d) / file;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  std::string tried;
  for (const std::string& d : dirs) tried += (tried.empty() ? "" : ", ") + d;
  return Status::error("plugin '" + std::string(name) + "' not found: no " + file + " in " +
                       (tried.empty() ? std::string("(empty search path)") : tried) +
                       " (MARLFLOW_PLUGIN_PATH adds directories)");
}

const LoadedPlugin* PluginLoader::find_loaded_locked(std::string_view name) const {
  for (auto it = plugins_.rbegin(); it != plugins_.rend(); ++it)
    if ((*it)->name == name && !(*it)->retired) return *it;
  return nullptr;
}

const LoadedPlugin* PluginLoader::find_loaded(std::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  return find_loaded_locked(name);
}

bool PluginLoader::path_loaded_locked(const std::string& canonical) const {
  for (const LoadedPlugin* p : plugins_)
    if (p->path == canonical || p->requested == canonical) return true;
  return false;
}

std::vector<const LoadedPlugin*> PluginLoader::loaded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return {plugins_.begin(), plugins_.end()};
}

Result<std::unique_ptr<PluginLoader::Staged>> PluginLoader::stage(const std::string& path,
                                                                  const std::string& requested,
                                                                  const LoadedPlugin* replacing) {
  const std::string host = "host plugin ABI " + host_abi_text();
  MF_RETURN_IF_ERROR(check_elf_file(path, requested));
  // Never closed: unloading is where crashes live.
  void* handle = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
  if (handle == nullptr) {
    const char* e = dlerror();
    return Status::error("cannot load plugin file '" + path + "' (" + host +
                         "): " + (e ? e : "unknown dlopen error"));
  }
  dlerror();
  void* sym = dlsym(handle, MF_PLUGIN_ENTRY_NAME);
  if (sym == nullptr) {
    return Status::error("plugin file '" + path +
                         "' has no entry '" MF_PLUGIN_ENTRY_NAME
                         "' (not a marlflow plugin, or built without MF_PLUGIN; " +
                         host + ")");
  }
  auto entry = reinterpret_cast<MfPluginEntryFn>(sym);
  const MfPluginDescriptor* d = nullptr;
  try {
    d = entry();
  } catch (...) {
    return Status::error("plugin file '" + path + "': its entry threw (" + host + ")");
  }
  if (d == nullptr)
    return Status::error("plugin file '" + path + "': its entry returned no descriptor (" + host +
                         ")");
  constexpr size_t kAbiEnd = offsetof(MfPluginDescriptor, abi_minor) + sizeof(uint32_t);
  if (d->struct_size < kAbiEnd) {
    return Status::error("plugin file '" + path + "': descriptor of " +
                         std::to_string(d->struct_size) +
                         " bytes is too small to carry an ABI "
                         "version (" +
                         host + ")");
  }
  const std::string plugin_abi = "plugin ABI " + abi_text(d->abi_major, d->abi_minor);
  if (d->abi_major != MF_PLUGIN_ABI_MAJOR) {
    return Status::error("plugin file '" + path + "': " + plugin_abi + " does not match the " +
                         host +
                         " (major versions differ; rebuild the plugin against this "
                         "marlflow)");
  }
  if (d->abi_minor > MF_PLUGIN_ABI_MINOR) {
    // Within one major the fields are only appended, so name and version can be read.
    std::string who = "plugin file '" + path + "'";
    if (d->struct_size >= offsetof(MfPluginDescriptor, build_id) && d->name && d->version)
      who = "plugin '" + std::string(d->name) + "' version '" + d->version + "' (file '" + path +
            "')";
    return Status::error(who + ": " + plugin_abi + " is newer than the " + host +
                         " (update marlflow or build the plugin against this one)");
  }
  if (d->struct_size < sizeof(MfPluginDescriptor)) {
    return Status::error("plugin file '" + path + "': descriptor of " +
                         std::to_string(d->struct_size) + " bytes is smaller than the " +
                         std::to_string(sizeof(MfPluginDescriptor)) + " of " + plugin_abi + " (" +
                         host + ")");
  }
  std::string name = d->name ? d->name : "";
  std::string version = d->version ? d->version : "";
  std::string build_id = d->build_id ? d->build_id : "";
  std::string who = "plugin '" + name + "' version '" + version + "' (file '" + path + "', " +
                    plugin_abi + ", " + host + ")";
  if (!valid_plugin_name(name))
    return Status::error(who +
                         ": the name must be lower_snake (a-z, 0-9, _; starting with a letter)");
  if (build_id != MF_PLUGIN_BUILD_ID) {
    return Status::error(who + ": built with '" + build_id + "' but the host was built with '" +
                         MF_PLUGIN_BUILD_ID + "'; rebuild the plugin with the host's toolchain");
  }
  if (d->register_fn == nullptr) return Status::error(who + ": no register function");
  if (const LoadedPlugin* prev = find_loaded_locked(name); prev && prev != replacing) {
    return Status::error(who + " collides with " + describe(*prev) +
                         ", which is already loaded; retire it or swap it (hot_swap)");
  }

  auto staged = std::make_unique<Staged>();
  staged->replacing = replacing;
  staged->staging = std::make_unique<Registry>();
  LoadedPlugin* rec = new_record();
  rec->name = name;
  rec->version = version;
  rec->build_id = build_id;
  rec->abi_major = d->abi_major;
  rec->abi_minor = d->abi_minor;
  rec->path = path;
  rec->requested = requested;
  rec->handle = handle;
  staged->record = rec;

  char err[4096] = {0};
  int rc = 1;
  try {
    rc = d->register_fn(staged->staging.get(), rec, err, sizeof(err));
  } catch (...) {  // the trampoline catches everything; this guards hand-written entries
    std::snprintf(err, sizeof(err), "exception escaped the register function");
  }
  if (rc != 0) {
    return Status::error(who + ": register function failed: " +
                         (err[0] ? std::string(err) : std::string("(no message)")));
  }
  rec->operators = staged->staging->operator_names();
  rec->resources = staged->staging->resource_names();
  const std::string prefix = name + ".";
  for (const auto* list : {&rec->operators, &rec->resources}) {
    for (const std::string& n : *list) {
      if (n.size() <= prefix.size() || n.compare(0, prefix.size(), prefix) != 0) {
        return Status::error(who + ": registers '" + n + "', which is not prefixed with '" +
                             prefix + "' (a plugin's operators and resources are named " + prefix +
                             "<name>)");
      }
    }
  }
  return staged;
}

Status PluginLoader::publish(Staged& s) {
  LoadedPlugin* rec = s.record;
  if (s.replacing != nullptr) {
    for (const std::string& n : s.replacing->operators)
      if (const OperatorEntry* e = registry_.find_operator(n); e && e->owner == s.replacing)
        s.old_ops.emplace_back(e->contract, e->factory);
    for (const std::string& n : s.replacing->resources)
      if (const ResourceEntry* e = registry_.find_resource(n); e && e->owner == s.replacing)
        s.old_resources.emplace_back(e->contract, e->factory);
    registry_.retire(s.replacing);
  }
  Status st;
  for (const std::string& n : rec->operators) {
    const OperatorEntry* e = s.staging->find_operator(n);
    st = registry_.add_operator(e->contract, e->factory, rec);
    if (!st.ok()) break;
  }
  for (const std::string& n : rec->resources) {
    if (!st.ok()) break;
    const ResourceEntry* e = s.staging->find_resource(n);
    st = registry_.add_resource(e->contract, e->factory, rec);
  }
  if (!st.ok()) {
    registry_.retire(rec);
    rec->retired = true;
    if (s.replacing != nullptr) {
      for (auto& [c, f] : s.old_ops) (void)registry_.add_operator(c, f, s.replacing);
      for (auto& [c, f] : s.old_resources) (void)registry_.add_resource(c, f, s.replacing);
    }
    return st.with_prefix(describe(*rec));
  }
  if (s.replacing != nullptr) {
    const_cast<LoadedPlugin*>(s.replacing)->retired = true;
  }
  plugins_.push_back(rec);
  return Status();
}

Result<const LoadedPlugin*> PluginLoader::load_file(const std::string& path) {
  std::lock_guard<std::mutex> lock(mu_);
  std::string canonical = canonical_or_same(path);
  for (const LoadedPlugin* p : plugins_)
    if (!p->retired && (p->path == canonical || p->requested == canonical)) return p;
  auto staged = stage(canonical, canonical, nullptr);
  if (!staged.ok()) return staged.status();
  MF_RETURN_IF_ERROR(publish(*staged.value()));
  return static_cast<const LoadedPlugin*>(staged.value()->record);
}

Result<const LoadedPlugin*> PluginLoader::load(std::string_view name) {
  if (!looks_like_path(name)) {
    if (const LoadedPlugin* p = find_loaded(name)) return p;
  }
  auto file = find(name);
  if (!file.ok()) return file.status();
  return load_file(file.value());
}

Status PluginLoader::retire(std::string_view name) {
  std::lock_guard<std::mutex> lock(mu_);
  const LoadedPlugin* p = find_loaded_locked(name);
  if (p == nullptr) return Status::error("plugin '" + std::string(name) + "' is not loaded");
  registry_.retire(p);
  const_cast<LoadedPlugin*>(p)->retired = true;
  return Status();
}

long PluginLoader::live_uses(std::string_view name) const {
  std::lock_guard<std::mutex> lock(mu_);
  long n = 0;
  for (const LoadedPlugin* p : plugins_)
    if (p->name == name) n += registry_.live_uses(p);
  return n;
}

Result<SwapReport> PluginLoader::hot_swap(std::string_view from, std::string_view to,
                                          SwapTarget& target, const TickInfo& tick) {
  std::lock_guard<std::mutex> lock(mu_);
  const LoadedPlugin* old = find_loaded_locked(from);
  if (old == nullptr)
    return Status::error("hot swap: plugin '" + std::string(from) + "' is not loaded");

  const LoadedPlugin* next = nullptr;  // set when `to` is another plugin that is already loaded
  if (!looks_like_path(to) && to != from) next = find_loaded_locked(to);

  std::unique_ptr<Staged> staged;
  if (next == nullptr) {
    std::string path;
    if (looks_like_path(to)) {
      path = std::string(to);
    } else {
      // find() locks mu_; resolve the search path by hand here.
      std::error_code ec;
      for (const std::string& d : search_path_) {
        fs::path p = fs::path(d) / plugin_file_name(to);
        if (fs::is_regular_file(p, ec)) {
          path = p.string();
          break;
        }
      }
      if (path.empty())
        return Status::error("hot swap: plugin '" + std::string(to) + "' not found: no " +
                             plugin_file_name(to) + " on the search path");
    }
    std::string canonical = canonical_or_same(path);
    if (!fs::is_regular_file(canonical))
      return Status::error("hot swap: plugin file '" + canonical + "' does not exist");
    std::string open_path = canonical;
    bool copied = false;
    if (path_loaded_locked(canonical)) {
      auto c = fresh_copy(canonical);
      if (!c.ok()) return c.status().with_prefix("hot swap");
      open_path = c.value();
      copied = true;
    }
    auto s = stage(open_path, canonical, old);
    if (copied) remove_copy(open_path);  // the mapping stays; no temporary file is left behind
    if (!s.ok())
      return s.status().with_prefix("hot swap refused, '" + std::string(from) + "' keeps running");
    staged = std::move(s).value();
    if (staged->record->name != old->name) staged->replacing = nullptr;  // another algorithm
    Status p = publish(*staged);
    if (!p.ok())
      return p.with_prefix("hot swap refused, '" + std::string(from) + "' keeps running");
    next = staged->record;
  }

  auto report =
      swap_nodes(target, prefix_name_map(old->name, next->name),
                 registry_operator_lookup(registry_), registry_resource_lookup(registry_), tick);
  if (!report.ok() && staged) {
    // Undo the publication: the new library is withdrawn, the old one published again.
    LoadedPlugin* rec = staged->record;
    registry_.retire(rec);
    rec->retired = true;
    if (staged->replacing != nullptr) {
      auto* old_mut = const_cast<LoadedPlugin*>(staged->replacing);
      for (auto& [c, f] : staged->old_ops) (void)registry_.add_operator(c, f, old_mut);
      for (auto& [c, f] : staged->old_resources) (void)registry_.add_resource(c, f, old_mut);
      old_mut->retired = false;
    }
  }
  if (!report.ok()) return report.status().with_prefix(describe(*next));
  return report;
}

std::function<Status(const std::string& name, Registry& registry)> PluginLoader::pipeline_hook() {
  return [this](const std::string& name, Registry& registry) -> Status {
    if (&registry != &registry_) {
      return Status::error("plugin '" + name +
                           "': the pipeline's registry is not the plugin loader's registry");
    }
    return load(name).status();
  };
}

}  // namespace mf

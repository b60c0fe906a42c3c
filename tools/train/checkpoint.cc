#include "tools/train/checkpoint.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "base/json_read.h"

namespace mf::train {

namespace {

constexpr char kMagic[9] = "MFCKPT01";
constexpr size_t kAlign = 64;

std::string hex64(uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(v));
  return b;
}

void put_u64(std::string& out, uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

uint64_t get_u64(const char* p) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i)
    v |= static_cast<uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
  return v;
}

bool host_is_little_endian() {
  const uint16_t x = 1;
  unsigned char c;
  std::memcpy(&c, &x, 1);
  return c == 1;
}

Status sys_error(const std::string& what, const std::string& path) {
  return Status::error(what + " '" + path + "': " + std::strerror(errno));
}

}  // namespace

size_t first_non_finite(const float* x, size_t n) {
  // The training driver scans every node output after every tick, alone on one thread, so the
  // all-finite case must be fast: each block is tested without a branch (an exponent of all
  // ones is an infinity or a NaN), which the compiler vectorises; only a block that holds a
  // non-finite value is searched element by element.
  constexpr size_t kBlock = 256;
  for (size_t b = 0; b < n; b += kBlock) {
    const size_t e = std::min(n, b + kBlock);
    uint32_t any = 0;
    for (size_t i = b; i < e; ++i) {
      uint32_t bits;
      std::memcpy(&bits, x + i, sizeof bits);
      any |= static_cast<uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
    }
    if (any == 0) continue;
    for (size_t i = b; i < e; ++i) {
      if (!std::isfinite(x[i])) return i;
    }
  }
  return n;
}

std::string describe_non_finite(const Tensor& t) {
  if (t.dtype() != DType::kF32) return "";
  const float* x = t.data<float>();
  const size_t n = t.bytes() / sizeof(float);
  const size_t i = first_non_finite(x, n);
  if (i == n) return "";
  return std::string(std::isnan(x[i]) ? "nan"
                     : x[i] > 0       ? "inf"
                                      : "-inf") +
         " at element " + std::to_string(i);
}

Status write_file_atomic(const std::string& path, const std::string& bytes) {
  const std::string_view all(bytes);
  return write_file_atomic(path, std::span<const std::string_view>(&all, 1));
}

Status write_file_atomic(const std::string& path, std::span<const std::string_view> pieces) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string tmp =
      (dir / ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()))).string();
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return sys_error("cannot create", tmp);
  for (const std::string_view bytes : pieces) {
    size_t done = 0;
    while (done < bytes.size()) {
      ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
      if (w < 0) {
        if (errno == EINTR) continue;
        Status s = sys_error("cannot write", tmp);
        ::close(fd);
        ::unlink(tmp.c_str());
        return s;
      }
      done += static_cast<size_t>(w);
    }
  }
  if (::fsync(fd) != 0) {
    Status s = sys_error("cannot fsync", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return s;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    Status s = sys_error("cannot rename " + tmp + " to", path);
    ::unlink(tmp.c_str());
    return s;
  }
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
  return Status();
}

Status write_checkpoint(const std::string& path, const StateDict& state) {
  if (!host_is_little_endian()) return Status::error("checkpoints need a little-endian host");
  nlohmann::ordered_json h;
  h["format"] = "marlflow-checkpoint";
  h["version"] = kCheckpointVersion;
  nlohmann::ordered_json tensors = nlohmann::ordered_json::array();
  uint64_t offset = 0;
  for (const auto& [name, t] : state.tensors) {
    const size_t bytes = t.bytes();
    tensors.push_back({{"name", name},
                       {"dtype", t.dtype() == DType::kF32 ? "f32" : "i32"},
                       {"shape", t.shape().to_vector()},
                       {"offset", offset},
                       {"bytes", bytes},
                       {"xxh64", hex64(XXH64(t.data<std::byte>(), bytes, 0))}});
    offset += (bytes + kAlign - 1) / kAlign * kAlign;
  }
  h["tensors"] = std::move(tensors);
  nlohmann::ordered_json scalars = nlohmann::ordered_json::object();
  for (const auto& [name, v] : state.scalars) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    scalars[name] = bits;  // bit pattern: exact, NaN and inf included
  }
  h["scalars"] = std::move(scalars);
  h["ints"] = state.ints;
  h["strings"] = state.strings;
  h["data_bytes"] = offset;
  const std::string header = h.dump();
  std::string head;
  head.append(kMagic, 8);
  put_u64(head, header.size());
  head += header;
  put_u64(head, XXH64(header.data(), header.size(), 0));
  // The tensors go to the file from the state itself, each followed by its zero padding: no
  // second copy of the state in memory (validation's memory estimate counts one, the state).
  static constexpr char kZeros[kAlign] = {};
  std::vector<std::string_view> pieces{head};
  for (const auto& [name, t] : state.tensors) {
    const size_t bytes = t.bytes();
    if (bytes) pieces.emplace_back(t.data<char>(), bytes);
    if (const size_t pad = (bytes + kAlign - 1) / kAlign * kAlign - bytes; pad)
      pieces.emplace_back(kZeros, pad);
  }
  return write_file_atomic(path, pieces);
}

namespace {

// Where a checkpoint's bytes come from: the parser reads the header, each tensor's data straight
// into its tensor and each padding through read(), so a file is never held whole beside the state
// parsed from it.
class Source {
 public:
  virtual ~Source() = default;
  virtual uint64_t size() const = 0;
  // n bytes from offset (within size(), as the parser checks first); false, with errno, when the
  // bytes cannot be read.
  virtual bool read(uint64_t offset, size_t n, void* out) const = 0;
};

class MemorySource final : public Source {
 public:
  explicit MemorySource(const std::string& bytes) : bytes_(bytes) {}
  uint64_t size() const override { return bytes_.size(); }
  bool read(uint64_t offset, size_t n, void* out) const override {
    if (n) std::memcpy(out, bytes_.data() + offset, n);
    return true;
  }

 private:
  const std::string& bytes_;
};

class FileSource final : public Source {
 public:
  FileSource(int fd, uint64_t bytes) : fd_(fd), bytes_(bytes) {}
  uint64_t size() const override { return bytes_; }
  bool read(uint64_t offset, size_t n, void* out) const override {
    char* p = static_cast<char*>(out);
    while (n > 0) {
      const ssize_t r = ::pread(fd_, p, n, static_cast<off_t>(offset));
      if (r < 0 && errno == EINTR) continue;
      if (r == 0) errno = ENODATA;  // the file shrank while being read
      if (r <= 0) return false;
      p += r;
      offset += static_cast<uint64_t>(r);
      n -= static_cast<size_t>(r);
    }
    return true;
  }

 private:
  int fd_;
  uint64_t bytes_;
};

Result<StateDict> parse(const Source& src, const std::string& path) {
  auto bad = [&](const std::string& why) -> Status {
    return Status::error("checkpoint '" + path + "': " + why);
  };
  const uint64_t size = src.size();
  char head[16];
  if (size < 16) return bad("truncated (" + std::to_string(size) + " bytes)");
  if (!src.read(0, 16, head)) return bad("cannot read: " + std::string(std::strerror(errno)));
  if (std::memcmp(head, kMagic, 6) != 0) return bad("not a marlflow checkpoint (bad magic)");
  if (std::memcmp(head, kMagic, 8) != 0)
    return bad("format version '" + std::string(head + 6, 2) + "', this build reads version " +
               std::to_string(kCheckpointVersion) + " ('" + std::string(kMagic + 6, 2) + "')");
  const uint64_t hlen = get_u64(head + 8);
  if (hlen > size || 16 + hlen + 8 > size)
    return bad("truncated (header of " + std::to_string(hlen) + " bytes, file has " +
               std::to_string(size) + ")");
  std::string header(hlen, '\0');
  char sum[8];
  if (!src.read(16, hlen, header.data()) || !src.read(16 + hlen, 8, sum))
    return bad("cannot read: " + std::string(std::strerror(errno)));
  if (get_u64(sum) != XXH64(header.data(), header.size(), 0))
    return bad("header checksum mismatch (corrupted file)");
  auto parsed = parse_json(header);  // bounded: a crafted header cannot nest without limit
  if (!parsed.ok()) return bad("header is not JSON: " + parsed.status().message());
  const nlohmann::json h = std::move(parsed).value();
  try {
    if (h.value("format", "") != "marlflow-checkpoint")
      return bad("header format is not marlflow-checkpoint");
    const int version = h.value("version", -1);
    if (version != kCheckpointVersion)
      return bad("format version " + std::to_string(version) + ", this build reads version " +
                 std::to_string(kCheckpointVersion));
    const uint64_t data0 = 16 + hlen + 8;
    const uint64_t dbytes = h.at("data_bytes").get<uint64_t>();
    if (data0 + dbytes != size)
      return bad(size < data0 + dbytes
                     ? "truncated (" + std::to_string(size) + " bytes, expected " +
                           std::to_string(data0 + dbytes) + ")"
                     : "trailing bytes after the data");
    StateDict d;
    // Every byte of the data section is accounted for: tensors follow each other in the
    // writer's layout (each at the 64-byte boundary after the previous one) and the padding
    // between them, which no checksum covers, must be zero; nothing may follow the last tensor.
    uint64_t next = 0;
    for (const auto& t : h.at("tensors")) {
      const std::string name = t.at("name").get<std::string>();
      const std::string dt = t.at("dtype").get<std::string>();
      if (dt != "f32" && dt != "i32") return bad("tensor '" + name + "' has dtype " + dt);
      const auto dims = t.at("shape").get<std::vector<int64_t>>();
      if (dims.size() > static_cast<size_t>(Shape::kMaxRank))
        return bad("tensor '" + name + "' has rank " + std::to_string(dims.size()) +
                   ", more than " + std::to_string(Shape::kMaxRank));
      const Shape shape = Shape::from(dims);
      const uint64_t off = t.at("offset").get<uint64_t>(), n = t.at("bytes").get<uint64_t>();
      // The shape is checked against the stored bytes before anything is allocated: a crafted
      // shape of [2^40, 1] must be refused by name, not attempted.
      const std::optional<int64_t> count = shape.checked_numel();
      if (!count || static_cast<uint64_t>(*count) * sizeof(float) != n || off > dbytes ||
          n > dbytes - off)
        return bad("tensor '" + name + "' of shape " + shape.to_string() + " does not match its " +
                   std::to_string(n) + " stored bytes at offset " + std::to_string(off) +
                   " (data section of " + std::to_string(dbytes) + " bytes)");
      if (off != next)
        return bad("tensor '" + name + "' at offset " + std::to_string(off) + ", expected " +
                   std::to_string(next) + " (tensors follow each other at 64-byte boundaries)");
      next = (off + n + kAlign - 1) / kAlign * kAlign;
      if (next > dbytes)
        return bad("tensor '" + name + "' and its padding end at " + std::to_string(next) +
                   ", after the data section of " + std::to_string(dbytes) + " bytes");
      char pad[kAlign];
      if (!src.read(data0 + off + n, next - off - n, pad))
        return bad("cannot read: " + std::string(std::strerror(errno)));
      for (uint64_t i = off + n; i < next; ++i)
        if (pad[i - off - n] != '\0')
          return bad("nonzero padding byte at data offset " + std::to_string(i) +
                     " after tensor '" + name + "' (corrupted file)");
      // Allocated only now that its size is known to fit in the file, and read into in place.
      Tensor x(dt == "f32" ? DType::kF32 : DType::kI32, shape);
      if (!src.read(data0 + off, n, x.data<std::byte>()))
        return bad("cannot read: " + std::string(std::strerror(errno)));
      if (hex64(XXH64(x.data<std::byte>(), n, 0)) != t.at("xxh64").get<std::string>())
        return bad("checksum mismatch in tensor '" + name + "' (corrupted file)");
      if (const std::string nf = describe_non_finite(x); !nf.empty())
        return bad("tensor '" + name + "' holds a non-finite value (" + nf +
                   "); refusing to load non-finite parameters");
      d.tensors[name] = std::move(x);
    }
    if (next != dbytes)
      return bad("the data section has " + std::to_string(dbytes - next) +
                 " bytes after the last tensor (corrupted file)");
    for (const auto& [name, v] : h.at("scalars").items()) {
      const uint64_t bits = v.get<uint64_t>();
      double x;
      std::memcpy(&x, &bits, sizeof x);
      d.scalars[name] = x;
    }
    for (const auto& [name, v] : h.at("ints").items()) d.ints[name] = v.get<int64_t>();
    for (const auto& [name, v] : h.at("strings").items()) d.strings[name] = v.get<std::string>();
    return d;
  } catch (const std::exception& e) {
    return bad(std::string("malformed header: ") + e.what());
  }
}

}  // namespace

Result<StateDict> read_checkpoint(const std::string& path) {
  // O_NONBLOCK: a FIFO named as a checkpoint is refused below instead of waiting for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) return Status::error("checkpoint '" + path + "': cannot open");
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return Status::error("checkpoint '" + path + "': not a regular file");
  }
  Result<StateDict> d = parse(FileSource(fd, static_cast<uint64_t>(st.st_size)), path);
  ::close(fd);
  return d;
}

Result<StateDict> parse_checkpoint(const std::string& bytes, const std::string& path) {
  return parse(MemorySource(bytes), path);
}

}  // namespace mf::train

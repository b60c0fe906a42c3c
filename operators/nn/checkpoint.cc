#include "operators/nn/checkpoint.h"

#include <fcntl.h>
#include <unistd.h>
#include <xxhash.h>

#include <bit>
#include <cerrno>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace mf::nn {

static_assert(std::endian::native == std::endian::little, "checkpoints are little-endian");

namespace {

std::string hex64(uint64_t v) {
  char b[17];
  std::snprintf(b, sizeof b, "%016" PRIx64, v);
  return b;
}

bool parse_hex64(const std::string& s, uint64_t& out) {
  if (s.size() != 16) return false;
  char* end = nullptr;
  errno = 0;
  out = std::strtoull(s.c_str(), &end, 16);
  return errno == 0 && end == s.c_str() + s.size();
}

Status write_all(int fd, const char* data, size_t n, const std::string& path) {
  while (n > 0) {
    ssize_t w = ::write(fd, data, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return Status::error(path + ": write failed: " + std::strerror(errno));
    }
    data += w;
    n -= static_cast<size_t>(w);
  }
  return Status();
}

}  // namespace

Status write_checkpoint(const std::string& path, const StateDict& dict) {
  nlohmann::json header;
  header["format"] = "marlflow-checkpoint";
  header["version"] = kCheckpointVersion;
  nlohmann::json tensors = nlohmann::json::array();
  uint64_t offset = 0;
  for (const auto& [name, t] : dict.tensors) {
    int64_t count = 1;
    for (int64_t d : t.shape) count *= d;
    if (count != static_cast<int64_t>(t.data.size()))
      return Status::error(path + ": tensor '" + name + "' has " + std::to_string(t.data.size()) +
                           " values for its shape");
    const uint64_t bytes = t.data.size() * sizeof(float);
    tensors.push_back({{"name", name},
                       {"dtype", "f32"},
                       {"shape", t.shape},
                       {"offset", offset},
                       {"bytes", bytes},
                       {"xxh64", hex64(XXH64(t.data.data(), bytes, 0))}});
    offset += bytes;
  }
  header["tensors"] = tensors;
  nlohmann::json scalars = nlohmann::json::object();
  for (const auto& [name, v] : dict.scalars)
    scalars[name] = {{"value", std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr)},
                     {"bits", hex64(std::bit_cast<uint64_t>(v))}};
  header["scalars"] = scalars;
  header["integers"] = dict.integers;
  header["payload_bytes"] = offset;
  const std::string htext = header.dump(1);
  const std::string first = "MFCKPT " + std::to_string(kCheckpointVersion) + " " +
                            std::to_string(htext.size()) + " " +
                            hex64(XXH64(htext.data(), htext.size(), 0)) + "\n";

  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::error(tmp + ": cannot create: " + std::strerror(errno));
  Status s = write_all(fd, first.data(), first.size(), tmp);
  if (s.ok()) s = write_all(fd, htext.data(), htext.size(), tmp);
  for (const auto& [name, t] : dict.tensors) {
    if (!s.ok()) break;
    s = write_all(fd, reinterpret_cast<const char*>(t.data.data()), t.data.size() * sizeof(float),
                  tmp);
  }
  if (s.ok() && ::fsync(fd) != 0)
    s = Status::error(tmp + ": fsync failed: " + std::strerror(errno));
  if (::close(fd) != 0 && s.ok())
    s = Status::error(tmp + ": close failed: " + std::strerror(errno));
  if (s.ok() && std::rename(tmp.c_str(), path.c_str()) != 0)
    s = Status::error(path + ": rename from " + tmp + " failed: " + std::strerror(errno));
  if (!s.ok()) {
    ::unlink(tmp.c_str());
    return s;
  }
  int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  return Status();
}

Status read_checkpoint(const std::string& path, StateDict& out) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return Status::error(path + ": cannot open checkpoint");
  std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  const size_t nl = bytes.find('\n');
  if (bytes.size() < 7 && std::string("MFCKPT ").compare(0, bytes.size(), bytes) == 0)
    return Status::error(path + ": truncated checkpoint (" + std::to_string(bytes.size()) +
                         " bytes)");
  if (bytes.compare(0, 7, "MFCKPT ") == 0 && nl == std::string::npos && bytes.size() <= 128)
    return Status::error(path + ": truncated checkpoint (incomplete first line)");
  if (bytes.compare(0, 7, "MFCKPT ") != 0 || nl == std::string::npos || nl > 128)
    return Status::error(path + ": not a marlflow checkpoint (bad magic line)");
  std::istringstream line(bytes.substr(7, nl - 7));
  int version = 0;
  uint64_t hbytes = 0;
  std::string hhash_s;
  if (!(line >> version >> hbytes >> hhash_s))
    return Status::error(path + ": malformed checkpoint magic line");
  if (version != kCheckpointVersion)
    return Status::error(path + ": checkpoint version " + std::to_string(version) +
                         " is not supported (this build reads version " +
                         std::to_string(kCheckpointVersion) + ")");
  uint64_t hhash = 0;
  if (!parse_hex64(hhash_s, hhash)) return Status::error(path + ": malformed header checksum");
  const size_t hstart = nl + 1;
  if (bytes.size() - hstart < hbytes)
    return Status::error(path + ": truncated checkpoint (header needs " + std::to_string(hbytes) +
                         " bytes, file has " + std::to_string(bytes.size() - hstart) + ")");
  if (XXH64(bytes.data() + hstart, hbytes, 0) != hhash)
    return Status::error(path + ": header checksum mismatch (corrupt file)");
  nlohmann::json h;
  try {
    h = nlohmann::json::parse(bytes.begin() + static_cast<std::ptrdiff_t>(hstart),
                              bytes.begin() + static_cast<std::ptrdiff_t>(hstart + hbytes));
  } catch (const std::exception& e) {
    return Status::error(path + ": header is not valid JSON: " + e.what());
  }
  StateDict d;
  d.source = path;
  try {
    if (h.at("version").get<int>() != kCheckpointVersion)
      return Status::error(path + ": header version " + h.at("version").dump() +
                           " is not supported");
    const size_t pstart = hstart + hbytes;
    const uint64_t pbytes = h.at("payload_bytes").get<uint64_t>();
    if (bytes.size() - pstart < pbytes)
      return Status::error(path + ": truncated checkpoint (payload needs " +
                           std::to_string(pbytes) + " bytes, file has " +
                           std::to_string(bytes.size() - pstart) + ")");
    if (bytes.size() - pstart > pbytes)
      return Status::error(path + ": " + std::to_string(bytes.size() - pstart - pbytes) +
                           " unexpected bytes after the payload");
    for (const auto& t : h.at("tensors")) {
      const std::string name = t.at("name").get<std::string>();
      if (t.at("dtype").get<std::string>() != "f32")
        return Status::error(path + ": tensor '" + name + "' has unsupported dtype " +
                             t.at("dtype").dump());
      Tensor x;
      x.shape = t.at("shape").get<std::vector<int64_t>>();
      int64_t count = 1;
      for (int64_t s : x.shape) {
        if (s < 0) return Status::error(path + ": tensor '" + name + "' has a negative dimension");
        count *= s;
      }
      const uint64_t off = t.at("offset").get<uint64_t>(), nb = t.at("bytes").get<uint64_t>();
      if (nb != static_cast<uint64_t>(count) * sizeof(float) || off > pbytes || nb > pbytes - off)
        return Status::error(path + ": tensor '" + name + "' has an inconsistent size or offset");
      uint64_t want = 0;
      if (!parse_hex64(t.at("xxh64").get<std::string>(), want))
        return Status::error(path + ": tensor '" + name + "' has a malformed checksum");
      const char* src = bytes.data() + pstart + off;
      if (XXH64(src, nb, 0) != want)
        return Status::error(path + ": checksum mismatch in tensor '" + name + "' (corrupt file)");
      x.data.resize(static_cast<size_t>(count));
      std::memcpy(x.data.data(), src, nb);
      if (!d.tensors.emplace(name, std::move(x)).second)
        return Status::error(path + ": duplicate tensor '" + name + "'");
    }
    for (const auto& [name, v] : h.at("scalars").items()) {
      uint64_t b = 0;
      if (!parse_hex64(v.at("bits").get<std::string>(), b))
        return Status::error(path + ": scalar '" + name + "' has malformed bits");
      d.scalars[name] = std::bit_cast<double>(b);
    }
    for (const auto& [name, v] : h.at("integers").items()) d.integers[name] = v.get<int64_t>();
  } catch (const std::exception& e) {
    return Status::error(path + ": malformed checkpoint header: " + e.what());
  }
  out = std::move(d);
  return Status();
}

}  // namespace mf::nn

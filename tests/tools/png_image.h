// Test helper: decodes a PNG file with libpng (Debian's libpng-dev) into 8-bit RGBA, so tests can
// check that a figure or a screenshot is a real image of the expected size that is not blank.
#pragma once

#include <png.h>

#include <cstdint>
#include <cstdio>
#include <set>
#include <string>
#include <vector>

namespace mf::testing {

struct PngImage {
  bool ok = false;
  std::string error;
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> rgba;  // width * height * 4

  // Distinct RGBA colours (a blank page has one).
  size_t distinct_colours() const {
    std::set<uint32_t> seen;
    for (size_t i = 0; i + 3 < rgba.size(); i += 4)
      seen.insert(uint32_t(rgba[i]) | uint32_t(rgba[i + 1]) << 8 | uint32_t(rgba[i + 2]) << 16 |
                  uint32_t(rgba[i + 3]) << 24);
    return seen.size();
  }
};

inline PngImage read_png(const std::string& path) {
  PngImage img;
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) {
    img.error = path + ": " + image.message;
    return img;
  }
  image.format = PNG_FORMAT_RGBA;
  img.rgba.resize(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, img.rgba.data(), 0, nullptr)) {
    img.error = path + ": " + image.message;
    png_image_free(&image);
    return img;
  }
  img.width = image.width;
  img.height = image.height;
  img.ok = true;
  return img;
}

}  // namespace mf::testing

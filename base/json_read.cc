#include "base/json_read.h"

namespace mf {

JsonDepthError::JsonDepthError()
    : std::runtime_error("arrays and objects nest deeper than " + std::to_string(kMaxJsonDepth) +
                         " levels") {}

void check_json_depth(int depth, nlohmann::json::parse_event_t event) {
  using E = nlohmann::json::parse_event_t;
  if ((event == E::object_start || event == E::array_start) && depth >= kMaxJsonDepth)
    throw JsonDepthError();
}

std::string json_error_text(const nlohmann::json::exception& e) {
  std::string what = e.what();
  if (auto end = what.find("] "); what.rfind("[json.exception.", 0) == 0 && end != what.npos)
    what = what.substr(end + 2);
  if (e.id == 406) what += " (a number must lie within the range of a double, about 1.8e308)";
  return what;
}

Result<nlohmann::json> parse_json(const std::string& text) {
  try {
    return nlohmann::json::parse(
        text, [](int depth, nlohmann::json::parse_event_t event, nlohmann::json&) {
          check_json_depth(depth, event);
          return true;
        });
  } catch (const JsonDepthError& e) {
    return Status::error(e.what());
  } catch (const nlohmann::json::exception& e) {  // parse_error, and out_of_range (406) for 1e309
    return Status::error(json_error_text(e));
  }
}

}  // namespace mf
